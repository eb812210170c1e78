#!/usr/bin/env python3
"""The two tables of README.md from angles.csv: python3 tables.py angles.csv"""
import csv,sys
rows=list(csv.DictReader(open(sys.argv[1])))
def get(cfg,mu,frac=None):
    for r in rows:
        if r['config']==cfg and float(r['mu_r'])==mu and (frac is None or float(r['time_step_fraction'])==frac):
            return r
T3={0.1:26.5,0.3:32.4,0.5:38.3}
print('| switch (alone) | μr 0.1 | μr 0.3 | μr 0.5 |')
print('|---|---|---|---|')
for cfg,label in [('cdt','`cdt` (own ω + limiter, L_i, total)'),('arm','`cdt` + `rolling_arm = "r-star"`'),('load','`cdt` + `rolling_load = "elastic"`'),('omega','`cdt` + `rolling_omega = "relative"`'),('relative','`cdt-relative` (relative ω + cap, R*, elastic)'),('rel-arm','`cdt-relative` + `rolling_arm = "contact"`'),('rel-load','`cdt-relative` + `rolling_load = "total"`'),('rel-omega','`cdt-relative` + `rolling_omega = "own"`')]:
    cells=[]
    for mu in (0.1,0.3,0.5):
        r=get(cfg,mu,0.2)
        c='%s ± %s (%s)'%(r['angle_deg'],r['ci95_deg'],r['seeds'])
        if r['shift_deg']:
            c+=' · %+.1f ± %s'%(float(r['shift_deg']),r['shift_ci95_deg'])
            if r['fraction_of_cdt_to_relative_gap'] and cfg!='relative':
                c+=' · %d %%'%round(100*float(r['fraction_of_cdt_to_relative_gap']))
        cells.append(c)
    print('| %s | %s |'%(label,' | '.join(cells)))
print('| Table 3 | 26.5 | 32.4 | 38.3 |')
print()
print('| μr | fraction | `cdt-explicit` | `cdt` (limited) | explicit − limited | mean \\|ω\\| final, explicit / limited (rad/s) |')
print('|---|---|---|---|---|---|')
for mu in (0.3,0.5):
    for f in (0.2,0.1,0.05):
        e=get('explicit-f%g'%f,mu,f)
        c=get('cdt-f%g'%f,mu,f) or get('cdt',mu,f)
        print('| %g | %g | %s ± %s (%s) | %s ± %s (%s) | %+.1f ± %s | %s / %s |'%(mu,f,e['angle_deg'],e['ci95_deg'],e['seeds'],c['angle_deg'],c['ci95_deg'],c['seeds'],float(e['shift_deg']),e['shift_ci95_deg'],e['mean_abs_omega_final_rad_s'],c['mean_abs_omega_final_rad_s']))
