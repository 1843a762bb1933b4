#!/bin/sh
# Train the shipped default model (models/README.md): an ensemble of three members, one per draw of the cwru-de
# preset (dataset seeds 1, 2 and 3), each searched and fitted on its own draw. Run from the project root after
# `cargo build --release`.
# Usage: sh models/train_default.sh [HEALTHY_FILE [DATASET_DIR]]
#   HEALTHY_FILE: the CWRU healthy record normal_0_97.mat (default $SPALL_CWRU_DIR/normal_0_97.mat, SPALL_CWRU_DIR
#   default ../shared/data/cwru); DATASET_DIR: default /tmp/spall-default-set, one sub-folder per draw (datasets never
#   go in the repo).
set -e
HEALTHY=${1:-${SPALL_CWRU_DIR:-../shared/data/cwru}/normal_0_97.mat}
SET=${2:-/tmp/spall-default-set}
SPALL=${SPALL:-target/release/spall}
SEEDS="1 2 3"
if [ ! -f "$HEALTHY" ]; then
  echo "train_default.sh: no healthy record at $HEALTHY: give the path of normal_0_97.mat as the first argument" \
    "or set SPALL_CWRU_DIR to the CWRU data set's folder" >&2
  exit 1
fi
# The healthy baseline: the healthy record's first half (0-2.541 s) as recorded; the second half is the test's.
mkdir -p "$SET"
HEALTHY_ABS=$(cd "$(dirname "$HEALTHY")" && pwd)/$(basename "$HEALTHY")
printf 'file,label,group,rpm,sample_rate_hz,channel,start_s,end_s\n%s,healthy,normal,1796.0,48000,X097_DE_time,,2.541\n' \
  "$HEALTHY_ABS" > "$SET/baseline.csv"
DATA=""
for s in $SEEDS; do
  [ -f "$SET/draw-$s/manifest.csv" ] || "$SPALL" dataset --preset cwru-de --seed "$s" \
    --healthy "$HEALTHY:X097_DE_time" --out "$SET/draw-$s" --threads 2 > /dev/null
  DATA="$DATA --data $SET/draw-$s/manifest.csv"
done
# shellcheck disable=SC2086
"$SPALL" train $DATA --members 3 --baseline "$SET/baseline.csv" --out models/default.spall --calls 20 --seed 0 --window-s 1 \
  --threads 2 --geometry 6205-cwru-de --encoder lines --shaft-lines false --kernels linear \
  --line-tolerance 0.02 --line-background-orders 1 \
  --rig "CWRU drive end 6205 (simulated faults, cwru-de preset drawn with seeds 1-3, one member each, mixed with the real healthy record's first half)" \
  > /tmp/spall-default-train.json
"$SPALL" model inspect models/default.spall > models/default.json
