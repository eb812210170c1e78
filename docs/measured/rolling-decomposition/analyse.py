#!/usr/bin/env python3
"""Issue 14, experiments 5 and 6: one CSV row per (config, mu_r) from the runs of run.sh.

Usage: analyse.py [RUNS_DIR...] > angles.csv  (references are looked up in the same dir)
Per row: the per-seed angles of repose (analysis/metrics.json of each seed), their mean
and 95 % CI half-width (Student t, n - 1 dof), the shift from `cdt` at the same mu_r and
time-step fraction with its Welch 95 % half-width, the fraction of the cdt -> cdt-relative
gap that shift closes (experiment 5 rows; for the reverse switches rel-* the shift from
`cdt-relative` and the fraction of the gap it reopens), the mean |omega| of the final frame
(rad/s; a settled limited-CDT heap is at ~0, explicit type A keeps a residual of ~dt tau/I)
and the mean wall time per run.
"""
import csv, glob, json, math, os, sys

T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 8: 2.306, 10: 2.228,
        20: 2.086, 30: 2.042}

def t975(dof):
    if dof <= 0:
        return float('nan')
    k = max(k for k in T975 if k <= dof)
    return T975[k]

CONFIGS = {  # name -> (model, switch, time-step fraction)
    'cdt': ('cdt', '-', 0.2),
    'arm': ('cdt', 'rolling_arm = r-star', 0.2),
    'load': ('cdt', 'rolling_load = elastic', 0.2),
    'omega': ('cdt', 'rolling_omega = relative', 0.2),
    'relative': ('cdt-relative', '-', 0.2),
    'rel-arm': ('cdt-relative', 'rolling_arm = contact', 0.2),
    'rel-load': ('cdt-relative', 'rolling_load = total', 0.2),
    'rel-omega': ('cdt-relative', 'rolling_omega = own', 0.2),
}

def config_of(name):
    if name in CONFIGS:
        return CONFIGS[name]
    for prefix, model in (('explicit-f', 'cdt-explicit'), ('cdt-f', 'cdt')):
        if name.startswith(prefix):
            return (model, '-', float(name[len(prefix):]))
    return None

def mean_ci(xs):
    n = len(xs)
    m = sum(xs) / n
    if n < 2:
        return m, float('nan'), float('nan')
    var = sum((x - m) ** 2 for x in xs) / (n - 1)
    return m, t975(n - 1) * math.sqrt(var / n), var

def welch(a, b):
    """Half-width of the 95 % CI of mean(a) - mean(b)."""
    (ma, _, va), (mb, _, vb) = mean_ci(a), mean_ci(b)
    na, nb = len(a), len(b)
    if na < 2 or nb < 2:
        return float('nan')
    se2 = va / na + vb / nb
    if se2 == 0:
        return 0.0
    dof = se2 ** 2 / ((va / na) ** 2 / (na - 1) + (vb / nb) ** 2 / (nb - 1))
    return t975(int(dof)) * math.sqrt(se2)

def final_mean_omega(seed_dir):
    with open(os.path.join(seed_dir, 'final.csv')) as fh:
        rows = list(csv.DictReader(l for l in fh if not l.startswith('#')))
    ws = [math.sqrt(sum(float(r[k]) ** 2 for k in ('wx', 'wy', 'wz'))) for r in rows]
    return sum(ws) / len(ws)

def collect(root):
    data = {}  # (name, mu) -> dict
    for cdir in sorted(glob.glob(os.path.join(root, '*'))):
        name = os.path.basename(cdir)
        if not os.path.isdir(cdir):
            continue
        cfg = config_of(name)
        if cfg is None:
            continue
        for mdir in sorted(glob.glob(os.path.join(cdir, 'mu_r-*'))):
            mu = float(os.path.basename(mdir)[len('mu_r-'):])
            angles, omegas, walls, stops = [], [], [], []
            for sdir in sorted(glob.glob(os.path.join(mdir, 'seed-*'))):
                try:
                    a = json.load(open(os.path.join(sdir, 'analysis', 'metrics.json')))
                    m = json.load(open(os.path.join(sdir, 'metrics.json')))
                except (OSError, ValueError):
                    continue
                angles.append(a['angle_of_repose_deg'])
                omegas.append(final_mean_omega(sdir))
                walls.append(m['wall_time_s'])
                stops.append(m.get('stop_reason', ''))
            if angles:
                data[(name, mu)] = dict(cfg=cfg, angles=angles, omega=omegas, wall=walls,
                                        stops=stops)
    return data

def find(data, model, frac, mu, switch='-'):
    for k, d in data.items():
        if k[1] == mu and d['cfg'] == (model, switch, frac):
            return k
    return None

w = csv.writer(sys.stdout, lineterminator='\n')
w.writerow(['config', 'model', 'switch', 'time_step_fraction', 'mu_r', 'seeds', 'angles_deg',
            'angle_deg', 'ci95_deg', 'reference', 'shift_deg', 'shift_ci95_deg',
            'fraction_of_cdt_to_relative_gap', 'mean_abs_omega_final_rad_s', 'wall_time_s',
            'stop_reasons'])
order = ['cdt', 'arm', 'load', 'omega', 'relative', 'rel-arm', 'rel-load', 'rel-omega']
for root in (sys.argv[1:] or ['runs']):
    data = collect(root)
    def sort_key(k):
        name, mu = k
        model, _, frac = data[k]['cfg']
        return (0 if name in order else 1, order.index(name) if name in order else 0,
                model, -frac, mu)
    for k in sorted(data, key=sort_key):
        name, mu = k
        d = data[k]
        model, switch, frac = d['cfg']
        m = mean_ci(d['angles'])[0]
        ci = mean_ci(d['angles'])[1]
        # reference: cdt at the same fraction; for the reverse switches cdt-relative
        rk = find(data, 'cdt-relative' if name.startswith('rel-') else 'cdt', frac, mu)
        if rk == k:
            rk = None
        shift = sci = gap = ref = ''
        if rk:
            mr = mean_ci(data[rk]['angles'])[0]
            ref = rk[0]
            shift = '%.2f' % (m - mr)
            sci = '%.2f' % welch(d['angles'], data[rk]['angles'])
            kc, kr = find(data, 'cdt', frac, mu), find(data, 'cdt-relative', frac, mu)
            if name in CONFIGS and kc and kr:
                g = mean_ci(data[kr]['angles'])[0] - mean_ci(data[kc]['angles'])[0]
                gap = '%.2f' % ((m - mr) / (g if rk == kc else -g)) if g != 0 else ''
        w.writerow([name, model, switch, frac, mu, len(d['angles']),
                    ' '.join('%.2f' % a for a in d['angles']), '%.2f' % m,
                    '%.2f' % ci if ci == ci else '', ref, shift, sci, gap,
                    '%.3g' % (sum(d['omega']) / len(d['omega'])),
                    '%.1f' % (sum(d['wall']) / len(d['wall'])),
                    ' '.join(sorted(set(d['stops'])))])
