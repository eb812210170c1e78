#!/bin/bash
# Issue 14, experiment 3: Table 2's "shear modulus" 7e10 Pa (glass) / 2e11 Pa (steel)
# read as Young's modulus (the project's reading) or literally as the shear modulus
# (E = 2G(1 + nu): 1.75e11 / 5.12e11 Pa), against the CI stiffness E = 1e7 Pa, on the
# tiny heap (tests/data/tiny-repose.toml: 0.9 s pour, ~680 x 2 mm glass, 5 cm half slot)
# with the calibration's cdt-relative rolling on both rolling pairs, mu_r(glass/glass)
# = 0.3 (glass/steel stays 0.5). Time step: the scene's own rule, 0.2 of the Rayleigh
# time of the material as read (so the step follows the modulus).
#
# Usage: HEAPSEG=./heapseg-bin OUT=/work/modulus-runs REPO=/work/wt-ens [SEEDS="1 2 3"] ./run.sh [READING...]
#   READING: ci | young | shear | ci-fX (ci with run.time_step_fraction = X)
#   (default: ci, then young and shear alternating by seed)
# One native run per (reading, seed) into $OUT/READING/seed-K, 1 thread, then
# `heapseg analyze` of its final frame (angle, packing) into seed-K/analysis/.
# A finished run (analysis/metrics.json present) is skipped.
set -e
HEAPSEG=${HEAPSEG:-heapseg}
OUT=${OUT:-runs}
REPO=${REPO:-$(git rev-parse --show-toplevel)}
SEEDS=${SEEDS:-1 2 3}
export RAYON_NUM_THREADS=1
mkdir -p "$OUT"
SCENE=$REPO/tests/data/tiny-repose.toml
# the same scene with the three materials keyed by shear_modulus (values set below)
sed 's/^youngs_modulus = 1e7$/shear_modulus = 4e6/' "$SCENE" > "$OUT/tiny-repose-shear.toml"
ROLL="--set pairs.glass/glass.rolling_model=cdt-relative --set pairs.glass/steel.rolling_model=cdt-relative --set pairs.glass/glass.rolling_friction=0.3 --set run.output_interval=0.1"
scene_of() {
  case $1 in
    ci)    echo "$SCENE" ;;
    ci-f*) echo "$SCENE --set run.time_step_fraction=${1#ci-f}" ;;
    young) echo "$SCENE --set materials.glass.youngs_modulus=7e10 --set materials.steel.youngs_modulus=2e11 --set materials.mirror.youngs_modulus=7e10" ;;
    shear) echo "$OUT/tiny-repose-shear.toml --set materials.glass.shear_modulus=7e10 --set materials.steel.shear_modulus=2e11 --set materials.mirror.shear_modulus=7e10" ;;
    *) echo "unknown reading $1" >&2; exit 2 ;;
  esac
}
one() { # READING SEED
  local d=$OUT/$1/seed-$2
  [ -f "$d/analysis/metrics.json" ] && { echo "== $1 seed $2: done, skipped"; return; }
  local s; s=$(scene_of "$1")
  echo "== $1 seed $2: $HEAPSEG run $s $ROLL --set run.seed=$2 --threads 1 --no-vtk --out $d"
  # shellcheck disable=SC2086
  "$HEAPSEG" run $s $ROLL --set run.seed="$2" --threads 1 --no-vtk --out "$d" > "$d.log" 2>&1 || { tail -n 5 "$d.log"; return 1; }
  tail -n 1 "$d.log"
  # shellcheck disable=SC2086
  "$HEAPSEG" analyze "$d" --scene $s $ROLL > "$d.analyze.log" 2>&1
  grep -i "angle" "$d.analyze.log" | head -n 2
}
if [ $# -gt 0 ]; then
  for r in "$@"; do mkdir -p "$OUT/$r"; for k in $SEEDS; do one "$r" "$k"; done; done
else
  mkdir -p "$OUT/ci" "$OUT/young" "$OUT/shear"
  for k in $SEEDS; do one ci "$k"; done
  for k in $SEEDS; do one young "$k"; one shear "$k"; done
fi
