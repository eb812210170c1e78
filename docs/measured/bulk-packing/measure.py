#!/usr/bin/env python3
"""Issue 17: the seed-to-seed spread of the heap's packing fraction, bulk (today's
`packing_fraction`) against the mean of the surface boxes (`surface_packing_fraction`,
the heap-level packing before), on every stored LIGGGHTS and YADE frame, and the
LIGGGHTS − YADE difference with its Welch 90 % interval for each. Nothing is simulated.

Usage: measure.py HEAPSEG REFERENCE_DIR  (e.g. target/release/heapseg reference)"""
import gzip
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

from scipy import stats

heapseg, ref = sys.argv[1], Path(sys.argv[2])
CASES = ["repose-slot-ci-mu0.1", "repose-slot-ci-mu0.3", "repose-slot-ci-mu0.5",
         "segregation-slot-case1-ci", "segregation-slot-case2-ci", "segregation-slot-case3-ci"]
MARGIN = 0.02


def values(case, engine):
    scene = "repose-slot-ci" if case.startswith("repose") else case
    out = []
    seeds = sorted((ref / case / engine).glob("seed-*.csv.gz"),
                   key=lambda p: int(p.name[5:].split(".")[0]))
    with tempfile.TemporaryDirectory() as tmp:
        for p in seeds:
            frame = Path(tmp) / "frame.csv"
            frame.write_bytes(gzip.open(p).read())
            subprocess.run([heapseg, "analyze", "--scene", scene, str(frame), "--out",
                            f"{tmp}/a"], check=True, stdout=subprocess.DEVNULL)
            m = json.loads(Path(f"{tmp}/a/metrics.json").read_text())
            out.append((m["packing_fraction"], m["surface_packing_fraction"]))
    return out


def welch(a, b):
    na, nb = len(a), len(b)
    ma, mb = sum(a) / na, sum(b) / nb
    va = sum((x - ma) ** 2 for x in a) / (na - 1)
    vb = sum((x - mb) ** 2 for x in b) / (nb - 1)
    se = math.sqrt(va / na + vb / nb)
    df = (va / na + vb / nb) ** 2 / ((va / na) ** 2 / (na - 1) + (vb / nb) ** 2 / (nb - 1))
    h = stats.t.ppf(0.95, df) * se
    d = ma - mb
    lo, hi = d - h, d + h
    verdict = ("equivalent" if -MARGIN < lo and hi < MARGIN else
               "different" if lo > MARGIN or hi < -MARGIN else "inconclusive")
    return d, lo, hi, verdict


def sd(v):
    m = sum(v) / len(v)
    return math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1))


print("| case | estimator | LIGGGHTS mean (sd, n) | YADE mean (sd, n) | LIGGGHTS − YADE [90 % CI] | verdict at 0.02 |")
print("|---|---|---|---|---|---|")
for case in CASES:
    lg, yd = values(case, "liggghts"), values(case, "yade")
    for k, name in [(0, "bulk"), (1, "surface boxes")]:
        a, b = [x[k] for x in lg], [x[k] for x in yd]
        d, lo, hi, v = welch(a, b)
        print(f"| {case} | {name} | {sum(a)/len(a):.4f} ({sd(a):.4f}, {len(a)}) | "
              f"{sum(b)/len(b):.4f} ({sd(b):.4f}, {len(b)}) | {d:+.4f} [{lo:+.4f}, {hi:+.4f}] | {v} |",
              flush=True)
