#!/bin/sh
# Commissioning the CWRU drive end over five seeds (docs/results.md, "Commissioning the CWRU drive end"): for each
# seed k and each member count M, `spall commission` on the healthy record's first half (the machine description and
# healthy manifest of that section), then `spall evaluate` on cwru-p2-test.csv. Run from docs/protocols/ after
# `cargo build --release`; the table comes from summarise_commission_seeds.py.
# Usage: sh run_commission_seeds.sh [OUT_DIR [SEEDS [MEMBERS]]]   (default /tmp/spall-cs, "0 1 2 3 4", "1 3")
set -e
OUT=${1:-/tmp/spall-cs}
SEEDS=${2:-0 1 2 3 4}
MEMBERS=${3:-1 3}
THREADS=${THREADS:-1}
SPALL=${SPALL:-../../target/release/spall}
CWRU=${SPALL_CWRU_DIR:-../shared/data/cwru}
case $CWRU in /*) ;; *) CWRU=$(cd ../.. && cd "$CWRU" && pwd) ;; esac
mkdir -p "$OUT"
cat > "$OUT/cwru-de.toml" <<'TOML'
id = "cwru-de"
bearing = "6205-cwru-de"
speeds_rpm = [1797, 1772, 1750, 1730]
sample_rate_hz = 12000
TOML
printf 'file,label,group,rpm,sample_rate_hz,channel,start_s,end_s\n%s,healthy,normal,1796,48000,X097_DE_time,,2.54\n' \
  "$CWRU/normal_0_97.mat" > "$OUT/healthy.csv"
for m in $MEMBERS; do
  for k in $SEEDS; do
    NAME=m$m-s$k
    [ -f "$OUT/$NAME-eval.json" ] && continue
    "$SPALL" commission --machine "$OUT/cwru-de.toml" --healthy "$OUT/healthy.csv" --out "$OUT/$NAME.spall" \
      --report "$OUT/$NAME-report.json" --threads "$THREADS" --seed "$k" --members "$m" > /dev/null 2>&1
    "$SPALL" evaluate --model "$OUT/$NAME.spall" --data cwru-p2-test.csv --json "$OUT/$NAME-eval.json" > /dev/null
  done
done
