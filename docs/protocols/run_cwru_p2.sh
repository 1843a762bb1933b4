#!/bin/sh
# Protocol 2 on real CWRU drive-end data: trained on simulated outer/inner race faults mixed with the first half
# (0-2.541 s) of the single healthy record (whose slices also form the healthy class), tested on every real 12 kHz
# fault record (ball records reported as an unknown label) and the healthy record's second half. Every lever of
# docs/results.md's protocol-2 section. Run from docs/protocols/ after `cargo build --release`.
# Usage: sh run_cwru_p2.sh [OUT_DIR [NAME_REGEX]]   (default /tmp/spall-p2, every row)
# The data set: $SPALL_CWRU_DIR (default ../shared/data/cwru from the project root); the test manifest for it is
# written into OUT_DIR/manifests by make_cwru_p23.py, the healthy record is given to `spall dataset --healthy`.
set -e
OUT=${1:-/tmp/spall-p2}
ONLY=${2:-.}
SPALL=${SPALL:-../../target/release/spall}
CWRU=${SPALL_CWRU_DIR:-../shared/data/cwru}
case $CWRU in /*) ;; *) CWRU=../../$CWRU ;; esac
mkdir -p "$OUT"
python3 make_cwru_p23.py "$OUT/manifests"
M=$OUT/manifests
# Simulated sets: the preset as it was on main (cwru-de-main.toml), wider mixing (cwru-de-mix.toml), and the
# mixing plus a narrower operating clearance (cwru-de-v2.toml = the current `cwru-de` preset).
for SET in cwru-de-main cwru-de-mix cwru-de-v2; do
  [ -f "$OUT/$SET/manifest.csv" ] || "$SPALL" dataset --spec "$SET.toml" \
    --healthy "$CWRU/normal_0_97.mat:X097_DE_time" --out "$OUT/$SET" --threads 2 > /dev/null 2>&1
done
# name | set | window_s | extra train arguments
CONFIGS="main-bands-w1|cwru-de-main|1|--encoder bands
main-lines-w1|cwru-de-main|1|--encoder lines
mix-bands-w1|cwru-de-mix|1|--encoder bands
mix-lines-w1|cwru-de-mix|1|--encoder lines
v2-bands-w1|cwru-de-v2|1|--encoder bands
v2-lines-w1|cwru-de-v2|1|--encoder lines
v2-bands-w0.5|cwru-de-v2|0.5|--encoder bands
v2-lines-w0.5|cwru-de-v2|0.5|--encoder lines
v2-bands-w1-tb0|cwru-de-v2|1|--encoder bands --tie-break-weight 0
v2-bands-w1-auto|cwru-de-v2|1|--encoder bands --demodulation auto
v2-bands-w1-hp|cwru-de-v2|1|--encoder bands --demodulation 1000:5900
v2-lines-w1-hp|cwru-de-v2|1|--encoder lines --demodulation 1000:5900
v2-lines-w0.5-s1|cwru-de-v2|0.5|--encoder lines --seed 1
v2-lines-w0.5-s2|cwru-de-v2|0.5|--encoder lines --seed 2
v2-lines-w0.5-hp|cwru-de-v2|0.5|--encoder lines --demodulation 1000:5900
v2-lines-w0.5-tb0|cwru-de-v2|0.5|--encoder lines --tie-break-weight 0
v2-lines-w1-ns|cwru-de-v2|1|--encoder lines --shaft-lines false
v2-lines-w0.5-ns|cwru-de-v2|0.5|--encoder lines --shaft-lines false
v2-lines-w1-lin|cwru-de-v2|1|--encoder lines --kernels linear
v2-lines-w0.5-lin|cwru-de-v2|0.5|--encoder lines --kernels linear
v2-lines-w0.5-lin-ns|cwru-de-v2|0.5|--encoder lines --shaft-lines false --kernels linear
v2-lines-w0.5-lin-ns-s1|cwru-de-v2|0.5|--encoder lines --shaft-lines false --kernels linear --seed 1
v2-lines-w0.5-lin-ns-s2|cwru-de-v2|0.5|--encoder lines --shaft-lines false --kernels linear --seed 2
v2-lines-w1-lin-ns|cwru-de-v2|1|--encoder lines --shaft-lines false --kernels linear
v2-lines-w1-lin-ns-s1|cwru-de-v2|1|--encoder lines --shaft-lines false --kernels linear --seed 1
v2-lines-w1-lin-ns-s2|cwru-de-v2|1|--encoder lines --shaft-lines false --kernels linear --seed 2
v2-lines-w0.5-ns-s1|cwru-de-v2|0.5|--encoder lines --shaft-lines false --seed 1
v2-lines-w0.5-ns-s2|cwru-de-v2|0.5|--encoder lines --shaft-lines false --seed 2
v2-lines-w0.5-lin-s1|cwru-de-v2|0.5|--encoder lines --kernels linear --seed 1
v2-lines-w0.5-lin-s2|cwru-de-v2|0.5|--encoder lines --kernels linear --seed 2
v2-lines-w1-s1|cwru-de-v2|1|--encoder lines --seed 1
v2-lines-w1-s2|cwru-de-v2|1|--encoder lines --seed 2
v2-lines-w1-lin-ns-fix|cwru-de-v2|1|--encoder lines --shaft-lines false --kernels linear --line-tolerance 0.02 --line-background-orders 1
v2-lines-w1-lin-ns-fix-s1|cwru-de-v2|1|--encoder lines --shaft-lines false --kernels linear --line-tolerance 0.02 --line-background-orders 1 --seed 1
v2-lines-w1-lin-ns-fix-s2|cwru-de-v2|1|--encoder lines --shaft-lines false --kernels linear --line-tolerance 0.02 --line-background-orders 1 --seed 2"
echo "$CONFIGS" | grep -E "^($ONLY)[|]" | while IFS='|' read -r NAME SET W EXTRA; do
  START=$(date +%s.%N)
  # shellcheck disable=SC2086
  "$SPALL" train --data "$OUT/$SET/manifest.csv" --out "$OUT/$NAME.spall" --calls 20 --window-s "$W" \
    --threads 2 --geometry 6205-cwru-de --rig "CWRU drive end (simulated set $SET)" $EXTRA \
    > "$OUT/$NAME-train.json" 2> /dev/null
  END=$(date +%s.%N)
  "$SPALL" evaluate --model "$OUT/$NAME.spall" --data "$M/cwru-p2-test.csv" --json "$OUT/$NAME-eval.json" \
    > "$OUT/$NAME-eval.txt"
  python3 summarise_p2.py "$OUT" "$NAME" "$(echo "$END - $START" | bc)"
done
