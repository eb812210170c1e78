//! The second-order TVD scheme (MUSCL with the van Leer limiter): its Jacobian, its
//! linear solver, conservation, monotone fronts without new extrema, and its order.

use heapseg::slm::model::{Model, van_leer, van_leer_derivative};
use heapseg::slm::params::{Dimension, Integrator, Scheme, SlmParams};
use heapseg::slm::{self, LinearSolverKind, Solution, presets, solve_with};

fn tvd(mut p: SlmParams, t: f64) -> SlmParams {
    p.numerics.end_time = t;
    p.numerics.output_times = vec![t];
    p.numerics.scheme = Scheme::Tvd;
    p
}

// Numerics: the analytic Jacobian-vector product of the TVD right-hand side (limiter
// derivative included) equals a central finite difference, and the declared sparsity
// pattern covers every non-zero.
#[test]
fn tvd_jacobian_matches_finite_differences_and_pattern() {
    for d in [Dimension::Two, Dimension::Three] {
        let p = tvd(presets::table7(d), 1.0);
        let m = Model::new(&p, 12);
        let n = m.n_unknowns();
        let y: Vec<f64> = (0..n)
            .map(|i| match i % 5 {
                _ if i >= m.outflow_index() => 0.3,
                0 => 0.2 + 0.05 * (i as f64).sin(),
                1 => 0.3 * (1.0 + (0.37 * i as f64).cos()),
                2 => 0.3 + 0.1 * (i as f64 * 0.7).sin(),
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
            let h = 1e-7;
            let mut yh = y.clone();
            yh[j] += h;
            m.rhs(&yh, &mut f1);
            yh[j] -= 2.0 * h;
            m.rhs(&yh, &mut f0);
            for i in 0..n {
                let fd = (f1[i] - f0[i]) / (2.0 * h);
                let scale = 1.0 + jv[i].abs().max(fd.abs());
                assert!(
                    (fd - jv[i]).abs() < 1e-5 * scale,
                    "{d:?}: J[{i},{j}] analytic {} vs finite difference {fd}",
                    jv[i]
                );
                if jv[i] != 0.0 || fd.abs() > 1e-12 {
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

// Numerics: van Leer's slope is the harmonic mean of same-signed differences, 0 at an
// extremum, bounded by 2 min(|a|, |b|) (the TVD bound), and its derivative is exact.
#[test]
fn van_leer_limiter_properties() {
    for &(a, b) in &[
        (1.0, 1.0),
        (1.0, 3.0),
        (-2.0, -0.5),
        (1.0, -1.0),
        (0.0, 2.0),
        (1e-9, 5.0),
    ] {
        let s = van_leer(a, b);
        if a * b <= 0.0 {
            assert_eq!(s, 0.0);
        } else {
            assert!((s - 2.0 * a * b / (a + b)).abs() < 1e-15);
            assert!(s.abs() <= 2.0 * f64::min(a.abs(), b.abs()) + 1e-15);
            assert!(s.signum() == a.signum());
            let (da, db) = van_leer_derivative(a, b);
            let h = 1e-7 * a.abs().max(1e-6);
            let fa = (van_leer(a + h, b) - van_leer(a - h, b)) / (2.0 * h);
            let k = 1e-7 * b.abs().max(1e-6);
            let fb = (van_leer(a, b + k) - van_leer(a, b - k)) / (2.0 * k);
            assert!((da - fa).abs() < 1e-5 && (db - fb).abs() < 1e-5);
        }
    }
}

// Numerics: the banded LU (TVD default) and faer's general sparse LU solve the same
// Newton systems: both runs agree to the integration tolerance.
#[test]
fn tvd_banded_solver_agrees_with_faer_sparse_lu() {
    for d in [Dimension::Two, Dimension::Three] {
        let p = tvd(presets::table7(d), 3.0);
        let a = slm::solve_with_solver(&p, 80, 1e-7, 1e-9, LinearSolverKind::Banded).unwrap();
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

// Numerics: the banded LU also solves the upwind scheme's systems (it reads the
// bandwidth from the matrix), agreeing with the block-bidiagonal LU.
#[test]
fn banded_solver_agrees_with_block_solver_on_upwind() {
    let mut p = presets::table6();
    p.numerics.end_time = 2.0;
    p.numerics.output_times = vec![2.0];
    let a = slm::solve_with_solver(&p, 80, 1e-7, 1e-9, LinearSolverKind::Banded).unwrap();
    let b = slm::solve_with_solver(&p, 80, 1e-7, 1e-9, LinearSolverKind::BlockBidiagonal).unwrap();
    let worst = a
        .last()
        .fines
        .iter()
        .zip(&b.last().fines)
        .map(|(x, y)| (x - y).abs() / a.model.ht)
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "solvers differ by {worst:e}");
}

// Numerics/TVD: the coarse front of Table 6 (pure remained sub-layer, moving at v_r)
// stays monotone — h_r + h_rs + h_s falls from h_t to 0 without a wiggle — and no
// sub-layer leaves the range of its inlet and initial values [0, h_t] (no new extrema),
// beyond the BDF's undershoot guard of 1e-6 h_t; with both integrators (the SSP one,
// TVD's default, and the BDF).
#[test]
fn tvd_front_is_monotone_without_new_extrema() {
    for integrator in [Integrator::Ssp, Integrator::Bdf] {
        let mut p = tvd(presets::table6(), 1.5);
        p.numerics.integrator = Some(integrator);
        let s = solve_with(&p, 160, 1e-3, 1e-9).unwrap();
        let f = s.last();
        let ht = s.model.ht;
        let tot: Vec<f64> = (0..f.x.len())
            .map(|i| (f.h_r[i] + f.h_rs[i] + f.h_s[i]) / ht)
            .collect();
        let front = tot
            .iter()
            .position(|&t| t < 0.5)
            .expect("front on the line");
        for i in front.saturating_sub(15)..(front + 15).min(tot.len() - 1) {
            assert!(
                tot[i + 1] <= tot[i] + 1e-6,
                "{integrator:?}: front not monotone at cell {i}: {} then {}",
                tot[i],
                tot[i + 1]
            );
        }
        for v in f.h_r.iter().chain(&f.h_rs).chain(&f.h_s) {
            let e = v / ht;
            assert!(
                (-1e-6..=1.0 + 1e-6).contains(&e),
                "{integrator:?}: thickness {e} h_t out of [0, 1]"
            );
        }
        let sharp = tot.iter().filter(|&&t| t > 0.01 && t < 0.99).count();
        println!(
            "{integrator:?}: front at cell {front}, {sharp} cells between 1 % and 99 % of h_t"
        );
    }
}

// Physics: conservation holds for the TVD fluxes as for upwind (the scheme is in flux
// form): fines and coarse fed = on the heap + out, with packing and outflow (3D).
#[test]
fn tvd_conserves_fines_and_coarse() {
    for (label, p) in [
        ("2D table4", tvd(presets::table4(), 12.0)),
        ("3D table7", tvd(presets::table7(Dimension::Three), 40.0)),
    ] {
        let s: Solution = solve_with(&p, 80, 1e-5, 1e-10).unwrap();
        let b = slm::balance(&s.model, s.last());
        println!(
            "{label}: fines err {:.2e} coarse err {:.2e}, out {:.3e}",
            b.fines_relative_error, b.coarse_relative_error, b.fines_out
        );
        assert!(b.fines_relative_error.abs() < 1e-6);
        assert!(b.coarse_relative_error.abs() < 1e-6);
    }
}
