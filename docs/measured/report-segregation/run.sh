#!/bin/bash
# Issue 14, "segregation at the report's scale": Table 1 case 1 (M_i = 0.01, 9530
# particles fed over 10 s, 11 s simulated) on the report-scale slot of Fig. 9
# (`segregation-slot-case1`, the full 15 cm half slot), native engine, at E = 1e7 Pa for
# all three materials (Table 2's 7e10 Pa needs 84x the steps: about 5 days a run here),
# with the scene's own rolling model (`cdt`, Eq. 35 with the particle's own omega, mu_r
# 0.2 glass/glass and 0.5 glass/steel as in Table 2), 3 seeds, one run per core; then the
# SLM fit of Q (and R) to the ensemble's fine-fraction profile.
#
# Usage: HEAPSEG=./heapseg-bin OUT=/work/seg-full CASES=1 ./run.sh
# About 1 h a run on one core of the 2-core VM (1.93e6 steps; case 2 would be about
# 3x that, case 3 about 7x). Finished runs are reused when started again; SIGINT/SIGTERM
# stops the runs with checkpoints.
set -e
HEAPSEG=${HEAPSEG:-heapseg}
OUT=${OUT:-report-segregation}
CASES=${CASES:-1}
E=(--set materials.glass.youngs_modulus=1e7 --set materials.steel.youngs_modulus=1e7
   --set materials.mirror.youngs_modulus=1e7)
"$HEAPSEG" segregation --full --cases "$CASES" --seeds 3 --jobs 2 --threads 1 "${E[@]}" \
  --out "$OUT/out" | tee "$OUT/segregation.txt"
for c in ${CASES//,/ }; do
  "$HEAPSEG" slm fit --scene "segregation-slot-case$c" "${E[@]}" \
    --profile "$OUT/out/segregation-slot-case$c" --out "$OUT/fit-case$c" | tee "$OUT/fit-case$c.txt"
done
for c in ${CASES//,/ }; do
  /usr/bin/env python3 "$(dirname "$0")/analyse.py" "$OUT/out/segregation-slot-case$c" > "$OUT/seeds-case$c.csv"
done
