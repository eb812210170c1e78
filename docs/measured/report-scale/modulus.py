#!/usr/bin/python3
"""Issue 14, experiment 2: the report-scale slot at E = 1e8 Pa against E = 1e7 Pa.

Reads the per-seed angles and packing fractions of run.sh's E=1e8 output
(SCALE/E1e8-MODEL/mu_r-X/seed-K/analysis/metrics.json; several SCALE roots may be given)
and the E = 1e7 report-scale statistics kept in angles.csv (scale_mean, scale_sd, n_scale:
the E = 1e7 runs themselves were on an earlier machine). Prints, per model and mu_r, both
means (sd), 1e8 - 1e7 with its Welch 90 % CI (Welch-Satterthwaite dof, scipy) and the
verdict at the 2 deg margin of `heapseg verify`, then the wall time and steps of a run.
Usage: modulus.py SCALE [SCALE ...]
"""
import csv
import os
import sys

from welch_stats import finished_runs, run_summary, welch_vs_stored

here = os.path.dirname(os.path.abspath(__file__))
ref = {(r["model"], r["mu_r"]): r for r in csv.DictReader(open(os.path.join(here, "angles.csv")))
       if r["E"] == "1e7"}
print("model,mu_r,E1e7_mean,E1e7_sd,n_1e7,E1e8_mean,E1e8_sd,n_1e8,diff,ci90_lo,ci90_hi,verdict,"
      "packing_1e8_mean,wall_s_per_run,steps_per_run,angles_1e8")
for model in ["cdt-relative", "cdt"]:
    groups = finished_runs(sys.argv[1:], f"E1e8-{model}")
    for mu in sorted(groups):
        runs = groups[mu]
        b, pk, wall = run_summary(runs)
        r = ref.get((model, mu))
        if r is None or len(b) < 2:
            continue
        ma, sa, na = float(r["scale_mean"]), float(r["scale_sd"]), int(r["n_scale"])
        mb, sb, nb, d, lo, hi, verdict = welch_vs_stored(ma, sa, na, b)
        steps = runs[0][1]["steps"]
        print(f"{model},{mu},{ma:.2f},{sa:.2f},{na},{mb:.2f},{sb:.2f},{nb},{d:.2f},{lo:.2f},{hi:.2f},"
              f"{verdict},{pk:.3f},{wall:.0f},{steps},{' '.join(f'{x:.2f}' for x in sorted(b))}")
