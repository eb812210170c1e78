//! The SLM against its own closed-form solutions (issue 14; derivations in
//! docs/slm-analytic.md). Each closed form is an exact property of the steady state of
//! Eqs. 77–89 *and* of the finite-volume scheme (both schemes are conservative with the
//! exact cell areas of `slm::grid`), so its discretisation error is zero at the cell
//! faces: what is left is the BDF's error (rtol 1e-8 here), the distance from the
//! steady state at the chosen time, and the exhaustion switch σ(η) = η/√(η² + η_e²),
//! whose deficit 1 − σ ≤ η_e²/(2η²) = 1.25e-5 at η ≥ 0.2 (η_e = 1e-3). The tolerances
//! below are those, not grid errors; where a quantity is read at cell centres (the
//! threshold-based screening length) the tolerance is the stated grid term.
//!
//! Symbols ↔ code: F_V `feed_rate`, M_i `mixing_ratio`, w `width`, Q `penetration`
//! (Given), φ `repose_angle`, h_t `layer_thickness`, R `velocity_ratio`, ε_r/ε_rs/ε_s
//! `voidage_remained/segregating/separated`, x_0 `SlmParams::inner_radius()`.

// Parallel per-cell arrays (fields, faces, areas) read by one index.
#![allow(clippy::needless_range_loop)]

use heapseg::slm::params::{Dimension, Integrator, Penetration, Scheme, SlmParams};
use heapseg::slm::{Solution, metrics, presets, solve_with};
use std::f64::consts::PI;

const CM: f64 = 1e-2;
const RTOL: f64 = 1e-8;
const ATOL: f64 = 1e-10;

/// The closed forms are steady states of the semi-discrete equations, so they run on
/// the BDF for both schemes: its fixed point is that steady state exactly, while the
/// SSP integrator's (TVD's default) is off by its O(h²) splitting error, which
/// `tests/slm_ssp.rs` measures.
fn at(mut p: SlmParams, t: f64, scheme: Scheme) -> SlmParams {
    p.numerics.end_time = t;
    p.numerics.output_times = vec![t];
    p.numerics.scheme = scheme;
    p.numerics.integrator = Some(Integrator::Bdf);
    p
}

fn q_of(p: &SlmParams) -> f64 {
    match p.penetration {
        Penetration::Given(q) => q,
        Penetration::Correlation(_) => p.penetration_rate(),
    }
}

/// The screening length x_s in closed form: 2D x_s = F_V M_i/(w Q cos φ); 3D
/// x_s² = x_0² + F_V M_i/(π Q cos² φ).
fn x_s_closed(p: &SlmParams) -> f64 {
    let c = p.cos_phi();
    let q = q_of(p);
    match p.dimension {
        Dimension::Two => p.feed_rate * p.mixing_ratio / (p.width * q * c),
        Dimension::Three => {
            let x0 = p.inner_radius();
            (x0 * x0 + p.feed_rate * p.mixing_ratio / (PI * q * c * c)).sqrt()
        }
    }
}

/// Segregating sub-layer's bulk flow through a face at x in closed form (steady,
/// x ≤ x_s): F_rs(x) = [F_V − Q cos φ ∫_{x_0}^{x} a dx' / M_i]/(1 − ε_rs), with
/// ∫ a = w x (2D) or π cos φ (x² − x_0²) (3D).
fn flow_rs_closed(p: &SlmParams, x: f64) -> f64 {
    let c = p.cos_phi();
    let area = match p.dimension {
        Dimension::Two => p.width * x,
        Dimension::Three => {
            let x0 = p.inner_radius();
            PI * c * (x * x - x0 * x0)
        }
    };
    (p.feed_rate - q_of(p) * c * area / p.mixing_ratio) / (1.0 - p.voidage_segregating)
}

fn solve(p: &SlmParams, cells: usize) -> Solution {
    solve_with(p, cells, RTOL, ATOL).expect("solve")
}

/// The code's screening length from the face flows: the zero of the segregating flow,
/// extrapolated from the last two faces upstream whose cell still holds η_rs ≥ 0.2
/// (linearly in ∫a, i.e. in x (2D) or x² (3D), in which the flow is exactly linear).
fn x_s_code(s: &Solution) -> f64 {
    let f = s.last();
    let p = &s.model.params;
    let faces = &s.model.grid.faces;
    let ht = s.model.ht;
    let last = (0..f.x.len())
        .take_while(|&i| f.h_rs[i] >= 0.2 * ht)
        .last()
        .expect("segregating layer present at the inlet");
    assert!(
        last >= 1,
        "screening within the first two cells: refine the grid"
    );
    let z = |x: f64| match p.dimension {
        Dimension::Two => x,
        Dimension::Three => x * x,
    };
    let (za, zb) = (z(faces[last]), z(faces[last + 1]));
    let (fa, fb) = (f.flow_rs_face[last - 1], f.flow_rs_face[last]);
    let z0 = zb + fb * (zb - za) / (fa - fb);
    match p.dimension {
        Dimension::Two => z0,
        Dimension::Three => z0.sqrt(),
    }
}

// Physics: Eq. 78 (2D) in steady state: ∂(w h_rs v_r)/∂x = −w Q cos φ/(M_i(1 − ε_rs)),
// with the inlet flow F_V/(1 − ε_rs) (Eq. 72), so the segregating flow falls linearly
// and vanishes at x_s = F_V M_i/(w Q cos φ), whatever v_r, R or ε_r. Checked face by
// face and at the zero, for Table 6 and a variant that changes every factor (w, φ, Q,
// F_V, M_i): a missing cos φ would be 15 % (30°) / 56 % (50°) off.
#[test]
fn screening_length_2d_closed_form() {
    let mut variant = presets::table6();
    variant.width = 5.0 * CM;
    variant.repose_angle = 50.0;
    variant.penetration = Penetration::Given(0.15 * CM);
    variant.feed_rate = 30.0e-6;
    variant.mixing_ratio = 0.3;
    variant.voidage_segregating = 0.4;
    for scheme in [Scheme::Upwind, Scheme::Tvd] {
        for (label, base) in [("table6", presets::table6()), ("variant", variant.clone())] {
            // the zone x < x_s is steady once the separated sub-layer's front (speed
            // ≥ R v_in) has passed x_s: ≤ 4 s here; 8 s leaves margin
            let p = at(base, 8.0, scheme);
            check_screening(&format!("2D {label} {scheme:?}"), &p, 240);
        }
    }
}

// Physics: Eq. 85 (3D) in steady state: ∂(x h_rs v_r)/(x ∂x) = −Q cos φ/(M_i(1 − ε_rs))
// with flow area 2π x cos φ and the inlet flow F_V/(1 − ε_rs) at x_0 (Eq. 88), so the
// segregating flow falls as x² and vanishes at x_s² = x_0² + F_V M_i/(π Q cos² φ).
// Table 7 (3D) with its packing (P does not enter Eq. 85) and a variant at φ = 40°.
#[test]
fn screening_length_3d_closed_form() {
    let mut variant = presets::table7(Dimension::Three);
    variant.repose_angle = 40.0;
    variant.penetration = Penetration::Given(0.08 * CM);
    variant.feeder_opening = 2.0 * CM;
    for scheme in [Scheme::Upwind, Scheme::Tvd] {
        for (label, base) in [
            ("table7", presets::table7(Dimension::Three)),
            ("variant", variant.clone()),
        ] {
            // steady for x < x_s once the separated front (x dx/dt ≥ R v x) passed x_s:
            // ≤ 14 s for Table 7; 40 s leaves margin
            let p = at(base, 40.0, scheme);
            check_screening(&format!("3D {label} {scheme:?}"), &p, 240);
        }
    }
}

fn check_screening(label: &str, p: &SlmParams, cells: usize) {
    let s = solve(p, cells);
    let f = s.last();
    let xs = x_s_closed(p);
    let faces = &s.model.grid.faces;
    let f_in = p.feed_rate / (1.0 - p.voidage_segregating);
    // face by face, where σ(η_rs) is 1 within 1.25e-5
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    for i in 0..f.x.len() {
        if f.h_rs[i] < 0.2 * s.model.ht {
            break;
        }
        let e = (f.flow_rs_face[i] - flow_rs_closed(p, faces[i + 1])).abs() / f_in;
        worst = worst.max(e);
        checked += 1;
    }
    let xc = x_s_code(&s);
    let m = metrics(&s.model, f);
    println!(
        "{label}: x_s closed {:.5} cm, code (face flows) {:.5} cm, rel {:.2e}; worst face flow error {worst:.2e} of the inlet flow over {checked} faces; threshold metric {:.4} cm",
        xs / CM,
        xc / CM,
        (xc - xs).abs() / xs,
        m.screening_length_m.unwrap_or(f64::NAN) / CM
    );
    assert!(checked >= 5, "{label}: too few faces upstream of x_s");
    assert!(
        xs < 0.9 * p.heap_length,
        "{label}: x_s beyond the heap line"
    );
    // σ deficit 1.25e-5 on a source integrated over the zone, BDF rtol 1e-8: 1e-4
    assert!(
        worst < 1e-4,
        "{label}: face flow off the closed form by {worst:.2e}"
    );
    assert!(
        (xc - xs).abs() < 1e-4 * xs,
        "{label}: x_s {xc} vs closed form {xs}"
    );
    // The metric (h_rs < 0.01 h_t at cell centres) sits upstream of x_s by the
    // distance over which the last 1 % of h_t is screened, δ = 0.01 h_t v_r M_i
    // (1 − ε_rs)/(Q cos φ) (v_r at x_s), and is read at cell centres: within δ ± Δx.
    let dx = faces[1] - faces[0];
    let j = f.x.iter().position(|&x| x > xs).unwrap();
    let delta = 0.01 * s.model.ht * f.v_r[j] * p.mixing_ratio * (1.0 - p.voidage_segregating)
        / (q_of(p) * p.cos_phi());
    let metric = m
        .screening_length_m
        .expect("screening length on the heap line")
        + p.inner_radius();
    assert!(
        (metric + delta - xs).abs() < dx,
        "{label}: threshold metric {metric} + δ {delta} vs x_s {xs} (Δx {dx})"
    );
}

/// Beyond x_s, with P = 0, every fed fine flows in the separated sub-layer at R v_r and
/// every coarse one in the remained sub-layer at v_r (steady state): solids flows
/// a h_s (1 − ε_s) R v_r = F_V M_i and a h_r (1 − ε_r) v_r = F_V (1 − M_i), with
/// h_r + h_s = h_t (Eq. 51). Hence Eq. 83's plateau M* = M_i/(M_i + R(1 − M_i)) and
/// the velocity a v_r h_t = F_V [(1 − M_i)/(1 − ε_r) + M_i/(R(1 − ε_s))].
fn plateau(p: &SlmParams) -> f64 {
    let (m, r) = (p.mixing_ratio, p.velocity_ratio);
    m / (m + r * (1.0 - m))
}

fn a_v_closed(p: &SlmParams) -> f64 {
    let (m, r) = (p.mixing_ratio, p.velocity_ratio);
    p.feed_rate * ((1.0 - m) / (1.0 - p.voidage_remained) + m / (r * (1.0 - p.voidage_separated)))
        / p.layer_thickness
}

// Physics: the plateau M* (above) downstream of x_s once P = 0 and the fines' front
// has left the heap line; and the velocity there: 2D v_r = F_V[…]/(w h_t), 3D
// v_r x = F_V[…]/(2π cos φ h_t) — v·x constant in 3D (Eq. 88's statement, for v_r). At
// the faces these are exact discrete identities (the steady fluxes equal the feed), so
// the tolerance is the BDF's and the steady state's, 1e-5.
#[test]
fn plateau_and_velocity_beyond_the_screening_length() {
    let mut t6 = presets::table6();
    t6.packing_rate = 0.0;
    let mut t7 = presets::table7(Dimension::Three);
    t7.packing_rate = 0.0;
    let mut t7b = t7.clone();
    t7b.velocity_ratio = 0.3;
    t7b.voidage_remained = 0.5;
    for scheme in [Scheme::Upwind, Scheme::Tvd] {
        // fines' front at R v_r: 2D ≥ 0.034 m/s → off a 30 cm line by 9 s;
        // 3D x dx/dt = R v x ≥ 7.5e-4 m²/s → by 60 s
        for (label, p) in [
            ("2D table6 P=0", at(t6.clone(), 20.0, scheme)),
            ("3D table7 P=0", at(t7.clone(), 150.0, scheme)),
            (
                "3D table7 P=0 R=0.3 eps_r=0.5",
                at(t7b.clone(), 150.0, scheme),
            ),
        ] {
            let s = solve(&p, 160);
            let f = s.last();
            let xs = x_s_closed(&p);
            let mstar = plateau(&p);
            let faces = &s.model.grid.faces;
            let dx = faces[1] - faces[0];
            let av = a_v_closed(&p);
            let (mut worst_m, mut worst_v, mut n) = (0.0f64, 0.0f64, 0);
            for i in 0..f.x.len() {
                if faces[i] < xs + 3.0 * dx {
                    continue;
                }
                let m = f.mixing_ratio[i].expect("covered");
                worst_m = worst_m.max((m - mstar).abs() / mstar);
                let av_code = f.v_face[i] * s.model.grid.face_area[i + 1];
                worst_v = worst_v.max((av_code - av).abs() / av);
                n += 1;
            }
            let vx = match p.dimension {
                Dimension::Two => av / p.width,
                Dimension::Three => av / (2.0 * PI * p.cos_phi()),
            };
            println!(
                "{label} {scheme:?}: M* {mstar:.6} worst rel {worst_m:.2e}; {} {vx:.6e} worst rel {worst_v:.2e} ({n} cells)",
                if p.dimension == Dimension::Two {
                    "v_r"
                } else {
                    "v_r x"
                }
            );
            assert!(n >= 10);
            if scheme == Scheme::Tvd {
                // TVD has no steady state here: a self-sustained oscillation of period
                // x_s/(R v_r) (3.2 s on Table 6), in both integrators, 4e-5 on the
                // plateau at η_e = 1e-3 (docs/slm-analytic.md §5). Its amplitude is set
                // by the exhaustion switch: it scales as η_e², which is what is asserted
                // (see tvd_plateau_oscillation_scales_with_the_switch_thickness).
                continue;
            }
            assert!(
                worst_m < 1e-5,
                "{label} {scheme:?}: plateau off by {worst_m:e}"
            );
            assert!(
                worst_v < 1e-5,
                "{label} {scheme:?}: velocity off by {worst_v:e}"
            );
        }
    }
}

/// Largest relative deviation from the plateau M* over the cells past x_s + 3Δx, at any
/// of 40 outputs over 20.1–24 s (more than one period) of a TVD run of Table 6 with P = 0.
fn tvd_plateau_deviation(exhaustion: f64) -> f64 {
    let mut p = presets::table6();
    p.packing_rate = 0.0;
    let mut p = at(p, 24.0, Scheme::Tvd);
    p.numerics.exhaustion_thickness = exhaustion;
    p.numerics.output_times = (0..40).map(|k| 20.1 + 0.1 * k as f64).collect();
    let s = solve(&p, 160);
    let (xs, mstar) = (x_s_closed(&p), plateau(&p));
    let faces = &s.model.grid.faces;
    let dx = faces[1] - faces[0];
    let mut worst = 0.0f64;
    for f in &s.snapshots {
        for i in 0..f.x.len() {
            if faces[i] >= xs + 3.0 * dx {
                let m = f.mixing_ratio[i].expect("covered");
                worst = worst.max((m - mstar).abs() / mstar);
            }
        }
    }
    worst
}

// Numerics: the TVD plateau is off by up to 4e-5 because TVD never settles there. The
// profile oscillates with the period x_s/(R v_r) of the separated layer's transit over
// the screening length, in the BDF and in the SSP integrator alike. The oscillation
// starts where the segregating layer is exhausted, and its amplitude follows the
// exhaustion switch σ(η) = η/√(η² + η_e²), whose deficit is η_e²/(2η²). It is not the
// reconstruction's own η_e² regularisation: setting that to 1e-12 or 1e-3 left the
// amplitude at 3.78e-5. So a tenth of η_e must cut the deviation by about 100 (measured
// 90 over 20–40 s: 3.8e-5 → 4.2e-7; this test's window gives 109: 4.35e-5 → 3.99e-7),
// where a deviation from an unsettled transient or from the grid would not move. Asserted: at least 30× smaller, and below the 1e-5 of the upwind
// plateau test.
#[test]
fn tvd_plateau_oscillation_scales_with_the_switch_thickness() {
    let (coarse, fine) = (tvd_plateau_deviation(1e-3), tvd_plateau_deviation(1e-4));
    println!("TVD plateau deviation over t = 20.1-24 s: eta_e 1e-3 {coarse:.3e}, 1e-4 {fine:.3e}");
    assert!(
        coarse > 1e-5,
        "the oscillation at eta_e = 1e-3 is gone: {coarse:e}"
    );
    assert!(fine < coarse / 30.0, "{fine:e} vs {coarse:e}");
    assert!(fine < 1e-5);
}

// Physics: Eq. 88. With equal voidages the source of the velocity equation (Eq. 89,
// S = Q cos φ/M_i [(1 − M_i)/(1 − ε) − 1/(1 − ε)] + Q cos φ/(1 − ε)) is zero, so the
// bulk flow G = 2π x cos φ h_t v_av is the feed F_V/(1 − ε) at every x and time:
// v_av x = F_V/(2π h_t (1 − ε) cos φ). With R = 1 as well, v_r = v_av: v_r x is that
// constant everywhere the flow has arrived (exact in the scheme: G is constant
// face by face).
#[test]
fn eq88_velocity_times_radius_is_constant_in_3d() {
    let mut p = presets::table7(Dimension::Three);
    for e in [
        &mut p.voidage_remained,
        &mut p.voidage_segregating,
        &mut p.voidage_separated,
        &mut p.voidage_packed,
    ] {
        *e = 0.4;
    }
    p.velocity_ratio = 1.0;
    p.packing_rate = 0.0; // S = −P cos φ/(1 − ε) otherwise
    for scheme in [Scheme::Upwind, Scheme::Tvd] {
        let q = at(p.clone(), 10.0, scheme);
        let s = solve(&q, 160);
        let f = s.last();
        let c = q.feed_rate / (2.0 * PI * q.layer_thickness * 0.6 * q.cos_phi());
        let faces = &s.model.grid.faces;
        let mut worst: f64 = 0.0;
        let mut n = 0;
        for i in 0..f.x.len() {
            if f.h_r[i] + f.h_rs[i] + f.h_s[i] < 0.999 * s.model.ht {
                break;
            }
            worst = worst.max((f.v_face[i] * faces[i + 1] - c).abs() / c);
            n += 1;
        }
        println!("{scheme:?}: v_r x = {c:.6e} m²/s, worst rel {worst:.2e} over {n} faces");
        assert!(n >= 20);
        assert!(worst < 1e-6, "{scheme:?}: v x not constant: {worst:e}");
    }
}
