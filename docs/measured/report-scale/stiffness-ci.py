#!/usr/bin/python3
"""Issue 14, experiment 2, last part: Table 2's stiffness (glass 7e10 Pa, steel 2e11 Pa) on
the CI slot `repose-slot-ci`, the largest heap that runs within a few hours here, against
E = 1e7 Pa on the same slot.

Reads the per-seed angles of run.sh's output (ROOT/repose-slot-ci-E7e10-MODEL/mu_r-X/
seed-K/analysis/metrics.json) and the E = 1e7 CI-slot statistics kept in angles.csv
(ci_mean, ci_sd, n_ci). Prints, per mu_r, both means (sd), 7e10 - 1e7 with its Welch 90 %
CI (Welch-Satterthwaite dof, scipy) and the verdict at the 2 deg margin of `heapseg
verify`, the time step, steps and wall time of a run.
Usage: stiffness-ci.py ROOT [MODEL]
"""
import csv
import os
import sys

from welch_stats import finished_runs, run_summary, seeds_to_decide, welch_vs_stored

here = os.path.dirname(os.path.abspath(__file__))
root = sys.argv[1]
model = sys.argv[2] if len(sys.argv) > 2 else "cdt-relative"
ref = {r["mu_r"]: r for r in csv.DictReader(open(os.path.join(here, "angles.csv")))
       if r["E"] == "1e7" and r["model"] == model}
print("model,mu_r,E1e7_mean,E1e7_sd,n_1e7,E7e10_mean,E7e10_sd,n_7e10,diff,ci90_lo,ci90_hi,"
      "verdict,seeds_to_decide,packing_7e10_mean,dt_s,steps_per_run,wall_s_per_run,angles_7e10")
groups = finished_runs([root], f"repose-slot-ci-E7e10-{model}")
for mu in sorted(groups):
    runs = groups[mu]
    b, pk, wall = run_summary(runs)
    r = ref.get(mu)
    if r is None or len(b) < 2:
        continue
    ma, sa, na = float(r["ci_mean"]), float(r["ci_sd"]), int(r["n_ci"])
    mb, sb, nb, diff, lo, hi, verdict = welch_vs_stored(ma, sa, na, b)
    m0 = runs[0][1]
    print(f"{model},{mu},{ma:.2f},{sa:.2f},{na},{mb:.2f},{sb:.2f},{nb},{diff:.2f},{lo:.2f},"
          f"{hi:.2f},{verdict},{'' if verdict != 'inconclusive' else (seeds_to_decide(diff, sa, sb) or '> 1000 (on the margin)')},{pk:.3f},{m0['time_step_s']:.3e},{m0['steps']},{wall:.0f},"
          f"{' '.join(f'{x:.2f}' for x in sorted(b))}")
