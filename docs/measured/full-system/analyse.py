#!/usr/bin/env python3
"""Issue 14, experiment 4 (geometry): full system against half system, per model and mu_r.

Reads the per-seed angles (analysis/metrics.json of every run) of run.sh's output
(FULL/MODEL/mu_r-X/seed-K) and of ../polydispersity/run.sh's monodisperse half-system
runs (HALF/MODEL-mono/mu_r-X/seed-K), prints mean +- sd per group, full - half with its
Welch 90 % CI (scipy's t quantile), and the full heap's left/right flank angles.
Usage: analyse.py FULL HALF
"""
import glob, json, math, os, statistics, sys
from scipy.stats import t as tdist

full, half = sys.argv[1], sys.argv[2]

def angles(pattern):
    out = {}
    for f in sorted(glob.glob(pattern)):
        p = f.split(os.sep)
        mu = p[-4][5:]
        m = json.load(open(f))
        out.setdefault(mu, []).append(m)
    return out

print("model,mu_r,half_mean,half_sd,full_mean,full_sd,full_minus_half,ci90_lo,ci90_hi,full_flank_minus,full_flank_plus")
for model in ["cdt", "cdt-relative"]:
    h = angles(os.path.join(half, f"{model}-mono", "mu_r-*", "seed-*", "analysis", "metrics.json"))
    fu = angles(os.path.join(full, model, "mu_r-*", "seed-*", "analysis", "metrics.json"))
    for mu in sorted(fu):
        a = [m["angle_of_repose_deg"] for m in h.get(mu, [])]
        b = [m["angle_of_repose_deg"] for m in fu[mu]]
        if len(a) < 2 or len(b) < 2:
            continue
        va, vb = statistics.variance(a) / len(a), statistics.variance(b) / len(b)
        se = math.sqrt(va + vb)
        df = (va + vb) ** 2 / (va * va / (len(a) - 1) + vb * vb / (len(b) - 1))
        d = statistics.mean(b) - statistics.mean(a)
        hw = tdist.ppf(0.95, df) * se
        fl = {-1: [], 1: []}
        for m in fu[mu]:
            for x in m["flanks"]:
                fl[x["side"]].append(x["angle_deg"])
        print(model, mu, round(statistics.mean(a), 2), round(statistics.stdev(a), 2),
              round(statistics.mean(b), 2), round(statistics.stdev(b), 2),
              round(d, 2), round(d - hw, 2), round(d + hw, 2),
              round(statistics.mean(fl[-1]), 2) if fl[-1] else "",
              round(statistics.mean(fl[1]), 2) if fl[1] else "", sep=",")
