#!/bin/bash
# Issue 14 (found in case 3): the rotation of one sphere squeezed by several walls, after
# an initial spin of 1 rad/s, step by step, for the rolling models and engines given.
# A 2 mm glass sphere (E = 1e7 Pa, nu = 0.25, mu = 0.5, mu_r = 0.3, e = 0.5), dt = 0.2 of
# the Rayleigh time (1.712e-5 s), 3D. Walls: "2" = floor + ceiling, "4" = floor, ceiling
# and the two x walls, each overlapping the sphere by 20 um (2 % of the radius; normal
# force 0.02 N per wall, 200 times its weight). omega_y starts at 1 rad/s: every wall
# normal is perpendicular to it, so no torsion part is removed and each wall's rolling
# torque acts on omega_y in full.
#
# Usage: HEAPSEG=heapseg OUT=/tmp/probe docs/measured/rolling-multicontact/probe.sh
# prints one line per (walls, engine, model): omega_y after steps 0..9, rad/s.
set -e
HEAPSEG=${HEAPSEG:-heapseg}
OUT=${OUT:-/tmp/rolling-multicontact}
mkdir -p "$OUT"
wall() { printf '[[walls]]\nname = "%s"\nkind = "plane"\npoint = [%s, 0.0, %s]\nnormal = [%s, 0.0, %s]\nmaterial = "glass"\n' "$@"; }
scene() { # walls model mu_r
  local n=$1 m=$2 mur=$3
  echo "name = \"probe-$n-$m\""
  echo 'dimension = 3
[domain]
min = [-0.01, -0.01, -0.01]
max = [0.01, 0.01, 0.01]
[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poisson_ratio = 0.25
[[pairs]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5'
  echo "rolling_friction = $mur"
  echo "rolling_model = \"$m\""
  echo '[[species]]
name = "ball"
diameter = 0.002
material = "glass"'
  wall floor 0.0 0.0 0.0 1.0
  wall ceiling 0.0 0.00196 0.0 -1.0
  if [ "$n" = 4 ]; then
    wall left 0.0 0.0 1.0 0.0
    wall right 0.00196 0.0 -1.0 0.0
  fi
  echo '[[particles]]
species = "ball"
position = [0.00098, 0.0, 0.00098]
omega = [0.0, 1.0, 0.0]
[run]
time_step_fraction = 0.2
duration = 1.6e-4
output_interval = 1e-6'
}
for n in 2 4; do
  for run in "native cdt-relative 0.3" "native cdt 0.3" "native none 0.0" \
             "liggghts cdt-relative 0.3" "liggghts none 0.0"; do
    set -- $run
    eng=$1 m=$2 mur=$3
    command -v liggghts >/dev/null 2>&1 || [ "$eng" = native ] || continue
    d="$OUT/$n-$eng-$m"
    scene "$n" "$m" "$mur" > "$d.toml"
    "$HEAPSEG" run "$d.toml" --engine "$eng" --no-vtk --out "$d" > "$d.log" 2>&1
    printf '%s walls, %-8s %-12s' "$n" "$eng" "$m"
    for f in $(ls "$d"/frames/*.csv | sort | head -10); do
      awk -F, 'NR > 2 { printf " %+.3g", $11 }' "$f"
    done
    echo
  done
done
