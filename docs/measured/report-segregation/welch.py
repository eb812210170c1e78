#!/usr/bin/python3
"""Welch difference of means, LIGGGHTS minus native, with 90 % and 95 % CIs and the
verdict rule of `heapseg verify` (equivalent: the 90 % CI inside +-margin; different:
entirely outside). Usage: welch.py NATIVE_SEEDS.csv LIGGGHTS_SEEDS.csv (analyse.py output)."""
import sys, csv, math
from scipy import stats
def load(p):
    rows=list(csv.DictReader(open(p)))
    return {k:[float(r[c]) for r in rows] for k,c in [("angle","angle_deg"),("I_s","I_s"),("packing","packing")]}
nat=load(sys.argv[1]); lig=load(sys.argv[2])
margins={"angle":2.0,"I_s":0.05,"packing":0.02}
for k in ["angle","I_s","packing"]:
    a=lig[k]; b=nat[k]; na,nb=len(a),len(b)
    ma,mb=sum(a)/na,sum(b)/nb
    va=stats.tvar(a) if na>1 else float('nan'); vb=stats.tvar(b)
    se2=va/na+vb/nb; se=math.sqrt(se2)
    df=se2**2/((va/na)**2/(na-1)+(vb/nb)**2/(nb-1))
    d=ma-mb
    t90=stats.t.ppf(0.95,df); t95=stats.t.ppf(0.975,df)
    lo,hi=d-t90*se,d+t90*se
    m=margins[k]
    v="equivalent" if (lo>-m and hi<m) else ("different" if (lo>m or hi<-m) else "inconclusive")
    print(f"{k}: LIGGGHTS {ma:.4f} (n={na}) native {mb:.4f} (n={nb}) diff {d:+.4f} ci90 [{lo:.4f},{hi:.4f}] ci95 [{d-t95*se:.4f},{d+t95*se:.4f}] df {df:.2f} margin {m} -> {v}")
