#!/usr/bin/python3
"""Welch difference of means, B minus A, with 90 % and 95 % CIs and the verdict rule of
`heapseg verify` (equivalent: the 90 % CI inside +-margin; different: entirely outside).
Usage: welch.py A_SEEDS.csv B_SEEDS.csv [LABEL_A LABEL_B [MI_A MI_B]] (analyse.py
output; the labels default to "native" and "LIGGGHTS"). With each side's M_i, the top
surface box in units of M_i is compared too; it has no margin in `heapseg verify`, so
it gets the interval and no verdict."""
import sys, csv, math
from scipy import stats
def load(p, mi):
    rows=list(csv.DictReader(open(p)))
    d={k:[float(r[c]) for r in rows] for k,c in [("angle","angle_deg"),("I_s","I_s"),("packing","packing")]}
    if mi is not None:
        d["top_box/M_i"]=[float(r["surface_profile"].split()[0])/mi for r in rows]
    return d
args=sys.argv[1:]
la,lb=(args[2],args[3]) if len(args)>=4 else ("native","LIGGGHTS")
mia,mib=(float(args[4]),float(args[5])) if len(args)>=6 else (None,None)
A=load(args[0],mia); B=load(args[1],mib)
margins={"angle":2.0,"I_s":0.05,"packing":0.02,"top_box/M_i":None}
for k in A:
    a=B[k]; b=A[k]; na,nb=len(a),len(b)
    ma,mb=sum(a)/na,sum(b)/nb
    va=stats.tvar(a) if na>1 else float('nan'); vb=stats.tvar(b)
    se2=va/na+vb/nb; se=math.sqrt(se2)
    df=se2**2/((va/na)**2/(na-1)+(vb/nb)**2/(nb-1))
    d=ma-mb
    t90=stats.t.ppf(0.95,df); t95=stats.t.ppf(0.975,df)
    lo,hi=d-t90*se,d+t90*se
    m=margins[k]
    if m is None:
        v="no margin"
    else:
        v="equivalent" if (lo>-m and hi<m) else ("different" if (lo>m or hi<-m) else "inconclusive")
    print(f"{k}: {lb} {ma:.4f} (n={na}) {la} {mb:.4f} (n={nb}) diff {d:+.4f} ci90 [{lo:.4f},{hi:.4f}] ci95 [{d-t95*se:.4f},{d+t95*se:.4f}] df {df:.2f} margin {m} -> {v}")
