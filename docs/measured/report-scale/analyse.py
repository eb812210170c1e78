#!/usr/bin/env python3
"""Issue 14, experiment 2: report-scale slot against the CI slot, per model and mu_r.

Reads per-seed angles (analysis/metrics.json) of run.sh's output (SCALE/E<E>-MODEL/
mu_r-X/seed-K) and of the CI-scale runs of ../polydispersity/run.sh (CI/MODEL-mono/...),
prints mean (sd) per group, report-scale - CI-scale with its Welch 90 % CI (scipy), the
particle count and the fitted flank (top, toe) of the report-scale heaps.
Usage: analyse.py SCALE CI [E]
"""
import glob, json, math, os, statistics, sys
from scipy.stats import t as tdist

scale, ci = sys.argv[1], sys.argv[2]
E = sys.argv[3] if len(sys.argv) > 3 else "1e7"

def runs(pattern):
    out = {}
    for f in sorted(glob.glob(pattern)):
        mu = f.split(os.sep)[-4][5:]
        out.setdefault(mu, []).append(json.load(open(f)))
    return out

print("model,E,mu_r,ci_mean,ci_sd,n_ci,scale_mean,scale_sd,n_scale,scale_minus_ci,ci90_lo,ci90_hi,particles,flank_top_m,flank_toe_m")
for model in ["cdt-relative", "cdt"]:
    a_runs = runs(os.path.join(ci, f"{model}-mono", "mu_r-*", "seed-*", "analysis", "metrics.json"))
    b_runs = runs(os.path.join(scale, f"E{E}-{model}", "mu_r-*", "seed-*", "analysis", "metrics.json"))
    for mu in sorted(b_runs):
        a = [m["angle_of_repose_deg"] for m in a_runs.get(mu, [])]
        b = [m["angle_of_repose_deg"] for m in b_runs[mu]]
        if len(b) < 2:
            continue
        top = statistics.mean(m["flanks"][0]["top"] for m in b_runs[mu])
        toe = statistics.mean(m["flanks"][0]["toe"] for m in b_runs[mu])
        n = statistics.mean(m["particles"] for m in b_runs[mu])
        if len(a) >= 2:
            va, vb = statistics.variance(a) / len(a), statistics.variance(b) / len(b)
            se = math.sqrt(va + vb)
            df = (va + vb) ** 2 / (va * va / (len(a) - 1) + vb * vb / (len(b) - 1))
            d = statistics.mean(b) - statistics.mean(a)
            hw = tdist.ppf(0.95, df) * se
            diff = [round(d, 2), round(d - hw, 2), round(d + hw, 2)]
            ca = [round(statistics.mean(a), 2), round(statistics.stdev(a), 2), len(a)]
        else:
            diff, ca = ["", "", ""], ["", "", len(a)]
        print(model, E, mu, *ca, round(statistics.mean(b), 2), round(statistics.stdev(b), 2), len(b),
              *diff, round(n), round(top, 4), round(toe, 4), sep=",")
