#!/bin/sh
# Protocol 1 (nested cross-validation on real CWRU drive-end data only): every figure of docs/results.md's
# protocol-1 section. Run from docs/protocols/ after `cargo build --release`; well under a minute on 2 cores.
# Usage: sh run_cwru_p1.sh [OUT_DIR [NAME_REGEX]]   (default /tmp/spall-p1, every configuration)
# The data set: $SPALL_CWRU_DIR (default ../shared/data/cwru from the project root); the manifests for it are
# written into OUT_DIR/manifests by make_cwru_p1.py.
set -e
OUT=${1:-/tmp/spall-p1}
ONLY=${2:-.}
SPALL=${SPALL:-../../target/release/spall}
mkdir -p "$OUT"
python3 make_cwru_p1.py "$OUT/manifests"
M=$OUT/manifests
# name | window_s | extra train arguments
CONFIGS="w1-s0|1|--seed 0
w0.5-s0|0.5|--seed 0
w1-s1|1|--seed 1
w1-s2|1|--seed 2
w0.5-s1|0.5|--seed 1
w0.5-s2|0.5|--seed 2
w1-thesis|1|--seed 0 --bounds thesis-bounds.json
w0.5-thesis|0.5|--seed 0 --bounds thesis-bounds.json
w1-tb0|1|--seed 0 --tie-break-weight 0
w0.5-tb0|0.5|--seed 0 --tie-break-weight 0
w1-lines-lin|1|--seed 0 --geometry 6205-cwru-de --encoder lines --kernels linear
w1-lines-lin-ns|1|--seed 0 --geometry 6205-cwru-de --encoder lines --kernels linear --shaft-lines false
w0.5-lines-lin|0.5|--seed 0 --geometry 6205-cwru-de --encoder lines --kernels linear
w0.5-lines-lin-ns|0.5|--seed 0 --geometry 6205-cwru-de --encoder lines --kernels linear --shaft-lines false"
echo "$CONFIGS" | grep -E "^($ONLY)[|]" | while IFS='|' read -r NAME W EXTRA; do
  for K in 007 014 021; do
    # shellcheck disable=SC2086
    "$SPALL" train --data "$M/cwru-p1-hold$K-train.csv" --out "$OUT/hold$K-$NAME.spall" --calls 20 --window-s "$W" \
      --rig "CWRU drive end (12 kHz faults, healthy decimated from 48 kHz)" $EXTRA \
      > "$OUT/hold$K-$NAME-train.json" 2> /dev/null
    "$SPALL" evaluate --model "$OUT/hold$K-$NAME.spall" --data "$M/cwru-p1-hold$K-test.csv" \
      --json "$OUT/hold$K-$NAME-eval.json" > "$OUT/hold$K-$NAME-eval.txt"
  done
  python3 summarise_p1.py "$OUT" "$NAME"
done
