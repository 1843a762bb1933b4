#!/bin/sh
# Record 197 (OR014, graded Y2) against the levers that might reach it (docs/results.md, "Record 197 (OR014): the
# levers measured"): for ensemble seeds k = 0..4, draws 10k+1 .. 10k+3 of the `cwru-de` preset (the draws of
# run_ensemble.sh) and of cwru-de-light-housing.toml; one and three members of the recipe (line encoder without
# the shaft lines, linear SVM, 1 s windows, 20 calls, train seed 0) per configuration:
#   whole        the preset, the whole band, line tolerance and background searched
#   whole-fixed  the same with tolerance 0.02 and background 1 order fixed (the shipped recipe)
#   whole-tol1   the same with tolerance 0.01 and background 1 order fixed
#   band         the preset, demodulated in 2-5.5 kHz, tolerance and background searched
#   band-fixed   the preset, demodulated in 2-5.5 kHz, tolerance and background fixed
#   light        the light-housing draws (their faults ring at 3-5.5 kHz), the whole band, searched
#   light-band   the light-housing draws, demodulated in 2-5.5 kHz, searched
# each evaluated on cwru-p2-test.csv (written for $SPALL_CWRU_DIR into OUT_DIR/manifests), then the table.
# Run from docs/protocols/ after `cargo build --release`.
# Usage: sh run_or014_levers.sh [OUT_DIR [CONFIGS [SEEDS]]]   (default /tmp/spall-or014, all seven, "0 1 2 3 4")
set -e
OUT=${1:-/tmp/spall-or014}
CONFIGS=${2:-whole whole-fixed whole-tol1 band band-fixed light light-band}
FIXED="--line-tolerance 0.02 --line-background-orders 1"
SEEDS=${3:-0 1 2 3 4}
SPALL=${SPALL:-../../target/release/spall}
CWRU=${SPALL_CWRU_DIR:-../shared/data/cwru}
case $CWRU in /*) ;; *) CWRU=../../$CWRU ;; esac
mkdir -p "$OUT"
python3 make_cwru_p23.py "$OUT/manifests"
for c in $CONFIGS; do
  case $c in
    whole) SET=preset EXTRA="" ;;
    whole-fixed) SET=preset EXTRA="$FIXED" ;;
    whole-tol1) SET=preset EXTRA="--line-tolerance 0.01 --line-background-orders 1" ;;
    band) SET=preset EXTRA="--demodulation 2000:5500" ;;
    band-fixed) SET=preset EXTRA="--demodulation 2000:5500 $FIXED" ;;
    light) SET=light EXTRA="--sample-rate-hz 12000" ;;
    light-band) SET=light EXTRA="--sample-rate-hz 12000 --demodulation 2000:5500" ;;
    *) echo "unknown configuration $c" >&2; exit 2 ;;
  esac
  for k in $SEEDS; do
    for i in 1 2 3; do
      s=$((10 * k + i))
      if [ ! -f "$OUT/$SET-$s/manifest.csv" ]; then
        if [ "$SET" = preset ]; then FROM="--preset cwru-de"; else FROM="--spec cwru-de-light-housing.toml"; fi
        # shellcheck disable=SC2086
        "$SPALL" dataset $FROM --seed "$s" --healthy "$CWRU/normal_0_97.mat:X097_DE_time" --out "$OUT/$SET-$s" \
          --threads 2 > /dev/null 2>&1
      fi
    done
    for m in 1 3; do
      DATA=""
      for i in $(seq 1 "$m"); do DATA="$DATA --data $OUT/$SET-$((10 * k + i))/manifest.csv"; done
      # shellcheck disable=SC2086
      "$SPALL" train $DATA --members "$m" --out "$OUT/$c-k$k-m$m.spall" --calls 20 --seed 0 --window-s 1 --threads 2 \
        --geometry 6205-cwru-de --encoder lines --shaft-lines false --kernels linear $EXTRA \
        > "$OUT/$c-train-k$k-m$m.json" 2> /dev/null
      "$SPALL" evaluate --model "$OUT/$c-k$k-m$m.spall" --data "$OUT/manifests/cwru-p2-test.csv" \
        --json "$OUT/$c-eval-k$k-m$m.json" > /dev/null
    done
  done
done
python3 summarise_or014_levers.py "$OUT" "$CONFIGS" "$SEEDS"
