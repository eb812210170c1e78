#!/bin/bash
# Issue 14: Table 1 case 3 at the report's scale (66 710 particles, 11 s), native, with
# case 2's settings: E = 1e7 Pa for all materials and the relative-omega CDT on both glass
# pairs. Seeds run one at a time on both cores (SEEDS=1, 2 or 3; run.seed = SEEDS), or
# SEEDS="1 2"-style lists one after the other. JOBS=2 runs that many seeds at a time from
# each listed one, one thread each (SEEDS=2 JOBS=2: seeds 2 and 3 side by side; on 2
# cores more particle-steps per second than one after the other on 2 threads, since 2
# threads give 1.6-1.7x one).
#
# A seed stopped with SIGTERM keeps a checkpoint in OUT/out/segregation-slot-case3/seed-K/
# and continues from it when started again. (Seed 1's checkpoint was committed here while
# it ran over several sessions. It was removed once seed 1 had ended: it stopped at
# t = 10.003 s at the overlap limit, and a resume only repeats that stop; see README.md.)
#
# Usage: HEAPSEG=./heapseg-bin OUT=/work/seg3 SEEDS=1 docs/measured/report-segregation/case3.sh
# then:  /usr/bin/python3 docs/measured/report-segregation/analyse.py OUT/out/segregation-slot-case3
set -e
HEAPSEG=${HEAPSEG:-heapseg}
OUT=${OUT:-/work/seg3}
SEEDS=${SEEDS:-1}
JOBS=${JOBS:-1}
S=(--set materials.glass.youngs_modulus=1e7 --set materials.steel.youngs_modulus=1e7
   --set materials.mirror.youngs_modulus=1e7
   --set pairs.glass/glass.rolling_model=cdt-relative
   --set pairs.glass/steel.rolling_model=cdt-relative)
for k in $SEEDS; do
  if [ "$JOBS" -gt 1 ]; then threads=1; else threads=2; fi
  nice -n 10 "$HEAPSEG" segregation --full --cases 3 --seeds "$JOBS" --set run.seed="$k" \
    --jobs "$JOBS" --threads "$threads" "${S[@]}" --out "$OUT/out"
done
