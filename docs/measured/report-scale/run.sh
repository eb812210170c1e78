#!/bin/bash
# Issue 14, experiment 2 (scale): the Table 3 calibration on the report-scale slot
# `repose-slot` (the full 15 cm half slot of Fig. 9, 10 mm thick, a 6 s pour of ~4540
# monodisperse 2 mm glass spheres, 7 s simulated) instead of the CI one (7 cm, 1.2 s
# pour, ~900 spheres), at Young's modulus E (all three materials), for the report's
# own-omega CDT (`cdt`, Eq. 35) and LIGGGHTS' relative CDT (`cdt-relative`), mu_r on
# glass/glass (glass/steel 0.5), 3 seeds each, one run per core.
#
# Usage: HEAPSEG=./heapseg-bin OUT=/work/scale E=1e7 MU=0.1,0.3,0.5 ./run.sh [MODEL...]
# Writes $OUT/E$E-MODEL (calibration.csv, .svg and every run); finished runs are reused.
# SCENE=NAME runs another built-in slot (into $OUT/NAME-E$E-MODEL); STEEL_E sets the
# steel modulus apart (Table 2: 2e11 beside glass 7e10; default: E).
set -e
HEAPSEG=${HEAPSEG:-heapseg}
OUT=${OUT:-scale-runs}
E=${E:-1e7}
SCENE=${SCENE:-repose-slot}
STEEL_E=${STEEL_E:-$E}
MU=${MU:-0.1,0.3,0.5}
JOBS=${JOBS:-2}
MODELS=${*:-cdt-relative cdt}
mkdir -p "$OUT"
for m in $MODELS; do
  d="$OUT/E$E-$m"
  [ "$SCENE" = repose-slot ] || d="$OUT/$SCENE-E$E-$m"
  # shellcheck disable=SC2086
  "$HEAPSEG" calibrate repose --scene "$SCENE" --mu-r "$MU" --seeds 3 --jobs "$JOBS" --threads 1 \
    --set materials.glass.youngs_modulus=$E --set materials.steel.youngs_modulus=$STEEL_E \
    --set materials.mirror.youngs_modulus=$E \
    --set pairs.glass/glass.rolling_model=$m --set pairs.glass/steel.rolling_model=$m \
    --out "$d" > "$d.log" 2>&1
  echo "== E=$E $m"; cat "$d/calibration.csv"
done
