#!/bin/sh
# Protocol 1 (nested cross-validation on real CWRU drive-end data only): every figure of docs/results.md's
# protocol-1 section. Run from docs/protocols/ after `cargo build --release`; about 10 s on 2 cores.
# Usage: sh run_cwru_p1.sh [OUT_DIR]   (default /tmp/spall-p1)
set -e
OUT=${1:-/tmp/spall-p1}
SPALL=${SPALL:-../../target/release/spall}
mkdir -p "$OUT"
for W in 1 0.5; do
  for K in 007 014 021; do
    "$SPALL" train --data cwru-p1-hold$K-train.csv --out "$OUT/hold$K-w$W.spall" --calls 20 --seed 0 \
      --window-s $W --rig "CWRU drive end (12 kHz faults, healthy decimated from 48 kHz)" \
      > "$OUT/hold$K-w$W-train.json"
    "$SPALL" evaluate --model "$OUT/hold$K-w$W.spall" --data cwru-p1-hold$K-test.csv \
      --json "$OUT/hold$K-w$W-eval.json" > "$OUT/hold$K-w$W-eval.txt"
  done
done
python3 summarise_p1.py "$OUT"
