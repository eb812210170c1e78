#!/usr/bin/python3
"""Report-scale case 1 (issue 14): the surface fine-fraction profile of Fig. 10's ten
boxes, heap top first, for every seed of each ensemble given, each ensemble in its own
colour (thin lines: seeds; thick: their mean, where every seed has the box), and
M_i as a dashed line. Reads each seed's heapseg analysis (`analysis/metrics.json`, as
`heapseg segregation` or `heapseg analyze` writes it).

Usage: plot_engines.py OUT.svg LABEL=RUNS_DIR [LABEL=RUNS_DIR ...]
(RUNS_DIR holds seed-<k>/ directories; several directories may share a label,
joined by commas)."""
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

out = Path(sys.argv[1])
fig, ax = plt.subplots(figsize=(7, 4.2))
colours = ["tab:blue", "tab:red", "tab:green", "tab:purple"]
m_i = None
for c, arg in enumerate(sys.argv[2:]):
    label, dirs = arg.split("=", 1)
    profiles = []
    for d in dirs.split(","):
        for s in sorted(Path(d).glob("seed-*"), key=lambda p: int(p.name[5:])):
            f = s / "analysis" / "metrics.json"
            if not f.exists():
                continue
            a = json.loads(f.read_text())
            profiles.append(a["fine_fraction_profile"])
            m_i = a.get("mixing_ratio", m_i)
    if not profiles:
        sys.exit(f"{dirs}: no seed-*/analysis/metrics.json")
    col = colours[c % len(colours)]
    for p in profiles:
        xs = [k + 1 for k, v in enumerate(p) if v is not None]
        ax.plot(xs, [v for v in p if v is not None], color=col, lw=0.7, alpha=0.5)
    nbox = max(len(p) for p in profiles)
    mean = []
    for k in range(nbox):
        vals = [p[k] for p in profiles if k < len(p) and p[k] is not None]
        # the mean only where every seed has the box (the toe box is often empty)
        mean.append(sum(vals) / len(vals) if len(vals) == len(profiles) else None)
    xs = [k + 1 for k, v in enumerate(mean) if v is not None]
    ax.plot(xs, [v for v in mean if v is not None], color=col, lw=2.2, marker="o",
            label=f"{label} ({len(profiles)} seed{'s' if len(profiles) > 1 else ''})")
if m_i is not None:
    ax.axhline(m_i, color="k", ls="--", lw=1, label=f"feed M_i = {m_i:g}")
ax.set_xlabel("sampling box along the heap line (1 = heap top)")
ax.set_ylabel("fine fraction by volume")
ax.set_title("Table 1 case 1 at report scale: surface fines (Fig. 14a)")
ax.set_xticks(range(1, 11))
ax.legend(fontsize=8)
fig.tight_layout()
tmp = out.with_name(out.stem + ".tmp" + out.suffix)
fig.savefig(tmp)
tmp.rename(out)
print(f"wrote {out}")
