#!/usr/bin/env python3
"""Issue 14, experiment 3: one CSV row per run of run.sh, and the summary tables.

Usage: analyse.py RUNS_DIR > runs.csv          (per run)
       analyse.py RUNS_DIR --tables            (Markdown tables of README.md)

Per run (RUNS_DIR/READING/seed-K): the moduli as read (E and G of glass and steel; the
mirror material is glass's), the time step and the critical steps the run used (native
metrics.json), steps, simulated time, stop reason, particles, angle of repose and
packing fraction (`heapseg analyze`: analysis/metrics.json), overlaps, mean |omega| of
the final frame, wall time and particle-steps (particle_steps_per_s x wall_time_s, as
`heapseg tradeoff` counts them).

Overlaps, as a fraction of the smaller radius of the pair (as `heapseg tradeoff`):
particle-particle mean and max of the final (settled) frame; wall max of the final frame
(the five plane walls of the tiny slot); and the max particle-particle overlap over every
frame written (t = 0.1, 0.2, ... s and the final), which samples the pour, not the
largest impact overlap of the run (no code keeps that).

Statistics: mean, sd (n - 1), and for young - shear and young - ci the difference with
Welch's 90 % CI (Welch-Satterthwaite dof; also shear - ci and ci-f0.05 - ci), the verdict at the margin (angle 2 deg,
packing 0.02: `verify`'s margins and rule) and, when inconclusive, the seeds per reading
that would decide it at the measured means and sds (src/analysis/equivalence.rs
`seeds_to_decide`).
"""
import csv, glob, json, math, os, sys

NU = {'glass': 0.25, 'steel': 0.28}
TABLE2 = {'glass': 7e10, 'steel': 2e11}
# ci-f0.05: the CI stiffness at a quarter of the step (0.05 T_R), a control for what the
# step alone does to the cdt-relative heap (its creep is proportional to dt)
READINGS = ('ci', 'ci-f0.05', 'young', 'shear')


def moduli(reading):
    """(E, G) per material as the reading takes the scene."""
    out = {}
    for m, nu in NU.items():
        if reading.startswith('ci'):
            e = 1e7
            g = e / (2 * (1 + nu))
        elif reading == 'young':
            e = TABLE2[m]
            g = e / (2 * (1 + nu))
        else:  # shear
            g = TABLE2[m]
            e = 2 * g * (1 + nu)
        out[m] = (e, g)
    return out


def read_frame(path):
    ps = []
    with open(path) as f:
        lines = [l for l in f if not l.startswith('#')]
    for row in csv.DictReader(lines):
        ps.append((float(row['radius']), float(row['x']), float(row['y']), float(row['z']),
                   float(row.get('wx') or 0), float(row.get('wy') or 0), float(row.get('wz') or 0)))
    return ps


def pp_overlaps(ps):
    """Particle-particle overlaps / smaller radius: (mean, max, count)."""
    if len(ps) < 2:
        return float('nan'), float('nan'), 0
    h = 2 * max(p[0] for p in ps)
    grid = {}
    for i, p in enumerate(ps):
        grid.setdefault(tuple(math.floor(c / h) for c in p[1:4]), []).append(i)
    s, mx, n = 0.0, 0.0, 0
    for i, p in enumerate(ps):
        c = tuple(math.floor(v / h) for v in p[1:4])
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for dz in (-1, 0, 1):
                    for j in grid.get((c[0] + dx, c[1] + dy, c[2] + dz), ()):
                        if j <= i:
                            continue
                        q = ps[j]
                        d2 = sum((p[k] - q[k]) ** 2 for k in (1, 2, 3))
                        r = p[0] + q[0]
                        if d2 < r * r:
                            o = (r - math.sqrt(d2)) / min(p[0], q[0])
                            s += o
                            mx = max(mx, o)
                            n += 1
    return (s / n if n else float('nan')), mx, n


def wall_max_overlap(ps, xmax=0.05, ymax=0.01):
    """Largest overlap / radius with the tiny slot's planes (floor, front, back,
    symmetry, end)."""
    mx = 0.0
    for r, x, y, z, *_ in ps:
        for gap in (z, y, ymax - y, x, xmax - x):
            if gap < r:
                mx = max(mx, (r - gap) / r)
    return mx


def run_row(d, reading, seed):
    m = json.load(open(os.path.join(d, 'metrics.json')))
    a = json.load(open(os.path.join(d, 'analysis', 'metrics.json')))
    ex = m.get('extra', {})
    mod = moduli(reading)
    final = read_frame(os.path.join(d, 'final.csv'))
    mean_o, max_o, n_contacts = pp_overlaps(final)
    frames_max = max_o
    for f in sorted(glob.glob(os.path.join(d, 'frames', 'frame_*.csv'))):
        frames_max = max(frames_max, pp_overlaps(read_frame(f))[1])
    omega = [math.sqrt(p[4] ** 2 + p[5] ** 2 + p[6] ** 2) for p in final]
    ps = m['particle_steps_per_s'] * m['wall_time_s']
    return {
        'reading': reading,
        'seed': seed,
        'glass_E_Pa': '%.4g' % mod['glass'][0],
        'glass_G_Pa': '%.4g' % mod['glass'][1],
        'steel_E_Pa': '%.4g' % mod['steel'][0],
        'steel_G_Pa': '%.4g' % mod['steel'][1],
        'dt_s': '%.5g' % m['time_step_s'],
        'rayleigh_s': '%.5g' % m['rayleigh_time_s'],
        'critical_s': '%.5g' % ex.get('critical_time_step_s', float('nan')),
        'dt_over_critical': '%.4f' % (m['time_step_s'] / ex.get('critical_time_step_s', float('nan'))),
        'steps': m['steps'],
        'sim_time_s': '%.4f' % m['sim_time_s'],
        'stop_reason': m['stop_reason'],
        'particles': m['particles'],
        'angle_deg': '%.3f' % a['angle_of_repose_deg'],
        'angle_stderr_deg': '%.3f' % a['angle_stderr_deg'],
        'packing': '%.4f' % a['packing_fraction'],
        'contacts_final': n_contacts,
        'mean_overlap_final': '%.4g' % mean_o,
        'max_overlap_final': '%.4g' % max_o,
        'max_overlap_wall_final': '%.4g' % wall_max_overlap(final),
        'max_overlap_frames': '%.4g' % frames_max,
        'mean_abs_omega_final_rad_s': '%.4g' % (sum(omega) / len(omega)),
        'wall_time_s': '%.1f' % m['wall_time_s'],
        'particle_steps': '%.4g' % ps,
        'us_per_particle_step': '%.4f' % (1e6 * m['wall_time_s'] / ps),
    }


# --- Welch, as src/analysis/equivalence.rs ------------------------------------------

def betacf(a, b, x):
    qab, qap, qam = a + b, a + 1, a - 1
    c, d = 1.0, 1 - qab * x / qap
    d = 1 / (d if abs(d) > 1e-300 else 1e-300)
    h = d
    for m in range(1, 300):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1 + aa * d; d = 1 / (d if abs(d) > 1e-300 else 1e-300)
        c = 1 + aa / c if abs(c) > 1e-300 else 1e300
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1 + aa * d; d = 1 / (d if abs(d) > 1e-300 else 1e-300)
        c = 1 + aa / c if abs(c) > 1e-300 else 1e300
        de = d * c
        h *= de
        if abs(de - 1) < 1e-15:
            break
    return h


def betai(a, b, x):
    if x <= 0:
        return 0.0
    if x >= 1:
        return 1.0
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log(1 - x)
    if x < (a + 1) / (a + b + 2):
        return math.exp(lbt) * betacf(a, b, x) / a
    return 1 - math.exp(lbt) * betacf(b, a, 1 - x) / b


def t_cdf(t, dof):
    x = dof / (dof + t * t)
    p = 0.5 * betai(dof / 2, 0.5, x)
    return 1 - p if t > 0 else p


def t_quantile(p, dof):
    lo, hi = 0.0, 1e3
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, dof) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def mean_sd(v):
    n = len(v)
    m = sum(v) / n
    return m, (math.sqrt(sum((x - m) ** 2 for x in v) / (n - 1)) if n > 1 else float('nan'))


def welch_stats(ma, sa, na, mb, sb, nb):
    va, vb = sa * sa / na, sb * sb / nb
    s = va + vb
    dof = (na + nb - 2) if s == 0 else 1 / ((va / s) ** 2 / (na - 1) + (vb / s) ** 2 / (nb - 1))
    se = math.sqrt(s)
    h = t_quantile(0.95, dof) * se if se > 0 else 0.0
    return ma - mb, h, dof


def verdict(diff, h, margin):
    lo, hi = diff - h, diff + h
    if lo > -margin and hi < margin:
        return 'equivalent'
    if lo > margin or hi < -margin:
        return 'different'
    return 'inconclusive'


def seeds_to_decide(a, b, margin, mx=1000):
    (ma, sa), (mb, sb) = mean_sd(a), mean_sd(b)

    def decides(n):
        d, h, _ = welch_stats(ma, sa, n, mb, sb, n)
        return verdict(d, h, margin) != 'inconclusive'
    n0 = max(len(a), len(b), 2)
    if not decides(mx):
        return None
    lo, hi = n0 - 1, mx
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if decides(mid):
            hi = mid
        else:
            lo = mid
    return hi


def load(root):
    rows = []
    for reading in READINGS:
        for d in sorted(glob.glob(os.path.join(root, reading, 'seed-*'))):
            if not os.path.exists(os.path.join(d, 'analysis', 'metrics.json')):
                continue
            rows.append(run_row(d, reading, int(d.rsplit('-', 1)[1])))
    rows.sort(key=lambda r: (READINGS.index(r['reading']), r['seed']))
    return rows


def tables(rows):
    by = {}
    for r in rows:
        by.setdefault(r['reading'], []).append(r)
    cols = [('angle_deg', 'angle [°]', '%.2f'), ('packing', 'packing', '%.3f'),
            ('mean_overlap_final', 'mean overlap, final [% of R]', 'pct'),
            ('max_overlap_final', 'max overlap, final [% of R]', 'pct'),
            ('max_overlap_wall_final', 'max wall overlap, final [% of R]', 'pct'),
            ('max_overlap_frames', 'max overlap, all frames [% of R]', 'pct'),
            ('mean_abs_omega_final_rad_s', 'mean abs ω, final [rad/s]', '%.3g'),
            ('sim_time_s', 'simulated [s]', '%.3f')]

    def fmt(v, f):
        return ('%.3g' % (100 * v)) if f == 'pct' else (f % v)
    print('| reading | glass E / G [Pa] | dt [s] (dt / critical) | steps | ' +
          ' | '.join(c[1] for c in cols) + ' | wall/run [s] | particle-steps/run | µs/particle-step |')
    print('|' + '---|' * (len(cols) + 7))
    for reading in READINGS:
        rs = by.get(reading, [])
        if not rs:
            continue
        cells = []
        for key, _, f in cols:
            m, s = mean_sd([float(r[key]) for r in rs])
            cells.append('%s ± %s' % (fmt(m, f), fmt(s, f)))
        r0 = rs[0]
        steps = mean_sd([float(r['steps']) for r in rs])[0]
        wall = mean_sd([float(r['wall_time_s']) for r in rs])[0]
        pst = mean_sd([float(r['particle_steps']) for r in rs])[0]
        us = mean_sd([float(r['us_per_particle_step']) for r in rs])[0]
        print('| %s (%d) | %s / %s | %s (%s) | %.4g | %s | %.0f | %.3g | %.3f |' % (
            reading, len(rs), r0['glass_E_Pa'], r0['glass_G_Pa'], r0['dt_s'], r0['dt_over_critical'],
            steps, ' | '.join(cells), wall, pst, us))
    print()
    print('| difference | metric | difference [90 % CI] (Welch dof) | margin | verdict | seeds per reading to decide | seeds per reading for `equivalent` if Δ were 0 |')
    print('|---|---|---|---|---|---|---|')
    for a_, b_ in (('young', 'shear'), ('young', 'ci'), ('shear', 'ci'), ('ci-f0.05', 'ci')):
        if len(by.get(a_, [])) < 2 or len(by.get(b_, [])) < 2:
            continue
        for key, margin, f in (('angle_deg', 2.0, '%.2f'), ('packing', 0.02, '%.3f')):
            a = [float(r[key]) for r in by[a_]]
            b = [float(r[key]) for r in by[b_]]
            (ma, sa), (mb, sb) = mean_sd(a), mean_sd(b)
            d, h, dof = welch_stats(ma, sa, len(a), mb, sb, len(b))
            v = verdict(d, h, margin)
            n = seeds_to_decide(a, b, margin) if v == 'inconclusive' else '—'
            n = '> 1000' if n is None else n
            n0 = next((k for k in range(2, 1001)
                       if welch_stats(0.0, sa, k, 0.0, sb, k)[1] < margin), '> 1000')
            print('| %s − %s | %s | %s [%s, %s] (%.1f) | %s | %s | %s | %s |' % (
                a_, b_, key, f % d, f % (d - h), f % (d + h), dof, margin, v, n, n0))
    print()
    print('Ratios of means (young / shear; ci / young):')
    for key in ('dt_s', 'steps', 'mean_overlap_final', 'max_overlap_final', 'max_overlap_wall_final',
                'max_overlap_frames', 'particle_steps', 'wall_time_s'):
        m = {k: mean_sd([float(r[key]) for r in by[k]])[0] for k in by}
        parts = []
        if 'young' in m and 'shear' in m:
            parts.append('young/shear %.3f' % (m['young'] / m['shear']))
        if 'young' in m and 'ci' in m:
            parts.append('ci/young %.4g' % (m['ci'] / m['young']))
        print('- %s: %s' % (key, ', '.join(parts)))


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else 'runs'
    rows = load(root)
    if '--tables' in sys.argv:
        tables(rows)
        return
    w = csv.DictWriter(sys.stdout, fieldnames=list(rows[0].keys()), lineterminator='\n')
    w.writeheader()
    for r in rows:
        w.writerow(r)


if __name__ == '__main__':
    main()
