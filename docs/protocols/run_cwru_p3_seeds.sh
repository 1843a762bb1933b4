#!/bin/sh
# Protocol 3 over five seeds (docs/results.md, "Protocol 3 over five seeds"): for each seed k = 0..4 and each real
# fault size K, three models with the shipped recipe (line encoder without the shaft lines, linear SVM, 1 s windows,
# 20 calls) tested on cwru-p3-size{K}-test.csv:
#   realonly   the real IR/OR records of size K plus the healthy first half, search seed k;
#   single     size K's real records plus one simulated draw (the cwru-de preset with dataset seed 10k+1), seed 0;
#   ensemble   three members, member i trained on size K's real records plus draw 10k+i (i = 1..3), seed 0.
# The draws are those of run_ensemble.sh (same seeds), so one OUT_DIR can serve both. Run from docs/protocols/ after
# `cargo build --release`; the table comes from summarise_p3_seeds.py.
# The line tolerance and background are fixed as in the shipped recipe unless LINE_RANGES is set in the environment
# (LINE_RANGES="" searches them).
# Usage: sh run_cwru_p3_seeds.sh [OUT_DIR [SEEDS]]   (default /tmp/spall-p3s, "0 1 2 3 4")
set -e
OUT=${1:-/tmp/spall-p3s}
SEEDS=${2:-0 1 2 3 4}
SPALL=${SPALL:-../../target/release/spall}
CWRU=${SPALL_CWRU_DIR:-../shared/data/cwru}
case $CWRU in /*) ;; *) CWRU=../../$CWRU ;; esac
mkdir -p "$OUT"
python3 make_cwru_p23.py "$OUT/manifests"
M=$OUT/manifests
RECIPE="--calls 20 --window-s 1 --threads 2 --geometry 6205-cwru-de --encoder lines --shaft-lines false --kernels linear ${LINE_RANGES---line-tolerance 0.02 --line-background-orders 1}"
run() { # NAME SEED DATA...: train, then evaluate on the size's test set
  NAME=$1; SEED=$2; shift 2
  [ -f "$OUT/$NAME-eval.json" ] && return 0
  # shellcheck disable=SC2086
  "$SPALL" train "$@" --seed "$SEED" $RECIPE --out "$OUT/$NAME.spall" > "$OUT/$NAME-train.json" 2> /dev/null
  "$SPALL" evaluate --model "$OUT/$NAME.spall" --data "$M/cwru-p3-size$K-test.csv" --json "$OUT/$NAME-eval.json" \
    > /dev/null
}
for k in $SEEDS; do
  for i in 1 2 3; do
    s=$((10 * k + i))
    [ -f "$OUT/set-$s/manifest.csv" ] || "$SPALL" dataset --preset cwru-de --seed "$s" \
      --healthy "$CWRU/normal_0_97.mat:X097_DE_time" --out "$OUT/set-$s" --threads 2 > /dev/null 2>&1
  done
  for K in 007 014 021; do
    REAL=$M/cwru-p3-size$K-train.csv
    run "k$k-size$K-realonly" "$k" --data "$M/cwru-p3-size$K-realonly.csv"
    run "k$k-size$K-single" 0 --data "$REAL" --data "$OUT/set-$((10 * k + 1))/manifest.csv"
    run "k$k-size$K-ensemble" 0 --members 3 \
      --data "$REAL" --data "$OUT/set-$((10 * k + 1))/manifest.csv" \
      --data "$REAL" --data "$OUT/set-$((10 * k + 2))/manifest.csv" \
      --data "$REAL" --data "$OUT/set-$((10 * k + 3))/manifest.csv"
  done
done
python3 summarise_p3_seeds.py "$OUT" "$SEEDS"
