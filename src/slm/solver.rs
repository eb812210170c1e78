//! Time integration of the method-of-lines DAE with diffsol's BDF (variable order 1–5,
//! variable step, error control with `rtol`/`atol` of the parameter file, modified
//! Newton), and the solver statistics.
//!
//! The Newton systems are solved by [`super::linear::BlockBidiagonalLu`] (exact for the
//! upwind scheme's block structure); faer's general sparse LU through diffsol is the
//! alternative ([`LinearSolverKind::FaerSparseLu`]), and a test checks both agree.
//! The Jacobian's sparsity is analytic ([`super::equations`]); its values come from
//! our exact Jacobian-vector product by graph colouring.
//!
//! After each output time the state is checked: a non-finite value or a thickness
//! below −10⁻⁶ h_t is an [`Error::Run`] rather than an output.

use super::equations::SlmEquations;
use super::linear::{BandedLu, BlockBidiagonalLu};
use super::model::{Fields, Model};
use super::params::{Integrator, Scheme, SlmParams};
use crate::error::{Error, Result};
use diffsol::{
    FaerSparseLU, FaerSparseMat, LinearSolver, OdeBuilder, OdeSolverMethod, OdeSolverStopReason,
    Vector,
};
use serde::Serialize;
use std::time::Instant;

/// Counters of one solve.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SolverStats {
    /// Accepted BDF steps.
    pub steps: usize,
    /// Right-hand side evaluations (including the Newton iterations).
    pub rhs_evaluations: usize,
    /// Jacobian matrix evaluations (each by coloured Jacobian-vector products).
    pub jacobian_evaluations: usize,
    /// Jacobian-vector products used for those evaluations.
    pub jacobian_vector_products: usize,
    /// LU factorisations of the Newton matrix.
    pub lu_factorisations: usize,
    /// Newton iterations.
    pub newton_iterations: usize,
    /// Rejected steps (error test failures).
    pub error_test_failures: usize,
    /// Newton convergence failures.
    pub newton_failures: usize,
    /// Unknowns of the DAE.
    pub unknowns: usize,
    /// Wall time of the solve, s.
    pub wall_time_s: f64,
}

/// Result of a solve: the fields at every output time, and statistics.
#[derive(Debug, Clone)]
pub struct Solution {
    pub model: Model,
    /// One entry per output time (ascending; the last is the end time).
    pub snapshots: Vec<Fields>,
    pub stats: SolverStats,
}

impl Solution {
    /// Fields at the end time.
    pub fn last(&self) -> &Fields {
        self.snapshots.last().expect("at least one output time")
    }
}

fn run_err(e: impl std::fmt::Display) -> Error {
    Error::Run(format!("SLM solver: {e}"))
}

/// Solve `params` on its own grid and tolerances, reporting the output times
/// (plus the end time if it is not among them).
pub fn solve(params: &SlmParams) -> Result<Solution> {
    solve_with(
        params,
        params.numerics.cells,
        params.numerics.rtol,
        params.numerics.atol,
    )
}

/// Linear solver inside the BDF's Newton iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum LinearSolverKind {
    /// [`super::linear::BlockBidiagonalLu`]: exact for the upwind scheme, O(n).
    BlockBidiagonal,
    /// faer's general sparse LU (diffsol's `FaerSparseLU`), for cross-checks.
    FaerSparseLu,
    /// [`super::linear::BandedLu`]: banded LU with partial pivoting, O(n); the
    /// default for the TVD scheme (whose stencil is not block bidiagonal).
    Banded,
}

impl LinearSolverKind {
    /// The default linear solver of a flux scheme.
    pub fn for_scheme(scheme: Scheme) -> Self {
        match scheme {
            Scheme::Upwind => LinearSolverKind::BlockBidiagonal,
            Scheme::Tvd => LinearSolverKind::Banded,
        }
    }
}

/// Solve with an explicit grid size and tolerances (the scheme is
/// `params.numerics.scheme`, the integrator `params.numerics.integrator()`: the BDF
/// with the scheme's default linear solver, or [`super::explicit`], which takes no
/// tolerances).
pub fn solve_with(params: &SlmParams, cells: usize, rtol: f64, atol: f64) -> Result<Solution> {
    if params.numerics.integrator() == Integrator::Ssp {
        return super::explicit::integrate(params, cells);
    }
    let kind = LinearSolverKind::for_scheme(params.numerics.scheme);
    solve_with_solver(params, cells, rtol, atol, kind)
}

/// Solve with an explicit grid size, tolerances and linear solver: always the BDF,
/// whatever `numerics.integrator` says.
pub fn solve_with_solver(
    params: &SlmParams,
    cells: usize,
    rtol: f64,
    atol: f64,
    linear: LinearSolverKind,
) -> Result<Solution> {
    match linear {
        LinearSolverKind::BlockBidiagonal => {
            integrate::<BlockBidiagonalLu>(params, cells, rtol, atol)
        }
        LinearSolverKind::FaerSparseLu => integrate::<FaerSparseLU<f64>>(params, cells, rtol, atol),
        LinearSolverKind::Banded => integrate::<BandedLu>(params, cells, rtol, atol),
    }
}

/// The output times of a solve (the end time added if it is not among them) and its
/// model on `cells` cells, refusing a penetration rate that is not a finite number ≥ 0.
pub(super) fn prepare(params: &SlmParams, cells: usize) -> Result<(Vec<f64>, Model)> {
    let mut times = params.numerics.output_times.clone();
    let end = params.numerics.end_time;
    if times.last().is_none_or(|&t| t < end) {
        times.push(end);
    }
    let model = Model::new(params, cells);
    if !model.q.is_finite() || model.q < 0.0 {
        return Err(Error::Input(format!(
            "penetration rate Q = {} m/s from Eq. 76 is not a finite non-negative number",
            model.q
        )));
    }
    Ok((times, model))
}

fn integrate<LS: LinearSolver<FaerSparseMat<f64>>>(
    params: &SlmParams,
    cells: usize,
    rtol: f64,
    atol: f64,
) -> Result<Solution> {
    let (times, model) = prepare(params, cells)?;
    let end = params.numerics.end_time;
    let n = model.n_unknowns();
    let start = Instant::now();
    let eqn = SlmEquations::new(&model).map_err(run_err)?;
    let mut problem = OdeBuilder::<FaerSparseMat<f64>>::new()
        .rtol(rtol)
        .atol([atol])
        .h0(1e-4 * end.min(1.0))
        .build_from_eqn(eqn)
        .map_err(run_err)?;
    problem.ode_options.max_number_timesteps = 500_000;
    let mut snapshots = Vec::with_capacity(times.len());
    let ode_stats;
    {
        let mut solver = problem.bdf::<LS>().map_err(run_err)?;
        for &t_out in &times {
            solver.set_stop_time(t_out).map_err(run_err)?;
            loop {
                match solver.step() {
                    Ok(OdeSolverStopReason::TstopReached) => break,
                    Ok(_) => {}
                    Err(e) => {
                        return Err(Error::Run(format!(
                            "SLM solver failed at t = {:.6} s (target {t_out} s, {} cells): {e}",
                            solver.state().t,
                            cells
                        )));
                    }
                }
            }
            let y: Vec<f64> = solver.state().y.clone_as_vec();
            check_state(&model, &y, t_out, UNDERSHOOT, "tighten numerics.atol")?;
            snapshots.push(model.fields(t_out, &y));
        }
        ode_stats = solver.get_statistics().clone();
    }
    let stats = SolverStats {
        steps: ode_stats.number_of_steps,
        rhs_evaluations: problem.eqn.rhs_calls.get(),
        jacobian_evaluations: problem.eqn.jac_evals.get(),
        jacobian_vector_products: problem.eqn.jac_muls.get(),
        lu_factorisations: ode_stats.number_of_linear_solver_setups,
        newton_iterations: ode_stats.number_of_nonlinear_solver_iterations,
        error_test_failures: ode_stats.number_of_error_test_failures,
        newton_failures: ode_stats.number_of_nonlinear_solver_fails,
        unknowns: n,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    Ok(Solution {
        model,
        snapshots,
        stats,
    })
}

/// Thickness undershoot (fraction of h_t) tolerated as integration error.
const UNDERSHOOT: f64 = 1e-6;

/// Refuse a non-finite value, or a thickness below −`floor` h_t (more undershoot than
/// the integrator's settings allow), naming `remedy` in the error.
pub(super) fn check_state(
    model: &Model,
    y: &[f64],
    t: f64,
    floor: f64,
    remedy: &str,
) -> Result<()> {
    if let Some(i) = y.iter().position(|v| !v.is_finite()) {
        return Err(Error::Run(format!(
            "SLM solver produced a non-finite value (unknown {i}) at t = {t} s"
        )));
    }
    for i in 0..model.cells() {
        for k in 0..4 {
            let v = y[super::model::PER_CELL * i + k];
            if v < -floor {
                return Err(Error::Run(format!(
                    "SLM solver produced a negative thickness ({:.3e} h_t in sub-layer {} of cell {i}) at t = {t} s; {remedy}",
                    v,
                    ["h_r", "h_rs", "h_s", "h_sp"][k]
                )));
            }
        }
    }
    Ok(())
}
