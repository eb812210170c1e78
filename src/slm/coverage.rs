//! 2D against 3D at equal front coverage (Fig. 26, Table 7; issue 14).
//!
//! The report compares its 2D and 3D models at equal times (Fig. 26) and finds the
//! segregating sub-layer exhausted "at shorter distance from the heap center" in 3D,
//! a difference "more profound for a longer time". At equal times the two flows have
//! not covered the same part of the heap line. Table 7's 2D layer runs at a constant
//! v_r = F_V/(w h_t (1 − ε)) ≈ 34 cm/s and covers L = 30 cm in under a second, while
//! the 3D layer slows as 1/x (v x = F_V/(2π h_t (1 − ε) cos φ) ≈ 20 cm²/s, Eq. 88):
//! its front is at about 11 cm at t = 3 s and reaches 30 cm only after about 22 s.
//! Every length measured behind the front (screening length, zone width, peak
//! position) is bounded by the front. So at a fixed time the 3D lengths come out
//! shorter even where the screening itself did not differ, and the fixed-time test
//! (`tests/slm.rs::finding_3d_segregates_more_than_2d`) cannot tell the two apart.
//!
//! Here each model is read at the time its front has covered the same fraction c of
//! the heap line, c = front / (L − x_0), with the front of [`super::front_position`]
//! (volume-equivalent, so the smearing of the discrete front does not move it). The
//! times come from a probe solve at [`PROBE_OUTPUTS`] output times up to a horizon
//! (doubled until every target is passed), linear interpolation between the two
//! outputs that bracket each target, and one more solve with output at exactly those
//! times; the coverage reached is reported beside the target.
//!
//! What the closed forms (docs/slm-analytic.md §§1–2) say before any run: behind the
//! front, each model carries its steady profile of the segregating sub-layer (the
//! inlet is steady and the front moves with the flow). So the screening length is the
//! closed form x_s once the front is past it, whatever the coverage: 7.15 cm in 3D
//! and 46.2 cm in 2D, beyond the 30 cm heap line. At equal coverage the 3D layer is
//! therefore screened within a quarter of the distance of the 2D one, a difference
//! that does not grow with coverage. What does change with coverage is where the
//! fines lie (zone width, peak), since the separated fines move at R v_r and pack;
//! `tests/slm.rs` checks both and the measured rows are in docs/slm-analytic.md §7.

use super::model::Fields;
use super::params::SlmParams;
use super::{Metrics, Solution, front_position, metrics};
use crate::error::{Error, Result};

/// Output times of the probe solve that locates the target coverages.
pub const PROBE_OUTPUTS: usize = 128;
/// Doublings of the probe horizon before a target that is never reached is an error.
const MAX_DOUBLINGS: usize = 8;

/// One model read at one coverage.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CoverageRow {
    /// The coverage asked for, (0, 1).
    pub target: f64,
    /// The coverage reached at `metrics.time_s` (front / (L − x_0)).
    pub coverage: f64,
    /// Metrics at that time (their `front_m` is the front).
    pub metrics: Metrics,
}

/// A model solved with output at the times of its target coverages.
#[derive(Debug, Clone)]
pub struct CoverageRun {
    pub rows: Vec<CoverageRow>,
    /// The solve whose snapshots are at the rows' times, in order.
    pub solution: Solution,
}

/// The fraction of the heap line [x_0, L] that the front of `f` covers.
pub fn coverage(sol: &Solution, f: &Fields) -> f64 {
    front_position(&sol.model, f) / line_length(sol)
}

/// L − x_0 of the solution's grid.
fn line_length(sol: &Solution) -> f64 {
    let g = &sol.model.grid;
    g.faces[g.len()] - g.faces[0]
}

fn with_times(params: &SlmParams, times: Vec<f64>) -> SlmParams {
    let mut p = params.clone();
    p.numerics.end_time = *times.last().expect("at least one time");
    p.numerics.output_times = times;
    p
}

/// Solve `params` on `cells` cells (the BDF's `rtol` and `atol` where it runs) with
/// output at the times where its front covers each of `targets` (ascending, each in
/// (0, 1)).
pub fn solve_at_coverage(
    params: &SlmParams,
    targets: &[f64],
    cells: usize,
    rtol: f64,
    atol: f64,
) -> Result<CoverageRun> {
    for (i, &c) in targets.iter().enumerate() {
        if !(c > 0.0 && c < 1.0) || (i > 0 && c <= targets[i - 1]) {
            return Err(Error::Input(format!(
                "coverage targets {targets:?}: give ascending fractions of the heap line in (0, 1)"
            )));
        }
    }
    let Some(&last) = targets.last() else {
        return Err(Error::Input("no coverage target given".into()));
    };
    // First horizon: the time the bulk feed F_V/(1 − ε_rs) takes to fill the covered
    // part at h_t, ignoring the sources' change of voidage.
    let g = super::grid::Grid::new(params, cells);
    let full: f64 = g.cell_area.iter().sum::<f64>() * params.layer_thickness;
    let inflow = params.feed_rate / (1.0 - params.voidage_segregating);
    let mut horizon = 1.5 * last * full / inflow;
    let mut probe = None;
    for _ in 0..=MAX_DOUBLINGS {
        let times: Vec<f64> = (1..=PROBE_OUTPUTS)
            .map(|k| horizon * k as f64 / PROBE_OUTPUTS as f64)
            .collect();
        let sol = super::solve_with(&with_times(params, times), cells, rtol, atol)?;
        let reached = coverage(&sol, sol.last());
        if reached > last {
            probe = Some(sol);
            break;
        }
        horizon *= 2.0;
    }
    let Some(probe) = probe else {
        return Err(Error::Run(format!(
            "SLM coverage: the front does not cover {last} of the heap line within {horizon:.3e} s \
             (it stops where the flow leaves or stalls); ask for a smaller coverage"
        )));
    };
    let covered: Vec<(f64, f64)> = std::iter::once((0.0, 0.0))
        .chain(probe.snapshots.iter().map(|f| (f.t, coverage(&probe, f))))
        .collect();
    let mut times = Vec::with_capacity(targets.len());
    for &c in targets {
        let k = covered
            .iter()
            .position(|&(_, v)| v >= c)
            .expect("the probe passed the largest target");
        let ((ta, ca), (tb, cb)) = (covered[k - 1], covered[k]);
        let t = ta + (tb - ta) * (c - ca) / (cb - ca);
        // distinct, ascending output times even if two targets share a bracket
        let t = times.last().map_or(t, |&p: &f64| t.max(p * (1.0 + 1e-12)));
        times.push(t);
    }
    let solution = super::solve_with(&with_times(params, times), cells, rtol, atol)?;
    let length = line_length(&solution);
    let rows = targets
        .iter()
        .zip(&solution.snapshots)
        .map(|(&target, f)| {
            // the metrics hold the front already
            let metrics = metrics(&solution.model, f);
            CoverageRow {
                target,
                coverage: metrics.front_m / length,
                metrics,
            }
        })
        .collect();
    Ok(CoverageRun { rows, solution })
}
