#!/usr/bin/env python3
"""Where the fines of the report-scale case-1 heaps are (issue 14): per seed, the
heapseg analysis (angle, I_s, the ten surface boxes of Fig. 10) and, from final.csv, the
fine fraction by volume in bands of depth below the fitted heap surface and in thirds of
the heap line. Usage: analyse.py RUNS_DIR (the ensemble directory with seed-<k>/; a
seed directory of `heapseg run` counts as finished once `heapseg analyze` has written
its analysis/, as for the LIGGGHTS run)."""
import csv
import json
import math
import sys
from pathlib import Path

runs = Path(sys.argv[1])
BANDS = [(0.0, 0.006), (0.006, 0.012), (0.012, 0.024), (0.024, 1.0)]
print("seed,angle_deg,I_s,packing,surface_profile,fine_fraction_by_depth_mm,"
      "bulk_fine_fraction_by_third")
for d in sorted(runs.glob("seed-*"), key=lambda p: int(p.name[5:])):
    if not (d / "result.json").exists() and not (d / "analysis" / "metrics.json").exists():
        continue  # not finished
    a = json.loads((d / "analysis" / "metrics.json").read_text())
    fl = a["flanks"][0]
    slope, icpt, top, toe = fl["slope"], fl["intercept"], fl["top"], fl["toe"]
    norm = math.sqrt(1.0 + slope * slope)
    vol = {}
    third = {}
    with open(d / "final.csv") as f:
        rows = csv.DictReader(line for line in f if not line.startswith("#"))
        for r in rows:
            x, z, rad = float(r["x"]), float(r["z"]), float(r["radius"])
            fine = r["species"] == "1"
            v = rad ** 3
            if not (top <= x <= toe):
                continue
            depth = (icpt + slope * x - z) / norm  # below the fitted surface line
            for b in BANDS:
                if b[0] <= depth < b[1]:
                    t = vol.setdefault(b, [0.0, 0.0])
                    t[0] += v * fine
                    t[1] += v
            if depth >= 0.006:
                k = min(2, int(3 * (x - top) / (toe - top)))
                t = third.setdefault(k, [0.0, 0.0])
                t[0] += v * fine
                t[1] += v
    prof = " ".join("-" if v is None else f"{v:.4f}" for v in a["fine_fraction_profile"])
    bands = " ".join(
        f"{1000 * b[0]:.0f}-{'' if b[1] >= 1 else f'{1000 * b[1]:.0f}'}:"
        f"{vol[b][0] / vol[b][1]:.4f}" for b in BANDS if b in vol and vol[b][1] > 0)
    thirds = " ".join(f"{third[k][0] / third[k][1]:.4f}" for k in sorted(third))
    print(f"{d.name[5:]},{a['angle_of_repose_deg']:.2f},{a['segregation_index']:.3f},"
          f"{a['packing_fraction']:.3f},{prof},{bands},{thirds}")
