#!/bin/bash
# Issue 14, experiment 4 (geometry): the half system (repose-slot-ci, frictionless
# symmetry plane at x = 0) against the full system it stands for
# (repose-slot-ci-full.toml beside this script: both halves, steel end walls, double
# feed plate and rate), for `cdt` and `cdt-relative`, mu_r 0.1, 0.3, 0.5, 3 seeds.
# The half-system numbers are those of ../polydispersity (monodisperse rows, same binary).
# Usage: HEAPSEG=./heapseg-bin OUT=/work/full JOBS=2 ./run.sh [MODEL...]
set -e
HEAPSEG=${HEAPSEG:-heapseg}
OUT=${OUT:-full-runs}
JOBS=${JOBS:-2}
HERE=$(cd "$(dirname "$0")" && pwd)
MODELS=${*:-cdt-relative cdt}
mkdir -p "$OUT"
for m in $MODELS; do
  d="$OUT/$m"
  # shellcheck disable=SC2086
  "$HEAPSEG" calibrate repose --scene "$HERE/repose-slot-ci-full.toml" --mu-r 0.1,0.3,0.5 \
    --seeds 3 --jobs "$JOBS" --threads 1 \
    --set pairs.glass/glass.rolling_model=$m --set pairs.glass/steel.rolling_model=$m \
    --out "$d" > "$d.log" 2>&1
  echo "== full $m"; cat "$d/calibration.csv"
done
