//! The SSP integrator of the TVD scheme (`numerics.integrator = "ssp"`,
//! `heapseg::slm::explicit`): the same spatial solution as the BDF, exact conservation
//! with no negative thickness, second order in time, a local source step against the
//! closed-form solution of the screening equation, and its parameter errors.

use heapseg::slm::model::Model;
use heapseg::slm::params::{Dimension, Integrator, Scheme, SlmParams};
use heapseg::slm::{self, Solution, presets, solve_with};

fn tvd(mut p: SlmParams, t: f64, integrator: Integrator) -> SlmParams {
    p.numerics.end_time = t;
    p.numerics.output_times = vec![t];
    p.numerics.scheme = Scheme::Tvd;
    p.numerics.integrator = Some(integrator);
    p
}

/// Relative L1 distance of two fines profiles on the same grid.
fn distance(a: &Solution, b: &Solution) -> f64 {
    let (fa, fb) = (&a.last().fines, &b.last().fines);
    let num: f64 = fa.iter().zip(fb).map(|(x, y)| (x - y).abs()).sum();
    let den: f64 = fb.iter().map(|y| y.abs()).sum();
    num / den
}

// Numerics: the integrator is the only difference, so on the same grid the SSP
// solution must converge to the BDF's (tightly tolerated) as its step shrinks, and at
// the default Courant number differ from it by far less than the spatial error
// (2.6e-3 on Table 6 at 120 cells against a 4x refined grid). Measured on Table 6:
// 4.6e-4 at cfl 0.4, 8.3e-5 at 0.1, 1.0e-5 at 0.025.
#[test]
fn ssp_converges_to_the_bdf_solution_of_the_same_grid() {
    for (label, p0, t) in [
        ("2D table6", presets::table6(), 2.0),
        ("3D table7", presets::table7(Dimension::Three), 3.0),
    ] {
        let bdf = solve_with(&tvd(p0.clone(), t, Integrator::Bdf), 120, 1e-7, 1e-13).unwrap();
        let at = |cfl: f64| {
            let mut p = tvd(p0.clone(), t, Integrator::Ssp);
            p.numerics.cfl = cfl;
            let s = solve_with(&p, 120, 0.0, 0.0).unwrap();
            (distance(&s, &bdf), s)
        };
        let (d4, ssp) = at(0.4);
        let (d1, _) = at(0.1);
        println!(
            "{label}: |ssp - bdf| = {d4:.2e} at cfl 0.4, {d1:.2e} at 0.1; ssp {} steps {:.1} ms, bdf {} steps {:.1} ms",
            ssp.stats.steps,
            ssp.stats.wall_time_s * 1e3,
            bdf.stats.steps,
            bdf.stats.wall_time_s * 1e3
        );
        assert!(d4 < 1e-3, "{label}: SSP and BDF differ by {d4:e}");
        assert!(
            d1 < d4 / 3.0,
            "{label}: {d1:e} at cfl 0.1 against {d4:e} at 0.4"
        );
    }
}

// Physics: the fluxes are in flux form and the local steps move exactly what one
// sub-layer loses into the others, so fines and coarse are conserved to round-off
// (the BDF only to its Newton tolerance), with packing (Table 7) and outflow; and no
// thickness goes below 0 beyond round-off (the BDF undershot by up to 1.6e-5 h_t on
// Table 6 at atol = 1e-2 rtol).
#[test]
fn ssp_conserves_to_round_off_and_never_goes_negative() {
    for (label, p) in [
        ("2D table4", tvd(presets::table4(), 12.0, Integrator::Ssp)),
        (
            "3D table7",
            tvd(presets::table7(Dimension::Three), 40.0, Integrator::Ssp),
        ),
        ("2D table6", tvd(presets::table6(), 4.0, Integrator::Ssp)),
    ] {
        let s = solve_with(&p, 80, 0.0, 0.0).unwrap();
        let b = slm::balance(&s.model, s.last());
        let f = s.last();
        let min = f
            .h_r
            .iter()
            .chain(&f.h_rs)
            .chain(&f.h_s)
            .chain(&f.h_sp)
            .fold(f64::INFINITY, |m, &v| m.min(v));
        println!(
            "{label}: fines err {:.2e} coarse err {:.2e}, fines out {:.3e}, min thickness {min:e}",
            b.fines_relative_error, b.coarse_relative_error, b.fines_out
        );
        assert!(b.fines_relative_error.abs() < 1e-12);
        assert!(b.coarse_relative_error.abs() < 1e-12);
        assert!(
            min >= -1e-15 * p.layer_thickness,
            "{label}: thickness {min:e}"
        );
    }
}

// Numerics: the time error falls faster than first order. Strang splitting of SSP-RK3
// is second order for smooth solutions; the limiter's kinks and the exhaustion front
// lower it (measured: an order of 1.2-1.6 on Table 6), so the test asks for more than
// first order's factor 2 per halving of the Courant number: 2.4 (order 1.26). At a
// fixed grid the difference to a run at a 16x smaller step is measured.
#[test]
fn ssp_time_error_falls_faster_than_first_order() {
    let run = |cfl: f64| {
        let mut p = tvd(presets::table7(Dimension::Two), 2.0, Integrator::Ssp);
        p.numerics.cfl = cfl;
        solve_with(&p, 60, 0.0, 0.0).unwrap()
    };
    let fine = run(0.4 / 16.0);
    let e1 = distance(&run(0.4), &fine);
    let e2 = distance(&run(0.2), &fine);
    println!(
        "time error at cfl 0.4: {e1:.3e}, at 0.2: {e2:.3e}, ratio {:.2}",
        e1 / e2
    );
    assert!(
        e1 / e2 > 2.4,
        "ratio {} (first order: 2, second: 4)",
        e1 / e2
    );
}

// Analytic: one local source step against the closed form of the screening equation
// dη/dt = −k σ(η), σ = η/√(η² + η_e²), whose solution obeys Φ(η(t)) = Φ(η0) − k t
// with Φ(η) = s + η_e ln(η/(η_e + s)), s = √(η² + η_e²). The step's error is O(h³)
// (second order): halving h divides it by about 8. The remained layer gains
// k_r/k_rs of what the segregating one loses, exactly.
#[test]
fn local_screening_step_matches_the_closed_form() {
    let p = presets::table6();
    let e = p.numerics.exhaustion_thickness;
    let k = p.penetration_rate() * p.cos_phi()
        / (p.mixing_ratio * (1.0 - p.voidage_segregating) * p.layer_thickness);
    let k_r = p.penetration_rate() * p.cos_phi() * (1.0 - p.mixing_ratio)
        / (p.mixing_ratio * (1.0 - p.voidage_remained) * p.layer_thickness);
    let phi = |eta: f64| {
        let s = (eta * eta + e * e).sqrt();
        s + e * (eta / (e + s)).ln()
    };
    let exact = |eta0: f64, t: f64| {
        let target = phi(eta0) - k * t;
        let (mut lo, mut hi) = (1e-300f64, eta0);
        for _ in 0..2000 {
            let mid = (lo * hi).sqrt();
            if phi(mid) > target {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        (lo * hi).sqrt()
    };
    let model = Model::new(&p, 10);
    let step = |eta0: f64, h: f64| {
        let mut y = vec![0.0; model.n_unknowns()];
        y[1] = eta0;
        model.local_sources(&mut y, h);
        (y[0], y[1])
    };
    // from the bulk (η ≫ η_e) through exhaustion (η ~ η_e) to η ≪ η_e
    for (eta0, h) in [(0.5, 0.1), (0.003, 2e-4), (1e-5, 5e-5)] {
        let (gain, e1) = step(eta0, h);
        let (_, e2) = step(eta0, h / 2.0);
        let (err1, err2) = (
            (e1 - exact(eta0, h)).abs(),
            (e2 - exact(eta0, h / 2.0)).abs(),
        );
        println!(
            "eta0 {eta0:e}, h {h:e}: error {err1:.3e}, at h/2 {err2:.3e}, ratio {:.2}",
            err1 / err2
        );
        assert!(e1 > 0.0 && e1 < eta0);
        assert!(err1 / err2 > 6.0, "ratio {} (O(h^3): 8)", err1 / err2);
        assert!(
            (gain - k_r / k * (eta0 - e1)).abs() <= 1e-12 * eta0,
            "remained gain {gain:e}"
        );
    }
    // a step far beyond the rate (k h = 1e4) empties the layer without crossing 0
    let (_, e_big) = step(0.5, 1e4 / k);
    assert!((0.0..1e-6).contains(&e_big), "{e_big:e}");
}

// Robustness: the integrator and the Courant number are named in their errors.
#[test]
fn ssp_keys_are_validated() {
    let base = "dimension = 2\nmixing_ratio = 0.2\nfeed_rate = 4.2e-5\nlayer_thickness = 5e-3\nheap_length = 0.3\nwidth = 0.1\nrepose_angle = 30.0\npenetration_rate = 1e-3\nvelocity_ratio = 0.2\npacking_rate = 0.0\nvoidage_remained = 0.5\nvoidage_segregating = 0.5\nvoidage_separated = 0.5\n[numerics]\nscheme = \"tvd\"\n";
    let ok = SlmParams::from_toml_str(
        &format!("{base}integrator = \"ssp\"\ncfl = 0.5\n"),
        "p.toml",
    )
    .unwrap();
    assert_eq!(ok.numerics.integrator(), Integrator::Ssp);
    let default = SlmParams::from_toml_str(base, "p.toml").unwrap();
    assert_eq!(default.numerics.integrator(), Integrator::Ssp);
    for (extra, needle) in [
        (
            "integrator = \"rk4\"\n",
            "numerics.integrator = \"rk4\": must be one of \"bdf\", \"ssp\"",
        ),
        ("cfl = 0.7\n", "numerics.cfl = 0.7: must be in (0, 0.5]"),
        ("cfl = 0.0\n", "numerics.cfl = 0: must be in (0, 0.5]"),
    ] {
        let e = SlmParams::from_toml_str(&format!("{base}{extra}"), "p.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle) && e.contains("p.toml"), "{e}");
    }
}

// Numerics: a split step's fixed point is not exactly the semi-discrete steady state
// (S(h/2) A(h) S(h/2) y = y does not imply L(y) + S(y) = 0): the SSP integrator's
// steady segregating flow is off the BDF's on the same grid by an O(h²) splitting
// error. Measured on the 3D screening zone of tests/slm_analytic.rs (Table 7 at
// φ = 40°, 40 s): it shrinks at least 8-fold when the Courant number is quartered,
// and at the default it stays far below the spatial error.
#[test]
fn ssp_steady_state_splitting_error_is_second_order() {
    let mut p = presets::table7(Dimension::Three);
    p.repose_angle = 40.0;
    p.penetration = heapseg::slm::params::Penetration::Given(0.08e-2);
    p.feeder_opening = 2e-2;
    let bdf = solve_with(&tvd(p.clone(), 40.0, Integrator::Bdf), 240, 1e-8, 1e-12).unwrap();
    let f_in = 1.0 / bdf.model.gin;
    let off = |cfl: f64| {
        let mut q = tvd(p.clone(), 40.0, Integrator::Ssp);
        q.numerics.cfl = cfl;
        let s = solve_with(&q, 240, 0.0, 0.0).unwrap();
        let (a, b) = (s.last(), bdf.last());
        (0..a.x.len())
            .take_while(|&i| b.h_rs[i] >= 0.2 * bdf.model.ht)
            .map(|i| (a.flow_rs_face[i] - b.flow_rs_face[i]).abs() * f_in)
            .fold(0.0, f64::max)
    };
    let (e4, e1) = (off(0.4), off(0.1));
    println!(
        "steady segregating flow, SSP - BDF: {e4:.2e} of the inlet flow at cfl 0.4, {e1:.2e} at 0.1 (ratio {:.1})",
        e4 / e1
    );
    assert!(e4 / e1 > 8.0, "ratio {} (second order: 16)", e4 / e1);
    assert!(e4 < 1e-3, "{e4:e} of the inlet flow");
}
