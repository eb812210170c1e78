//! Screening layer model (issue 5): conservation, convergence, the report's findings,
//! extremes and parameter-file errors. Each test states the physics it checks.

use heapseg::error::Error;
use heapseg::slm::model::{Model, switch, switch_derivative};
use heapseg::slm::params::{Dimension, Penetration, SlmParams};
use heapseg::slm::penetration::{Openings, q_eq76, q_from_openings};
use heapseg::slm::{self, Metrics, Solution, metrics, presets, solve, solve_with};

const CM: f64 = 1e-2;

fn at(mut p: SlmParams, t: f64, cells: usize) -> SlmParams {
    p.numerics.end_time = t;
    p.numerics.output_times = vec![t];
    p.numerics.cells = cells;
    p
}

fn run(p: &SlmParams) -> (Solution, Metrics) {
    let s = solve(p).expect("solve");
    let m = metrics(&s.model, s.last());
    (s, m)
}

/// Minimum thickness over all sub-layers and snapshots, in units of h_t, and the
/// check that every field is finite.
fn min_thickness(s: &Solution) -> f64 {
    let ht = s.model.ht;
    let mut lo = f64::INFINITY;
    for f in &s.snapshots {
        for v in f.h_r.iter().chain(&f.h_rs).chain(&f.h_s).chain(&f.h_sp) {
            assert!(v.is_finite(), "non-finite thickness at t = {}", f.t);
            lo = lo.min(v / ht);
        }
        for v in &f.v_r {
            assert!(v.is_finite() && *v > 0.0, "velocity {v} at t = {}", f.t);
        }
        for m in f.mixing_ratio.iter().flatten() {
            assert!(m.is_finite() && (0.0..=1.0).contains(m), "M = {m}");
        }
    }
    lo
}

// ---------------------------------------------------------------------------------
// Conservation. Physics: the solids volume of fines fed, F_V M_i t, equals the fines
// held in the segregating (h_rs (1-ε_rs) M_i), separated (h_s (1-ε_s)) and packed
// (h_sp (1-ε_sp)) sub-layers plus the fines that left the heap end (the outflow flux
// integrated in time); the same for the coarse (remained + segregating). Run with
// ε_sp ≠ ε_s and ε_rs ≠ ε_s so that the resolution of the Eq. 80/87 and Eq. 89 typos
// is what is tested: with ε_s in Eq. 80 the packed fines would be miscounted.
// ---------------------------------------------------------------------------------

fn assert_conserved(s: &Solution, label: &str) {
    for f in &s.snapshots {
        let b = slm::balance(&s.model, f);
        println!(
            "{label} t = {}: fines fed {:.4e} heap {:.4e} out {:.4e} err {:.2e}; coarse err {:.2e}",
            f.t,
            b.fines_fed,
            b.fines_on_heap,
            b.fines_out,
            b.fines_relative_error,
            b.coarse_relative_error
        );
        assert!(
            b.fines_relative_error.abs() < 1e-6,
            "{label}: fines balance off by {:.3e} at t = {}",
            b.fines_relative_error,
            f.t
        );
        assert!(
            b.coarse_relative_error.abs() < 1e-6,
            "{label}: coarse balance off by {:.3e} at t = {}",
            b.coarse_relative_error,
            f.t
        );
    }
}

#[test]
fn conservation_2d_with_packing_and_outflow() {
    let mut p = presets::table4();
    p.voidage_packed = 0.3;
    p.numerics.cells = 120;
    p.numerics.end_time = 10.0;
    p.numerics.output_times = vec![1.0, 3.0, 6.0, 10.0];
    let s = solve(&p).unwrap();
    assert_conserved(&s, "2D table4");
    let b = slm::balance(&s.model, s.last());
    // the outflow term is exercised: fines and coarse have left the heap end
    assert!(
        b.fines_out > 0.05 * b.fines_fed,
        "fines out {:.3e}",
        b.fines_out
    );
    assert!(
        b.coarse_out > 0.5 * b.coarse_fed,
        "coarse out {:.3e}",
        b.coarse_out
    );
    // and packing holds a share of the fines
    let packed: f64 = s
        .last()
        .h_sp
        .iter()
        .zip(&s.model.grid.cell_area)
        .map(|(h, a)| h * a * (1.0 - p.voidage_packed))
        .sum();
    assert!(packed > 0.05 * b.fines_fed, "packed fines {packed:.3e}");
}

#[test]
fn conservation_3d_with_packing_and_outflow() {
    let mut p = presets::table7(Dimension::Three);
    p.voidage_packed = 0.25;
    p.numerics.cells = 120;
    p.numerics.end_time = 40.0;
    p.numerics.output_times = vec![2.0, 10.0, 40.0];
    let s = solve(&p).unwrap();
    assert_conserved(&s, "3D table7");
    let b = slm::balance(&s.model, s.last());
    assert!(
        b.coarse_out > 0.3 * b.coarse_fed,
        "coarse out {:.3e}",
        b.coarse_out
    );
    assert!(b.fines_out > 0.0, "fines out {:.3e}", b.fines_out);
}

// Physics: Eq. 51 — the flowing layer keeps the total thickness h_t once the front
// has passed. This holds only if the velocity equation (Eq. 60 in 2D, the corrected
// Eq. 89 in 3D with "+" and ε_rs) is the sum of the sub-layer balances; a wrong
// voidage in it makes h_r + h_rs + h_s drift away from h_t.
#[test]
fn total_flowing_thickness_is_h_t_behind_the_front() {
    for (label, mut p) in [
        ("2D", at(presets::table4(), 20.0, 120)),
        ("3D", at(presets::table7(Dimension::Three), 60.0, 120)),
    ] {
        p.voidage_segregating = 0.3; // ε_rs ≠ ε_s = 0.5 / 0.4
        let s = solve(&p).unwrap();
        let f = s.last();
        let ht = s.model.ht;
        let worst = (0..f.x.len())
            .map(|i| ((f.h_r[i] + f.h_rs[i] + f.h_s[i]) / ht - 1.0).abs())
            .fold(0.0, f64::max);
        println!("{label}: max |h_r + h_rs + h_s - h_t| / h_t = {worst:.3e}");
        assert!(
            worst < 1e-4,
            "{label}: flowing thickness off h_t by {worst:.3e}"
        );
    }
}

// ---------------------------------------------------------------------------------
// Numerics.
// ---------------------------------------------------------------------------------

/// L1 difference of the fines profile of `coarse` and `fine` (fine has 2x the cells),
/// relative to the fines on the heap.
fn diff(coarse: &Solution, fine: &Solution) -> f64 {
    let (c, f) = (coarse.last(), fine.last());
    let r = f.x.len() / c.x.len();
    let mut num = 0.0;
    let mut den = 0.0;
    for i in 0..c.x.len() {
        let avg = f.fines[i * r..(i + 1) * r].iter().sum::<f64>() / r as f64;
        num += (c.fines[i] - avg).abs();
        den += avg;
    }
    num / den
}

// Physics/numerics: first-order upwind finite volumes converge at order one on a
// smooth solution. At t = 12 s (Table 6) and t = 200 s (Table 7, 3D, without packing so
// that a steady state exists) every front has left the heap line; the observed order from successive refinements 40-80-160-320
// must be ≥ 0.9.
#[test]
fn observed_grid_convergence_order_is_first() {
    for (label, p) in [
        ("2D table6", at(presets::table6(), 12.0, 40)),
        ("3D table7, P = 0", {
            let mut p = at(presets::table7(Dimension::Three), 200.0, 40);
            p.packing_rate = 0.0;
            p
        }),
    ] {
        let sols: Vec<Solution> = [40, 80, 160, 320]
            .iter()
            .map(|&n| solve_with(&p, n, 1e-8, 1e-10).unwrap())
            .collect();
        let d: Vec<f64> = sols.windows(2).map(|w| diff(&w[0], &w[1])).collect();
        let orders: Vec<f64> = d.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        println!("{label}: differences {d:?}, observed orders {orders:.3?}");
        let last = *orders.last().unwrap();
        assert!(last >= 0.9, "{label}: observed order {last:.3} < 0.9");
    }
}

// Numerics: the analytic Jacobian-vector product equals a finite difference of the
// right-hand side, and the declared sparsity pattern covers every non-zero.
#[test]
fn jacobian_matches_finite_differences_and_pattern() {
    for d in [Dimension::Two, Dimension::Three] {
        let p = presets::table7(d);
        let m = Model::new(&p, 12);
        let n = m.n_unknowns();
        // a state with every sub-layer present and η_rs near exhaustion in places
        let y: Vec<f64> = (0..n)
            .map(|i| match i % 5 {
                _ if i >= m.outflow_index() => 0.3,
                0 => 0.2 + 0.01 * (i as f64).sin(),
                1 => 0.002 * (1.0 + (i as f64).cos()),
                2 => 0.3 + 0.05 * (i as f64 * 0.7).sin(),
                3 => 0.1,
                _ => 1.0 + 0.1 * (i as f64 * 0.3).cos(),
            })
            .collect();
        let pattern = m.jacobian_pattern();
        let mut f0 = vec![0.0; n];
        let mut f1 = vec![0.0; n];
        for j in 0..n {
            let mut v = vec![0.0; n];
            v[j] = 1.0;
            let mut jv = vec![0.0; n];
            m.jac_mul(&y, &v, &mut jv);
            let h = 1e-8;
            let mut yh = y.clone();
            yh[j] += h;
            m.rhs(&yh, &mut f1);
            yh[j] -= 2.0 * h;
            m.rhs(&yh, &mut f0);
            for i in 0..n {
                let fd = (f1[i] - f0[i]) / (2.0 * h);
                let scale = 1.0 + jv[i].abs().max(fd.abs());
                assert!(
                    (fd - jv[i]).abs() < 1e-4 * scale,
                    "{d:?}: J[{i},{j}] analytic {} vs finite difference {fd}",
                    jv[i]
                );
                if jv[i] != 0.0 {
                    assert!(
                        pattern
                            .binary_search_by_key(&(j, i), |&(r, c)| (c, r))
                            .is_ok(),
                        "{d:?}: non-zero J[{i},{j}] missing from the sparsity pattern"
                    );
                }
            }
        }
    }
}

// Numerics: the block-bidiagonal LU used inside the BDF's Newton iteration solves
// the same linear systems as faer's general sparse LU: both runs agree to the
// integration tolerance (they differ only by round-off steering the step control).
#[test]
fn block_solver_agrees_with_faer_sparse_lu() {
    use heapseg::slm::LinearSolverKind;
    for d in [Dimension::Two, Dimension::Three] {
        let p = at(presets::table7(d), 3.0, 80);
        let a =
            slm::solve_with_solver(&p, 80, 1e-7, 1e-9, LinearSolverKind::BlockBidiagonal).unwrap();
        let b = slm::solve_with_solver(&p, 80, 1e-7, 1e-9, LinearSolverKind::FaerSparseLu).unwrap();
        let worst = a
            .last()
            .fines
            .iter()
            .zip(&b.last().fines)
            .map(|(x, y)| (x - y).abs() / a.model.ht)
            .fold(0.0, f64::max);
        println!("{d:?}: max fines difference {worst:.2e} h_t");
        assert!(worst < 1e-5, "{d:?}: solvers differ by {worst:e}");
    }
}

// Physics: Eq. 76 is Eqs. 63, 64 and 70 rewritten with A = αδ, B = sqrt(2(1-β)/(3δ))
// and K = F_V/(1-ε): both must give the same Q for any micro-parameters, including
// Q = 0 when the equivalent opening is smaller than the fines.
#[test]
fn eq76_agrees_with_the_derivation_eqs_63_to_71() {
    let mut checked = 0;
    for &alpha in &[1e-3, 0.05, 2.0] {
        for &delta in &[0.3, 1.0, 2.5] {
            for &beta in &[0.0, 0.2, 0.6] {
                for &p in &[1.0, 2.0, 2.7] {
                    for &(df, ds) in &[(3e-3, 0.5e-3), (2e-3, 0.9e-3), (4e-3, 2.5e-3)] {
                        for &eps in &[0.3, 0.45] {
                            for &mi in &[0.05, 0.2, 0.5] {
                                let o = Openings {
                                    alpha,
                                    delta,
                                    beta,
                                    p,
                                    coarse_diameter: df,
                                    fine_diameter: ds,
                                };
                                let fv = 4.2e-5;
                                let k = fv / (1.0 - eps);
                                let a = q_from_openings(&o, mi, eps);
                                let b = q_eq76(&o.lumped(), mi, fv, k);
                                assert!(
                                    (a - b).abs() <= 1e-12 * a.abs().max(1e-300),
                                    "Q from Eqs. 63-70 {a:e} vs Eq. 76 {b:e} ({o:?}, ε {eps}, M_i {mi})"
                                );
                                if a > 0.0 {
                                    checked += 1;
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    assert!(checked > 100, "only {checked} cases with Q > 0");
}

// Physics: the switching function that turns Q off as h_rs → 0 (and P as h_s → 0)
// is 0 at zero thickness, odd (an undershoot is pushed back), 1/√2 at the exhaustion
// thickness, → 1 for a full layer, increasing, and its derivative is exact.
#[test]
fn switching_function_properties() {
    let e = 1e-3;
    assert_eq!(switch(0.0, e), 0.0);
    assert!((switch(e, e) - 0.5f64.sqrt()).abs() < 1e-12);
    assert!(switch(1.0, e) > 1.0 - 1e-6);
    assert!((switch(-3e-4, e) + switch(3e-4, e)).abs() < 1e-15);
    let mut last = -1.0;
    for k in 0..1000 {
        let x = -0.01 + 2e-5 * k as f64;
        let s = switch(x, e);
        assert!(s > last, "not increasing at {x}");
        last = s;
        let h = 1e-9;
        let fd = (switch(x + h, e) - switch(x - h, e)) / (2.0 * h);
        assert!((fd - switch_derivative(x, e)).abs() < 1e-4 * (1.0 + fd.abs()));
    }
}

// Physics: where the segregating layer runs out of fines screening must stop and
// where the separated layer is empty nothing can pack. With P = 2 Q (packing faster
// than penetration) the separated layer is emptied by packing: it must stay ≥ 0 and
// thin, the solver must not stall, and the fines end up packed (balance kept).
#[test]
fn exhaustion_packing_faster_than_penetration() {
    let mut p = at(presets::table6(), 4.0, 120);
    p.packing_rate = 2.0 * p.penetration_rate();
    let (s, m) = run(&p);
    let lo = min_thickness(&s);
    assert!(lo > -1e-6, "negative thickness {lo:e} h_t");
    let f = s.last();
    let hs_max = f.h_s.iter().copied().fold(0.0, f64::max) / s.model.ht;
    let hsp_max = f.h_sp.iter().copied().fold(0.0, f64::max) / s.model.ht;
    println!(
        "P = 2Q: max h_s = {hs_max:.3e} h_t, max h_sp = {hsp_max:.3} h_t, steps {}",
        s.stats.steps
    );
    assert!(
        hs_max < 0.02,
        "separated layer should be emptied by packing: {hs_max}"
    );
    assert!(hsp_max > 0.1);
    assert_conserved(&s, "P > Q");
    assert!(m.balance.fines_out < 1e-3 * m.balance.fines_fed);
}

// Physics: at M_i = 0.001 the few fines are screened out almost at once: h_rs drops
// from h_t to zero within the first cells (the sink ∝ 1/M_i), and the switch keeps it
// at zero without negative values.
#[test]
fn exhaustion_at_tiny_mixing_ratio() {
    let mut p = at(presets::table6(), 3.0, 120);
    p.mixing_ratio = 0.001;
    let (s, m) = run(&p);
    assert!(min_thickness(&s) > -1e-6);
    let sl = m.screening_length_m.expect("segregating layer exhausted");
    println!("M_i = 0.001: screening length {:.3} cm", sl / CM);
    assert!(sl < 2.0 * CM, "screening length {sl}");
    assert_conserved(&s, "M_i = 0.001");
}

// ---------------------------------------------------------------------------------
// The report's findings (Section 4.2), as properties of the solutions. Table 6 at
// t = 1.5 s unless said otherwise (the study time of Figs. 20-24).
// ---------------------------------------------------------------------------------

const T_SWEEP: f64 = slm::study::SWEEP_TIME_2D;

fn sweep(set: impl Fn(&mut SlmParams, f64), values: &[f64], t: f64) -> Vec<Metrics> {
    values
        .iter()
        .map(|&v| {
            let mut p = at(presets::table6(), t, 120);
            set(&mut p, v);
            run(&p).1
        })
        .collect()
}

fn zone(m: &Metrics) -> f64 {
    m.segregation_zone_width_m.unwrap()
}
fn peak(m: &Metrics) -> f64 {
    m.peak_mixing_ratio.unwrap()
}

// Fig. 20: higher penetration rate → fines concentrate closer to the centre (narrower
// zone) with a higher peak. Note: the peak saturates at the plateau M* set by the flux
// balance once the layer is fully screened, so at Q ≥ 0.15 cm/s the peaks are equal
// within 1 %; the test asks for strictly higher peaks only where not saturated.
#[test]
fn finding_higher_penetration_narrows_zone_and_raises_peak() {
    let qs = [0.01, 0.05, 0.1, 0.2];
    let m = sweep(
        |p, v| p.penetration = Penetration::Given(v * CM),
        &qs,
        T_SWEEP,
    );
    for (q, m) in qs.iter().zip(&m) {
        println!(
            "Q = {q} cm/s: zone {:.2} cm, peak {:.3}",
            zone(m) / CM,
            peak(m)
        );
    }
    for w in m.windows(2) {
        assert!(zone(&w[1]) < zone(&w[0]), "zone not narrower at higher Q");
        assert!(peak(&w[1]) > peak(&w[0]) - 1e-9, "peak lower at higher Q");
    }
    assert!(peak(&m[2]) > peak(&m[1]) + 0.05 && peak(&m[1]) > peak(&m[0]) + 0.05);
    // Q = 0.01 cm/s: "almost uniform": the peak stays within 20 % of M_i
    assert!(peak(&m[0]) < 1.2 * 0.2);
}

// Fig. 23: a lower initial mixing ratio gives a narrower segregation zone and a
// higher peak. Reproduced for the enrichment M/M_i (and the segregation index); the
// raw peak M is *lower* at lower M_i in this model (there are fewer fines to pile
// up: M* = 0.36 at M_i = 0.1 vs 0.51 at 0.2), so the report's "high peak value" is
// read as the peak relative to the feed.
#[test]
fn finding_lower_mixing_ratio_narrows_zone_and_raises_relative_peak() {
    let mis = [0.1, 0.2, 0.3, 0.4];
    let m = sweep(|p, v| p.mixing_ratio = v, &mis, T_SWEEP);
    for (mi, m) in mis.iter().zip(&m) {
        println!(
            "M_i = {mi}: zone {:.2} cm, peak {:.3} (x{:.2}), index {:.3}",
            zone(m) / CM,
            peak(m),
            peak(m) / mi,
            m.segregation_index.unwrap()
        );
    }
    for (w, mi) in m.windows(2).zip(mis.windows(2)) {
        assert!(zone(&w[0]) < zone(&w[1]), "zone not narrower at lower M_i");
        assert!(peak(&w[0]) / mi[0] > peak(&w[1]) / mi[1], "relative peak");
        assert!(w[0].segregation_index > w[1].segregation_index);
    }
}

// Fig. 24: a lower feed rate gives a narrower zone (fines are dragged less far by
// the coarse before they separate).
#[test]
fn finding_lower_feed_rate_narrows_zone() {
    let fv = [21.0, 42.0, 84.0];
    let m = sweep(|p, v| p.feed_rate = v * 1e-6, &fv, T_SWEEP);
    for (f, m) in fv.iter().zip(&m) {
        println!(
            "F_V = {f} cm3/s: zone {:.2} cm, screening length {:.2} cm",
            zone(m) / CM,
            m.screening_length_m.unwrap() / CM
        );
    }
    for w in m.windows(2) {
        assert!(zone(&w[0]) < zone(&w[1]));
        assert!(w[0].screening_length_m.unwrap() < w[1].screening_length_m.unwrap());
    }
}

// Fig. 25: a longer heap line gives more segregation (segregation index on the 10
// boxes), compared once the fines cover every heap line (t = 10 s).
#[test]
fn finding_longer_heap_line_segregates_more() {
    let ls = [20.0, 30.0, 50.0];
    let m = sweep(|p, v| p.heap_length = v * CM, &ls, slm::study::LENGTH_TIME);
    for (l, m) in ls.iter().zip(&m) {
        println!("L = {l} cm: index {:.3}", m.segregation_index.unwrap());
    }
    for w in m.windows(2) {
        assert!(w[1].segregation_index.unwrap() > w[0].segregation_index.unwrap());
    }
}

// Fig. 21: at a higher packing rate the fines deposit into the static sub-layer
// closer to the heap centre (centroid of the packed fines moves inwards).
#[test]
fn finding_higher_packing_deposits_fines_nearer_the_centre() {
    let ps = [0.005, 0.01, 0.02];
    let m = sweep(|p, v| p.packing_rate = v * CM, &ps, T_SWEEP);
    for (pk, m) in ps.iter().zip(&m) {
        println!(
            "P = {pk} cm/s: packed centroid {:.3} cm",
            m.packed_fines_centroid_m.unwrap() / CM
        );
    }
    for w in m.windows(2) {
        assert!(w[1].packed_fines_centroid_m.unwrap() < w[0].packed_fines_centroid_m.unwrap());
    }
}

// Fig. 22: at a lower velocity ratio the fines separate more (higher peak, higher
// segregation index).
#[test]
fn finding_lower_velocity_ratio_separates_more() {
    let rs = [0.1, 0.2, 0.5];
    let m = sweep(|p, v| p.velocity_ratio = v, &rs, T_SWEEP);
    for (r, m) in rs.iter().zip(&m) {
        println!(
            "R = {r}: index {:.3}, peak {:.3}",
            m.segregation_index.unwrap(),
            peak(m)
        );
    }
    for w in m.windows(2) {
        assert!(w[0].segregation_index.unwrap() > w[1].segregation_index.unwrap());
        assert!(peak(&w[0]) > peak(&w[1]));
    }
}

// Figs. 26-28: the 3D heap segregates more than the 2D one at the same parameters
// (Table 7): the velocity falls along the conical heap, so the segregating layer is
// screened at a shorter distance and the fines stay in a narrower zone. At a fixed
// time this comparison is weak: the 3D front is at 11 cm (3 s) and 16 cm (6 s) while
// the 2D layer covers all 30 cm, and every length behind a front is bounded by it;
// `finding_3d_screens_sooner_at_equal_coverage` compares equal fronts. Note: the
// 10-box index at a fixed time is not larger in 3D here (1.20 vs 1.27 at 6 s), because
// boxes far down the 3D heap are still coarse-free or empty; the report's statement is
// reproduced by the screening length and the zone width.
#[test]
fn finding_3d_segregates_more_than_2d() {
    for t in [3.0, 6.0] {
        let (_, m2) = run(&at(presets::table7(Dimension::Two), t, 120));
        let (_, m3) = run(&at(presets::table7(Dimension::Three), t, 120));
        // In 2D (v_r ≈ 34 cm/s) the segregating layer is not exhausted within L =
        // 30 cm: no screening length on the heap line, i.e. longer than L.
        let s2 = m2.screening_length_m.unwrap_or(f64::INFINITY);
        let s3 = m3
            .screening_length_m
            .expect("3D: segregating layer exhausted on the heap line");
        println!(
            "t = {t}: screening length 2D {:.2} cm 3D {:.2} cm; zone 2D {:.2} cm 3D {:.2} cm",
            s2 / CM,
            s3 / CM,
            zone(&m2) / CM,
            zone(&m3) / CM
        );
        assert!(s3 < s2);
        assert!(zone(&m3) < zone(&m2));
    }
}

// Conservation: with equal voidages and no packing the sources move volume between
// sub-layers without changing it (S = 0, docs/slm-analytic.md §4), so the flowing bulk
// volume is the bulk feed F_V t/(1 − ε) until the flow reaches the heap end, and the
// volume-equivalent front sits where that volume fills the heap line at h_t:
// 2D w h_t front = F_V t/(1 − ε); 3D π cos φ h_t ((x_0 + front)² − x_0²) = F_V t/(1 − ε).
#[test]
fn front_position_holds_the_fed_volume() {
    for d in [Dimension::Two, Dimension::Three] {
        let mut p = presets::table7(d);
        p.voidage_segregating = 0.4;
        p.packing_rate = 0.0;
        let times = match d {
            Dimension::Two => vec![0.1, 0.2, 0.4],
            Dimension::Three => vec![1.0, 3.0, 6.0],
        };
        p.numerics.end_time = *times.last().unwrap();
        p.numerics.output_times = times;
        p.numerics.cells = 160;
        p.numerics.rtol = 1e-8;
        p.numerics.atol = 1e-10;
        let s = solve(&p).unwrap();
        let bulk = |t: f64| p.feed_rate * t / (1.0 - 0.4);
        let x0 = p.inner_radius();
        for f in &s.snapshots {
            let front = slm::front_position(&s.model, f);
            let exact = match d {
                Dimension::Two => bulk(f.t) / (p.width * p.layer_thickness),
                Dimension::Three => {
                    let c = std::f64::consts::PI * p.cos_phi() * p.layer_thickness;
                    (x0 * x0 + bulk(f.t) / c).sqrt() - x0
                }
            };
            println!(
                "{}D t = {} s: front {:.5} cm, fed volume at h_t {:.5} cm",
                d.number(),
                f.t,
                front / CM,
                exact / CM
            );
            assert!(exact < 0.6 * (p.heap_length - x0), "still on the heap line");
            assert!(
                (front - exact).abs() < 1e-6 * exact,
                "{}D t = {}: front {front} m, fed {exact} m",
                d.number(),
                f.t
            );
        }
    }
}

// Fig. 26 at equal front coverage (src/slm/coverage.rs). Behind its front each model
// carries its steady segregating sub-layer, so the 3D screening length is the closed
// form's (x_s − x_0 = 6.69 cm, less the last 1 % of h_rs and the bulk flow's growth by
// S > 0) at every coverage past it, the same at every coverage, and the 2D layer is not
// screened on the heap line at all (closed form 46.2 cm > L = 30 cm). The fines' zone
// is narrower and the peak higher in 3D at every coverage, and the zone's share of the
// covered line falls with coverage in 3D while it stays near 0.8 in 2D: at equal fronts
// the difference still grows, as the report says it does with time.
#[test]
fn finding_3d_screens_sooner_at_equal_coverage() {
    let targets = [0.25, 0.5, 0.75];
    let runs: Vec<_> = [Dimension::Two, Dimension::Three]
        .iter()
        .map(|&d| {
            slm::coverage::solve_at_coverage(&presets::table7(d), &targets, 160, 1e-4, 1e-6)
                .unwrap()
        })
        .collect();
    let (r2, r3) = (&runs[0].rows, &runs[1].rows);
    let p3 = presets::table7(Dimension::Three);
    let x0 = p3.inner_radius();
    let xs = (x0 * x0
        + p3.feed_rate * p3.mixing_ratio
            / (std::f64::consts::PI * 0.05 * CM * p3.cos_phi().powi(2)))
    .sqrt();
    let mut share3 = Vec::new();
    for (a, b) in r2.iter().zip(r3) {
        let (m2, m3) = (&a.metrics, &b.metrics);
        println!(
            "coverage {:.4}/{:.4}: t {:.3}/{:.3} s, screening {:?}/{:.3} cm, zone {:.2}/{:.2} cm, peak {:.3}/{:.3} (2D/3D)",
            a.coverage,
            b.coverage,
            m2.time_s,
            m3.time_s,
            m2.screening_length_m.map(|v| v / CM),
            m3.screening_length_m.unwrap() / CM,
            m2.segregation_zone_width_m.unwrap() / CM,
            m3.segregation_zone_width_m.unwrap() / CM,
            m2.peak_mixing_ratio.unwrap(),
            m3.peak_mixing_ratio.unwrap()
        );
        for r in [a, b] {
            assert!(
                (r.coverage - r.target).abs() < 2e-3,
                "coverage {} for {}",
                r.coverage,
                r.target
            );
        }
        // the fixed-time comparison's confound: equal fronts come at very different times
        assert!(m3.time_s > 5.0 * m2.time_s);
        assert!(
            m2.screening_length_m.is_none(),
            "2D screened on the line: {m2:?}"
        );
        // at coverage 0.25 the 3D front (7.4 cm) is only 0.7 cm past x_s, inside its own
        // smeared width, so the steady closed form holds from 0.5 on
        let s3 = m3.screening_length_m.unwrap();
        if a.target >= 0.5 {
            assert!(
                s3 < xs - x0 && s3 > 0.9 * (xs - x0),
                "3D screening {s3} m, closed form {} m",
                xs - x0
            );
        }
        let (z2, z3) = (
            m2.segregation_zone_width_m.unwrap(),
            m3.segregation_zone_width_m.unwrap(),
        );
        assert!(z3 < z2);
        assert!(m3.peak_mixing_ratio.unwrap() > m2.peak_mixing_ratio.unwrap());
        assert!(z2 / m2.front_m > 0.75, "2D zone share {}", z2 / m2.front_m);
        share3.push(z3 / m3.front_m);
    }
    // past x_s the 3D screening length no longer moves with coverage (within a cell)
    let dx = (p3.heap_length - x0) / 160.0;
    let s = |k: usize| r3[k].metrics.screening_length_m.unwrap();
    assert!(
        (s(1) - s(2)).abs() < dx,
        "3D screening {} vs {} m",
        s(1),
        s(2)
    );
    assert!(
        share3.windows(2).all(|w| w[1] < w[0]),
        "3D zone shares {share3:?}"
    );
    assert!(share3[2] < 0.6);
}

// Bad coverage targets are refused with the valid range, never solved.
#[test]
fn coverage_targets_outside_the_line_are_refused() {
    for bad in [vec![0.0], vec![1.0], vec![0.5, 0.4], vec![f64::NAN], vec![]] {
        let e = slm::coverage::solve_at_coverage(
            &presets::table7(Dimension::Two),
            &bad,
            40,
            1e-3,
            1e-5,
        )
        .unwrap_err();
        assert!(matches!(e, Error::Input(_)), "{bad:?}: {e}");
        if !bad.is_empty() {
            assert!(e.to_string().contains("(0, 1)"), "{e}");
        }
    }
}

// Fig. 18: with time the peak rises and the segregation zone widens.
#[test]
fn finding_peak_rises_and_zone_widens_with_time() {
    let mut p = presets::table6();
    p.numerics.cells = 120;
    let s = solve(&p).unwrap();
    let m: Vec<Metrics> = s.snapshots.iter().map(|f| metrics(&s.model, f)).collect();
    for w in m.windows(2) {
        assert!(zone(&w[1]) > zone(&w[0]));
        assert!(peak(&w[1]) >= peak(&w[0]) - 1e-9);
    }
    assert!(peak(&m[1]) > peak(&m[0]) + 0.05);
}

// ---------------------------------------------------------------------------------
// Extremes: no NaN, no negative thickness, sensible limits.
// ---------------------------------------------------------------------------------

// Physics: without penetration nothing separates: the mixing ratio is M_i wherever
// the flow has arrived, and no separated or remained sub-layer forms.
#[test]
fn extreme_no_penetration_gives_flat_profile() {
    let mut p = at(presets::table6(), 4.0, 60);
    p.penetration = Penetration::Given(1e-12);
    let (s, m) = run(&p);
    assert!(min_thickness(&s) > -1e-9);
    for mm in s.last().mixing_ratio.iter().flatten() {
        assert!((mm - 0.2).abs() < 1e-6, "M = {mm} with Q → 0");
    }
    assert!(m.segregation_index.unwrap() < 1e-5);
}

#[test]
fn extreme_mixing_ratios_and_velocity_ratios() {
    for (label, set) in [
        (
            "M_i = 0.001",
            Box::new(|p: &mut SlmParams| p.mixing_ratio = 0.001) as Box<dyn Fn(&mut SlmParams)>,
        ),
        (
            "M_i = 0.9",
            Box::new(|p: &mut SlmParams| p.mixing_ratio = 0.9),
        ),
        (
            "R = 0.01",
            Box::new(|p: &mut SlmParams| p.velocity_ratio = 0.01),
        ),
        (
            "R = 1",
            Box::new(|p: &mut SlmParams| p.velocity_ratio = 1.0),
        ),
        (
            "P = 5 Q",
            Box::new(|p: &mut SlmParams| p.packing_rate = 5e-3),
        ),
    ] {
        for d in [Dimension::Two, Dimension::Three] {
            let mut p = at(presets::table7(d), 6.0, 80);
            set(&mut p);
            let (s, m) = run(&p);
            let lo = min_thickness(&s);
            println!(
                "{label} {d:?}: min thickness {lo:.2e} h_t, index {:?}, steps {}",
                m.segregation_index, s.stats.steps
            );
            assert!(lo > -1e-6, "{label} {d:?}: negative thickness {lo:e}");
            assert!(m.balance.fines_relative_error.abs() < 1e-6, "{label} {d:?}");
            assert!(
                m.segregation_index.is_some_and(f64::is_finite),
                "{label} {d:?}"
            );
        }
    }
}

// Physics: with R = 1 the separated fines move as fast as the coarse, so the flowing
// layer keeps the feed's velocity (2D: no velocity change along x).
#[test]
fn extreme_velocity_ratio_one_keeps_inlet_velocity_in_2d() {
    let mut p = at(presets::table6(), 4.0, 60);
    p.velocity_ratio = 1.0;
    // equal voidages and no packing: the bulk source S of Eq. 60 vanishes
    let (s, _) = run(&p);
    let v0 = p.inlet_velocity();
    for v in &s.last().v_r {
        assert!((v / v0 - 1.0).abs() < 1e-6, "v_r = {v}, inlet {v0}");
    }
}

#[test]
fn extreme_long_times_and_grids() {
    // very long time: steady flowing layers, still conserving
    let mut p = at(presets::table4(), 2000.0, 60);
    p.numerics.output_times = vec![10.0, 100.0, 2000.0];
    let (s, _) = run(&p);
    assert!(min_thickness(&s) > -1e-6);
    assert_conserved(&s, "t = 2000 s");
    println!("t = 2000 s: {} steps", s.stats.steps);
    // very coarse and very fine grids
    for n in [10, 1500] {
        let p = at(presets::table6(), 2.0, n);
        let (s, m) = run(&p);
        println!(
            "{n} cells: index {:?}, {:.0} ms",
            m.segregation_index,
            s.stats.wall_time_s * 1e3
        );
        assert!(min_thickness(&s) > -1e-6);
        assert!(m.balance.fines_relative_error.abs() < 1e-6);
    }
}

// Unphysical combinations are refused with a message, not solved.
#[test]
fn unphysical_parameters_are_refused() {
    let mut p = presets::table6();
    p.voidage_separated = 1.0;
    let e = p.validated("t").unwrap_err().to_string();
    assert!(
        e.contains("voidage_separated = 1: must be in [0, 1)"),
        "{e}"
    );
    let mut p = presets::table7(Dimension::Three);
    p.feeder_opening = 0.6;
    let e = p.validated("t").unwrap_err().to_string();
    assert!(e.contains("feeder_opening = 0.6"), "{e}");
    assert!(presets::preset("table9", None).is_err());
}

// ---------------------------------------------------------------------------------
// Parameter files: every problem named with key, value and what is valid.
// ---------------------------------------------------------------------------------

const GOOD: &str = r#"
dimension = 2
mixing_ratio = 0.2
feed_rate = 4.2e-5
layer_thickness = 5.0e-3
heap_length = 0.30
width = 0.10
repose_angle = 30.0
penetration_rate = 1.0e-3
velocity_ratio = 0.2
packing_rate = 0.0
voidage_remained = 0.5
voidage_segregating = 0.5
voidage_separated = 0.5

[numerics]
cells = 60
end_time = 2.0
output_times = [1.0, 2.0]
"#;

fn parse(text: &str) -> Result<SlmParams, Error> {
    SlmParams::from_toml_str(text, "params.toml")
}

fn problems(text: &str) -> String {
    match parse(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => {
            let s = e.to_string();
            assert!(s.starts_with("params.toml"), "{s}");
            s
        }
    }
}

fn replace(key: &str, line: &str) -> String {
    GOOD.lines()
        .map(|l| {
            if l.starts_with(&format!("{key} =")) {
                line.to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn good_file_parses_and_matches_table6() {
    let p = parse(GOOD).unwrap();
    let t6 = presets::table6();
    assert_eq!(p.dimension, Dimension::Two);
    assert!((p.inlet_velocity() - t6.inlet_velocity()).abs() < 1e-12);
    assert_eq!(p.voidage_packed, 0.5);
}

#[test]
fn bad_file_mixing_ratio_out_of_range() {
    let e = problems(&replace("mixing_ratio", "mixing_ratio = 1.2"));
    assert!(
        e.contains("mixing_ratio = 1.2: must be in [1e-8, 1)"),
        "{e}"
    );
}

#[test]
fn bad_file_unknown_key_is_named() {
    let e = problems(&format!("{GOOD}\n[extra]\n"));
    assert!(e.contains("extra"), "{e}");
    let e = problems(&GOOD.replace("velocity_ratio = 0.2", "velocity_ratio = 0.2\nvelocty = 3"));
    assert!(e.contains("unknown field `velocty`"), "{e}");
    assert!(e.contains("params.toml:"), "{e}");
}

#[test]
fn bad_file_syntax_error_names_the_line() {
    let e = problems(&GOOD.replace("heap_length = 0.30", "heap_length = = 0.30"));
    // heap_length is on line 6 of GOOD (line 1 is empty)
    assert!(e.starts_with("params.toml:6:"), "{e}");
}

#[test]
fn bad_file_wrong_type() {
    let e = problems(&replace("feed_rate", "feed_rate = \"fast\""));
    assert!(e.contains("params.toml:4:"), "{e}");
}

#[test]
fn bad_file_negative_feed_and_thickness_listed_together() {
    let t = replace("feed_rate", "feed_rate = -1.0");
    let e = problems(&t.replace("layer_thickness = 5.0e-3", "layer_thickness = 0.0"));
    assert!(e.contains("feed_rate = -1: must be > 0"), "{e}");
    assert!(e.contains("layer_thickness = 0: must be > 0"), "{e}");
    assert!(e.contains("2 problem(s)"), "{e}");
}

#[test]
fn bad_file_dimension_and_geometry() {
    let e = problems(&replace("dimension", "dimension = 4"));
    assert!(e.contains("dimension = 4: must be 2 or 3"), "{e}");
    let e = problems(&replace("width", ""));
    assert!(
        e.contains("width missing: required for dimension = 2"),
        "{e}"
    );
    let e = problems(&replace("dimension", "dimension = 3"));
    assert!(
        e.contains("feeder_opening missing: required for dimension = 3"),
        "{e}"
    );
}

#[test]
fn bad_file_penetration_given_twice_or_not_at_all() {
    let both = format!(
        "{}\n[correlation]\na = 1e-4\nb = 0.9\np = 2.0\nsize_ratio = 0.25\ncoarse_diameter = 3e-3\n",
        GOOD
    );
    let e = problems(&both);
    assert!(
        e.contains("penetration_rate and [correlation] both given"),
        "{e}"
    );
    let e = problems(&replace("penetration_rate", ""));
    assert!(e.contains("penetration_rate missing"), "{e}");
    let e = problems(&replace("penetration_rate", "penetration_rate = -0.1"));
    assert!(e.contains("penetration_rate = -0.1: must be >= 0"), "{e}");
}

#[test]
fn bad_file_voidages_ratio_angle() {
    let e = problems(&replace("voidage_remained", "voidage_remained = 1.0"));
    assert!(e.contains("voidage_remained = 1: must be in [0, 1)"), "{e}");
    let e = problems(&replace("velocity_ratio", "velocity_ratio = 0"));
    assert!(e.contains("velocity_ratio = 0: must be in (0, 1]"), "{e}");
    let e = problems(&replace("repose_angle", "repose_angle = 95"));
    assert!(
        e.contains("repose_angle = 95: must be in (0, 90) degrees"),
        "{e}"
    );
    let e = problems(&replace("packing_rate", "packing_rate = -1e-3"));
    assert!(e.contains("packing_rate = -0.001: must be >= 0"), "{e}");
}

#[test]
fn bad_file_numerics() {
    let e = problems(&GOOD.replace("cells = 60", "cells = 5"));
    assert!(
        e.contains("numerics.cells = 5: must be an integer in [10, 100000]"),
        "{e}"
    );
    let e = problems(&GOOD.replace("output_times = [1.0, 2.0]", "output_times = [2.0, 1.0]"));
    assert!(
        e.contains("numerics.output_times[1] = 1: times must be strictly ascending"),
        "{e}"
    );
    let e = problems(&GOOD.replace("output_times = [1.0, 2.0]", "output_times = [1.0, 3.0]"));
    assert!(
        e.contains("numerics.output_times[1] = 3: must be in (0, end_time = 2]"),
        "{e}"
    );
    let e = problems(&GOOD.replace("end_time = 2.0", "end_time = 2.0\nrtol = 0.5"));
    assert!(
        e.contains("numerics.rtol = 0.5: must be in (0, 0.1]"),
        "{e}"
    );
    let e = problems(&GOOD.replace(
        "end_time = 2.0",
        "end_time = 2.0\nexhaustion_thickness = 0.5",
    ));
    assert!(e.contains("numerics.exhaustion_thickness = 0.5"), "{e}");
}

#[test]
fn bad_file_correlation_values() {
    let text = format!(
        "{}\n[correlation]\na = 1e-4\nb = 0.9\np = 2.0\nsize_ratio = 1.5\ncoarse_diameter = 3e-3\n",
        replace("penetration_rate", "")
    );
    let e = problems(&text);
    assert!(
        e.contains("correlation.size_ratio = 1.5: must be in (0, 1)"),
        "{e}"
    );
}

#[test]
fn correlation_file_gives_q_from_eq76() {
    let c = slm::study::fig29_correlation(Dimension::Two);
    let text = format!(
        "{}\n[correlation]\na = {:e}\nb = {}\np = {}\nsize_ratio = {}\ncoarse_diameter = {:e}\n",
        replace("penetration_rate", ""),
        c.a,
        c.b,
        c.p,
        c.size_ratio,
        c.coarse_diameter
    );
    let p = parse(&text).unwrap();
    let k = p.feed_rate / (1.0 - p.voidage_segregating);
    let expect = q_eq76(&c, p.mixing_ratio, p.feed_rate, k);
    assert!((p.penetration_rate() - expect).abs() < 1e-15);
    assert!(p.penetration_rate() > 0.0);
}

// ---------------------------------------------------------------------------------
// Outputs.
// ---------------------------------------------------------------------------------

#[test]
fn run_writes_profiles_metrics_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let mut p = presets::table4();
    p.numerics.cells = 60;
    let s = solve(&p).unwrap();
    slm::study::write_run(dir.path(), &s).unwrap();
    let csv = std::fs::read_to_string(dir.path().join("profiles.csv")).unwrap();
    assert!(csv.starts_with("x,t,M,h_r,h_rs,h_s,h_sp,v_r\n"));
    assert_eq!(csv.lines().count(), 1 + 60 * p.numerics.output_times.len());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("metrics.json")).unwrap())
            .unwrap();
    for key in [
        "segregation_index",
        "peak_mixing_ratio",
        "segregation_zone_width",
    ] {
        assert!(
            json[key].as_f64().is_some(),
            "{key} missing in metrics.json"
        );
    }
    for key in [
        "steps",
        "rhs_evaluations",
        "jacobian_evaluations",
        "wall_time_s",
    ] {
        assert!(
            json["solver"][key].as_f64().is_some(),
            "solver.{key} missing"
        );
    }
    for f in [
        "mixing_ratio.svg",
        "thickness_segregating.svg",
        "thickness_separated.svg",
        "thickness_remained.svg",
    ] {
        let svg = std::fs::read_to_string(dir.path().join(f)).unwrap();
        assert!(svg.contains("<svg"), "{f}");
    }
}

#[test]
fn cli_preset_and_bad_file_exit_codes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let st = assert_cmd::Command::cargo_bin("heapseg")
        .unwrap()
        .args(["slm", "--preset", "table7", "--dimension", "3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    assert!(out.join("metrics.json").exists() && out.join("profiles.csv").exists());
    let good = dir.path().join("good.toml");
    std::fs::write(&good, GOOD).unwrap();
    let out2 = dir.path().join("out2");
    let st = assert_cmd::Command::cargo_bin("heapseg")
        .unwrap()
        .args(["slm"])
        .arg(&good)
        .arg("--out")
        .arg(&out2)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let csv = std::fs::read_to_string(out2.join("profiles.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 60 * 2, "60 cells x 2 output times");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, replace("mixing_ratio", "mixing_ratio = 1.2")).unwrap();
    let st = assert_cmd::Command::cargo_bin("heapseg")
        .unwrap()
        .args(["slm"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&st.stderr).contains("mixing_ratio = 1.2: must be in [1e-8, 1)")
    );
    let st = assert_cmd::Command::cargo_bin("heapseg")
        .unwrap()
        .args(["slm", "--preset", "table6", "--dimension", "4"])
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
}

// Figs. 16-29: the study writes a CSV and an SVG for every figure.
#[test]
fn study_writes_every_figure() {
    let dir = tempfile::tempdir().unwrap();
    let md = slm::study::run_all(dir.path()).unwrap();
    println!("{md}");
    for id in [
        "fig16", "fig17", "fig18", "fig19", "fig20", "fig21", "fig22", "fig23", "fig24", "fig25",
        "fig26a", "fig26b", "fig27", "fig28", "fig29",
    ] {
        assert!(dir.path().join(format!("{id}.csv")).exists(), "{id}.csv");
    }
    for svg in [
        "fig18.svg",
        "fig19a.svg",
        "fig19b.svg",
        "fig19c.svg",
        "fig26a-a.svg",
        "fig29.svg",
    ] {
        assert!(dir.path().join(svg).exists(), "{svg}");
    }
}
