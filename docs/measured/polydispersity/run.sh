#!/bin/bash
# Issue 14, experiment 4 (polydispersity): the Table 3 calibration on repose-slot-ci
# (~900 glass spheres, 2 mm mean, 10 mm half slot, E = 1e7 Pa) monodisperse against
# +-10 % polydisperse (species.coarse.size_spread = 0.1: 7 equal-width size classes,
# 1.8-2.2 mm, fed in equal numbers), for the report's own-omega CDT (Eq. 35, `cdt`) and
# LIGGGHTS' relative CDT (`cdt-relative`), mu_r 0.1, 0.3, 0.5 on glass/glass (glass/steel
# stays 0.5), 3 seeds each, one run per core.
#
# Usage: HEAPSEG=./heapseg-bin OUT=/work/poly ./run.sh [MODEL...]
# Writes $OUT/MODEL-mono and $OUT/MODEL-poly (calibration.csv, .svg and every run);
# finished runs are reused.
set -e
HEAPSEG=${HEAPSEG:-heapseg}
OUT=${OUT:-poly-runs}
MODELS=${*:-cdt cdt-relative}
for m in $MODELS; do
  roll="--set pairs.glass/glass.rolling_model=$m --set pairs.glass/steel.rolling_model=$m"
  for size in mono poly; do
    extra=""
    [ "$size" = poly ] && extra="--set species.coarse.size_spread=0.1"
    # shellcheck disable=SC2086
    "$HEAPSEG" calibrate repose --mu-r 0.1,0.3,0.5 --seeds 3 --jobs 2 --threads 1 \
      $roll $extra --out "$OUT/$m-$size" > "$OUT/$m-$size.log" 2>&1
    echo "== $m $size"; cat "$OUT/$m-$size/calibration.csv"
  done
done
