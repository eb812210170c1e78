#!/bin/bash
# Issue 14, experiments 5 and 6, on repose-slot-ci (native engine, 3 seeds per point).
#  5: one CDT ingredient switched at a time from `cdt` (Eq. 35: own omega + set-valued
#     limiter, arm L_i, total |Fn|) toward `cdt-relative` (LIGGGHTS: relative omega +
#     per-contact cap, arm R*, elastic Fn), on both rolling pairs (glass/glass, whose
#     mu_r is swept, and glass/steel at 0.5), as in the README's calibration table.
#  6: `cdt-explicit` (Eq. 35 per contact, no limiter) at time-step fractions 0.2, 0.1,
#     0.05 against the limited `cdt` at the same fractions (MU6=0.5 for the second mu_r).
#  rel-*: the reverse single switches, from cdt-relative toward cdt (additivity check).
# Usage: HEAPSEG=./heapseg-bin OUT=runs [SEEDS=3] [MU6=0.3] ./run.sh [CONFIG...]   (default: all, in this order)
# Each config is one `heapseg calibrate repose` into $OUT/CONFIG; finished runs are reused.
set -e
HEAPSEG=${HEAPSEG:-heapseg}
OUT=${OUT:-runs}
both() { # KEY=VALUE on both rolling pairs
  echo --set pairs.glass/glass.$1 --set pairs.glass/steel.$1
}
args() {
  case $1 in
    cdt)       echo "--mu-r 0.1,0.3,0.5 $(both rolling_model=cdt)" ;;
    arm)       echo "--mu-r 0.1,0.3,0.5 $(both rolling_model=cdt) $(both rolling_arm=r-star)" ;;
    load)      echo "--mu-r 0.1,0.3,0.5 $(both rolling_model=cdt) $(both rolling_load=elastic)" ;;
    omega)     echo "--mu-r 0.1,0.3,0.5 $(both rolling_model=cdt) $(both rolling_omega=relative)" ;;
    relative)  echo "--mu-r 0.1,0.3,0.5 $(both rolling_model=cdt-relative)" ;;
    # the reverse single switches, from cdt-relative toward cdt
    rel-arm)   echo "--mu-r 0.1,0.3,0.5 $(both rolling_model=cdt-relative) $(both rolling_arm=contact)" ;;
    rel-load)  echo "--mu-r 0.1,0.3,0.5 $(both rolling_model=cdt-relative) $(both rolling_load=total)" ;;
    rel-omega) echo "--mu-r 0.1,0.3,0.5 $(both rolling_model=cdt-relative) $(both rolling_omega=own)" ;;
    explicit-f*) echo "--mu-r ${MU6:-0.3} $(both rolling_model=cdt-explicit) --set run.time_step_fraction=${1#explicit-f}" ;;
    cdt-f*)    echo "--mu-r ${MU6:-0.3} $(both rolling_model=cdt) --set run.time_step_fraction=${1#cdt-f}" ;;
    *) echo "unknown config $1" >&2; exit 2 ;;
  esac
}
configs=${*:-arm load omega explicit-f0.2 explicit-f0.1 explicit-f0.05 cdt-f0.1 cdt-f0.05 cdt relative rel-arm rel-load rel-omega}
[ -n "$MU6" ] && OUT=$OUT/mu$MU6
mkdir -p "$OUT"
for c in $configs; do
  a=$(args "$c")
  echo "== $c: $HEAPSEG calibrate repose --seeds ${SEEDS:-3} --jobs 1 --threads 1 --out $OUT/$c $a"
  # shellcheck disable=SC2086
  "$HEAPSEG" calibrate repose --seeds ${SEEDS:-3} --jobs 1 --threads 1 --out "$OUT/$c" $a > "$OUT/$c.log" 2>&1
  tail -n 8 "$OUT/$c.log"
done
