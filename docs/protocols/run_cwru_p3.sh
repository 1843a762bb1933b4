#!/bin/sh
# Protocol 3 on real CWRU drive-end data: real inner/outer race records of one fault size, alone (with the healthy
# record's first half) or augmented with the simulated set (`cwru-de` preset, which brings the healthy class cut
# from the same first half), tested on the two other sizes (ball records as an unknown label) and the healthy
# record's second half. Run from docs/protocols/ after `cargo build --release`.
# Usage: sh run_cwru_p3.sh [OUT_DIR] [ENCODER] [WINDOW_S] [EXTRA_TRAIN_ARGS TAG]   (default /tmp/spall-p3, lines, 0.5)
# e.g. sh run_cwru_p3.sh /tmp/spall-p3 lines 1 "--kernels linear --shaft-lines false" -lin-ns
# The data set: $SPALL_CWRU_DIR (default ../shared/data/cwru from the project root); the manifests for it are
# written into OUT_DIR/manifests by make_cwru_p23.py, the healthy record is given to `spall dataset --healthy`.
set -e
OUT=${1:-/tmp/spall-p3}
ENC=${2:-lines}
W=${3:-0.5}
EXTRA=${4:-}
TAG=${5:-}
SPALL=${SPALL:-../../target/release/spall}
CWRU=${SPALL_CWRU_DIR:-../shared/data/cwru}
case $CWRU in /*) ;; *) CWRU=../../$CWRU ;; esac
mkdir -p "$OUT"
python3 make_cwru_p23.py "$OUT/manifests"
M=$OUT/manifests
# cwru-de-v2.toml is the `cwru-de` preset under the name protocol 2 gives it.
[ -f "$OUT/sim/manifest.csv" ] || "$SPALL" dataset --spec cwru-de-v2.toml \
  --healthy "$CWRU/normal_0_97.mat:X097_DE_time" --out "$OUT/sim" --threads 2 > /dev/null 2>&1
for K in 007 014 021; do
  for MODE in realonly augmented; do
    NAME="size$K-$MODE-$ENC-w$W$TAG"
    if [ "$MODE" = realonly ]; then DATA="--data $M/cwru-p3-size$K-realonly.csv"; else
      DATA="--data $M/cwru-p3-size$K-train.csv --data $OUT/sim/manifest.csv"; fi
    START=$(date +%s.%N)
    # shellcheck disable=SC2086
    "$SPALL" train $DATA --out "$OUT/$NAME.spall" --calls 20 --seed 0 --window-s "$W" --threads 2 \
      --geometry 6205-cwru-de --encoder "$ENC" --rig "CWRU drive end" $EXTRA > "$OUT/$NAME-train.json" 2> /dev/null
    END=$(date +%s.%N)
    "$SPALL" evaluate --model "$OUT/$NAME.spall" --data "$M/cwru-p3-size$K-test.csv" --json "$OUT/$NAME-eval.json" \
      > "$OUT/$NAME-eval.txt"
    python3 summarise_p2.py "$OUT" "$NAME" "$(echo "$END - $START" | bc)"
  done
done
