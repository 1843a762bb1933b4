#!/bin/sh
# Ensembles over simulated-set draws (docs/results.md, "Ensembles over simulated-set draws"): for each ensemble seed
# k = 0..4 the cwru-de preset is drawn with the dataset seeds 10k+1 .. 10k+5, and a model of M members (M in
# MEMBER_COUNTS) is trained on the first M of them with the shipped recipe (line encoder without the shaft lines,
# linear SVM, 1 s windows, 20 calls, train seed 0), then evaluated on cwru-p2-test.csv (written for
# $SPALL_CWRU_DIR into OUT_DIR/manifests). M = 1 is the single-model recipe on one draw. Wall time of each `spall
# train` goes to OUT_DIR/time-kK-mM (seconds, /usr/bin/time). Run from docs/protocols/ after `cargo build --release`.
# LINE_RANGES are the recipe's line tolerance and background: fixed (the default, the shipped recipe) or "" to
# search them (docs/results.md, "Fixed line tolerance and background").
# Usage: sh run_ensemble.sh [OUT_DIR [MEMBER_COUNTS [SEEDS [LINE_RANGES]]]]
#   (default /tmp/spall-ens, "1 3 5", "0 1 2 3 4", "--line-tolerance 0.02 --line-background-orders 1")
set -e
OUT=${1:-/tmp/spall-ens}
COUNTS=${2:-1 3 5}
SEEDS=${3:-0 1 2 3 4}
LINE_RANGES=${4---line-tolerance 0.02 --line-background-orders 1}
SPALL=${SPALL:-../../target/release/spall}
CWRU=${SPALL_CWRU_DIR:-../shared/data/cwru}
case $CWRU in /*) ;; *) CWRU=../../$CWRU ;; esac
mkdir -p "$OUT"
python3 make_cwru_p23.py "$OUT/manifests"
MOST=$(for m in $COUNTS; do echo "$m"; done | sort -n | tail -1)
for k in $SEEDS; do
  for i in $(seq 1 "$MOST"); do
    s=$((10 * k + i))
    [ -f "$OUT/set-$s/manifest.csv" ] || "$SPALL" dataset --preset cwru-de --seed "$s" \
      --healthy "$CWRU/normal_0_97.mat:X097_DE_time" --out "$OUT/set-$s" --threads 2 > /dev/null 2>&1
  done
  for m in $COUNTS; do
    DATA=""
    for i in $(seq 1 "$m"); do DATA="$DATA --data $OUT/set-$((10 * k + i))/manifest.csv"; done
    # shellcheck disable=SC2086
    /usr/bin/time -f "%e" -o "$OUT/time-k$k-m$m" "$SPALL" train $DATA --members "$m" --out "$OUT/m-k$k-m$m.spall" \
      --calls 20 --seed 0 --window-s 1 --threads 2 --geometry 6205-cwru-de --encoder lines --shaft-lines false \
      --kernels linear $LINE_RANGES > "$OUT/train-k$k-m$m.json" 2> /dev/null
    "$SPALL" evaluate --model "$OUT/m-k$k-m$m.spall" --data "$OUT/manifests/cwru-p2-test.csv" \
      --json "$OUT/eval-k$k-m$m.json" > "$OUT/eval-k$k-m$m.txt"
  done
done
python3 summarise_ensemble.py "$OUT" "$COUNTS" "$SEEDS"
