#!/usr/bin/env python3
"""Issue 14, experiment 4: layering across the slot, monodisperse against polydisperse.

For each run's final frame (OUT/MODEL-SIZE/mu_r-X/seed-K/final.csv) of run.sh: the
histogram of particle-centre y across the 10 mm slot (50 bins of 0.2 mm) and its
contrast, std/mean of the bin counts over the bins a centre can reach (r_min .. W - r_min):
a crystal of equal spheres stacked against the flat front and back walls puts its
centres in a few sharp planes (high contrast), a random packing spreads them (low).
Also the fraction of particles whose centre lies within 2 % of its radius of the
wall-contact plane y = r or y = W - r (sitting in the first layer), and the angle from
analysis/metrics.json. Writes layering.csv beside this script's output directory.
Usage: analyse.py OUT
"""
import csv, glob, json, math, os, statistics, sys

out = sys.argv[1] if len(sys.argv) > 1 else "poly-runs"
W = 0.01
rows = []
for f in sorted(glob.glob(os.path.join(out, "*-*/mu_r-*/seed-*/final.csv"))):
    parts = f.split(os.sep)
    case, mu, seed = parts[-4], parts[-3][5:], parts[-2][5:]
    model, size = case.rsplit("-", 1)
    ys, rs = [], []
    with open(f) as fh:
        for line in fh:
            if line.startswith("#") or line.startswith("id"):
                continue
            c = line.split(",")
            rs.append(float(c[2]))
            ys.append(float(c[4]))
    rmin = min(rs)
    nb = 50
    h = [0] * nb
    for y in ys:
        k = min(nb - 1, max(0, int(y / W * nb)))
        h[k] += 1
    lo, hi = int(rmin / W * nb), int((W - rmin) / W * nb)
    reach = h[lo:hi + 1]
    m = statistics.mean(reach)
    contrast = statistics.pstdev(reach) / m if m > 0 else float("nan")
    wall = sum(1 for y, r in zip(ys, rs) if abs(y - r) < 0.02 * r or abs(W - y - r) < 0.02 * r)
    met = json.load(open(os.path.join(os.path.dirname(f), "analysis", "metrics.json")))
    angle = met.get("angle_of_repose_deg", met.get("angle_deg"))
    rows.append(dict(model=model, size=size, mu_r=mu, seed=seed, particles=len(ys),
                     angle_deg=angle, y_contrast=round(contrast, 4),
                     wall_layer_fraction=round(wall / len(ys), 4)))
with open(os.path.join(out, "layering.csv"), "w", newline="") as fh:
    w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
    w.writeheader()
    w.writerows(rows)
# summary per (model, size, mu_r)
groups = {}
for r in rows:
    groups.setdefault((r["model"], r["size"], r["mu_r"]), []).append(r)
print("model,size,mu_r,n,angle_mean,y_contrast_mean,wall_layer_fraction_mean")
for k, g in sorted(groups.items()):
    a = [x["angle_deg"] for x in g if x["angle_deg"] is not None]
    print(",".join(map(str, k)), len(g), round(statistics.mean(a), 2) if a else "",
          round(statistics.mean(x["y_contrast"] for x in g), 3),
          round(statistics.mean(x["wall_layer_fraction"] for x in g), 3), sep=",")

# poly - mono per (model, mu_r): Welch 90 % CI (scipy for the t quantile when present)
try:
    from scipy.stats import t as _t
    tq = lambda df: _t.ppf(0.95, df)
except ImportError:
    tq = None
if tq:
    print("model,mu_r,poly_minus_mono_deg,ci90_lo,ci90_hi")
    for (model, size, mu), g in sorted(groups.items()):
        if size != "mono" or (model, "poly", mu) not in groups:
            continue
        a = [x["angle_deg"] for x in g]
        b = [x["angle_deg"] for x in groups[(model, "poly", mu)]]
        va, vb = statistics.variance(a) / len(a), statistics.variance(b) / len(b)
        se = math.sqrt(va + vb)
        df = (va + vb) ** 2 / (va * va / (len(a) - 1) + vb * vb / (len(b) - 1))
        d = statistics.mean(b) - statistics.mean(a)
        h = tq(df) * se
        print(model, mu, round(d, 2), round(d - h, 2), round(d + h, 2), sep=",")
