//! The SSP integrator of the semi-discrete model (`numerics.integrator = "ssp"`, the
//! default of the TVD scheme): Strang splitting of the local sources and the fluxes,
//!
//!   y(t + h) = S(h/2) ∘ A(h) ∘ S(h/2) y(t),
//!
//! with S the local sources of every cell, solved by L-stable, positivity-preserving
//! second-order steps ([`Model::local_sources`]: screening by an exponential midpoint
//! rule, packing by the same rule with its inflow), and A the fluxes
//! by the three-stage, third-order strong-stability-preserving Runge–Kutta scheme of
//! Shu and Osher (1988),
//!
//! ```text
//! y1 = y + h L(y),   y2 = ¾ y + ¼ (y1 + h L(y1)),   y3 = ⅓ y + ⅔ (y2 + h L(y2)),
//! ```
//!
//! L the transport operator ([`Model::transport`]) with the face flows from their
//! constraint at every stage ([`Model::solve_face_flows`]: the velocity equation,
//! Eq. 60/89, is explicit in the thicknesses, so the index-1 DAE is an ODE once it is
//! solved). The step is h = `cfl` / λ_max, λ_max the largest Courant number per unit
//! time (the fastest sub-layer's speed over its cell's length), cut to land on every
//! output time. A van Leer face value is at most twice its cell's value, so forward
//! Euler keeps every thickness ≥ 0 and the fronts free of new extrema for a Courant
//! number up to ½; SSP-RK3, a convex combination of forward-Euler steps, keeps the
//! same limit, hence `cfl` ∈ (0, ½].
//!
//! **Why (issue 14).** The TVD scheme keeps fronts monotone only under a time
//! integrator that preserves that property: forward Euler within its Courant limit and
//! the SSP methods built from it. diffsol's BDF of order 2–5 is not one: it undershot
//! ahead of the TVD fronts (−2.6e-6 to −1.6e-5 h_t at atol = 1e-2 rtol on Table 6), so
//! it had to run at atol = 1e-6 rtol, and its error control resolved every cell's
//! passage of the sharp front, with the limiter's kinks failing Newton: 2210 steps and
//! 1.0 s on 240 cells against 412 steps and 51 ms for upwind. Explicit steps at the
//! Courant limit cost one transport evaluation per stage, and the sources' stiffness
//! (k/η_e near exhaustion) is taken by the implicit local step, which needs no
//! Jacobian of the whole line. Fines and coarse are conserved exactly (flux form, and
//! local steps that move exactly what one layer loses into the others) and every
//! thickness stays ≥ 0 up to round-off (−1e-89 h_t seen) — there is no undershoot to
//! guard against.
//!
//! Accuracy: second order in time for smooth solutions (Strang splitting of a
//! third-order scheme and second-order local steps); with the limiter's kinks and the
//! exhaustion front the measured order is lower (Table 6, 120 cells: the distance to
//! the BDF solution of the same grid is 4.6e-4 at `cfl` 0.4, 8.3e-5 at 0.1, 1.0e-5 at
//! 0.025), always well below the spatial error (2.6e-3 there). Measured in
//! `heapseg slm bench` against the BDF on a 4× refined grid. A split step's fixed
//! point is not exactly the semi-discrete steady state, so a steady state carries an
//! O(h²) splitting error: 1.7e-4 of the inlet flow in the segregating flow of a 3D
//! screening zone at `cfl` 0.4, 1.1e-5 at 0.1 (`tests/slm_ssp.rs`); the closed-form
//! steady states of `tests/slm_analytic.rs` are therefore checked on the BDF.
//! `rtol`/`atol` are not used by this integrator.

use super::params::SlmParams;
use super::solver::{Solution, SolverStats, check_state};
use crate::error::{Error, Result};
use std::time::Instant;

/// Largest number of steps before the solve is refused (a Courant step that small
/// means a parameter far outside the model's range).
const MAX_STEPS: usize = 5_000_000;

/// Solve `params` on `cells` cells with the SSP integrator.
pub fn integrate(params: &SlmParams, cells: usize) -> Result<Solution> {
    let (times, model) = super::solver::prepare(params, cells)?;
    let cfl = params.numerics.cfl;
    let n = model.n_unknowns();
    let start = Instant::now();
    let mut y = vec![0.0; n];
    model.initial_state(&mut y);
    let (mut l, mut y1, mut y2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut stats = SolverStats {
        unknowns: n,
        ..SolverStats::default()
    };
    let mut t = 0.0;
    let mut snapshots = Vec::with_capacity(times.len());
    for &t_out in &times {
        while t < t_out {
            let rate = model.courant_rate(&y);
            let h_cfl = if rate > 0.0 { cfl / rate } else { t_out - t };
            let (h, last) = if t + h_cfl >= t_out * (1.0 - 1e-12) {
                (t_out - t, true)
            } else {
                (h_cfl, false)
            };
            // S(h/2)
            model.local_sources(&mut y, 0.5 * h);
            // A(h): SSP-RK3 (the face flows come from each stage's thicknesses)
            model.transport(&y, &mut l);
            for k in 0..n {
                y1[k] = y[k] + h * l[k];
            }
            model.transport(&y1, &mut l);
            for k in 0..n {
                y2[k] = 0.75 * y[k] + 0.25 * (y1[k] + h * l[k]);
            }
            model.transport(&y2, &mut l);
            for k in 0..n {
                y[k] = y[k] / 3.0 + 2.0 / 3.0 * (y2[k] + h * l[k]);
            }
            stats.rhs_evaluations += 3;
            // S(h/2)
            model.local_sources(&mut y, 0.5 * h);
            stats.steps += 1;
            t = if last { t_out } else { t + h };
            if let Some(i) = y.iter().position(|v| !v.is_finite()) {
                return Err(Error::Run(format!(
                    "SLM solver (ssp) produced a non-finite value (unknown {i}) at t = {t:.6} s ({cells} cells)"
                )));
            }
            if stats.steps > MAX_STEPS {
                return Err(Error::Run(format!(
                    "SLM solver (ssp): more than {MAX_STEPS} steps before t = {t_out} s (Courant step {h:.3e} s on {cells} cells); use fewer cells or the bdf integrator"
                )));
            }
        }
        model.solve_face_flows(&mut y);
        // the SSP steps keep every thickness ≥ 0 up to round-off: below −1e-12 h_t is
        // a bug or a Courant number above the limit, refused rather than written
        check_state(&model, &y, t_out, 1e-12, "lower numerics.cfl")?;
        snapshots.push(model.fields(t_out, &y));
    }
    stats.wall_time_s = start.elapsed().as_secs_f64();
    Ok(Solution {
        model,
        snapshots,
        stats,
    })
}
