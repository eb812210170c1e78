"""Welch's difference of two means with its 90 % CI and the 2-degree angle verdict of
`heapseg verify` (equivalent / different / inconclusive), for the report-scale scripts."""
import glob
import json
import math
import os
import statistics

from scipy.stats import t as tdist


def welch_vs_stored(ma, sa, na, b, margin=2.0):
    """Stored side (mean ma, sd sa, n na) against the samples b: returns (mean_b, sd_b,
    n_b, diff = mean_b - ma, lo, hi, verdict), the CI with Welch-Satterthwaite dof."""
    mb, sb, nb = statistics.mean(b), statistics.stdev(b), len(b)
    va, vb = sa * sa / na, sb * sb / nb
    se = math.sqrt(va + vb)
    dof = (va + vb) ** 2 / (va * va / (na - 1) + vb * vb / (nb - 1))
    h = tdist.ppf(0.95, dof) * se
    d = mb - ma
    lo, hi = d - h, d + h
    verdict = ("equivalent" if -margin < lo and hi < margin else
               "different" if lo > margin or hi < -margin else "inconclusive")
    return mb, sb, nb, d, lo, hi, verdict


def seeds_to_decide(d, sa, sb, margin=2.0, limit=1000):
    """Seeds per side that would decide a row at these sds and this difference (the same
    count on both sides), or None beyond `limit` (a difference on the margin never is)."""
    gap = abs(abs(d) - margin)
    for n in range(2, limit + 1):
        va, vb = sa * sa / n, sb * sb / n
        dof = (va + vb) ** 2 / (va * va / (n - 1) + vb * vb / (n - 1))
        if tdist.ppf(0.95, dof) * math.sqrt(va + vb) < gap:
            return n
    return None


def run_summary(runs):
    """The angles of `finished_runs` entries, their mean packing fraction and mean wall
    time of a run (s)."""
    angles = [a["angle_of_repose_deg"] for a, _ in runs]
    packing = statistics.mean(a["packing_fraction"] for a, _ in runs)
    wall = statistics.mean(m["wall_time_s"] for _, m in runs)
    return angles, packing, wall


def finished_runs(roots, name):
    """Finished calibrate runs under ROOT/NAME/mu_r-X/seed-K for every root, by mu_r (as
    text): lists of (analysis metrics, run metrics). Runs still going are skipped."""
    groups = {}
    for root in roots:
        for d in glob.glob(os.path.join(root, name, "mu_r-*", "seed-*")):
            if not os.path.exists(os.path.join(d, "analysis", "metrics.json")):
                continue  # still running
            mu = os.path.basename(os.path.dirname(d))[5:]
            a = json.load(open(os.path.join(d, "analysis", "metrics.json")))
            m = json.load(open(os.path.join(d, "metrics.json")))
            groups.setdefault(mu, []).append((a, m))
    return groups
