//! `heapseg slm bench`: the speed/accuracy trade of the SLM.
//!
//! Table 6 (2D) and Table 7 (3D) are solved on grids of N cells at several BDF
//! tolerances. The error of each run is measured against a reference solved on 4 N_max
//! cells at the tightest tolerance: the reference's fines per unit area (Eq. 83's
//! numerator) is averaged over each cell of the coarse grid (the grids are nested, so
//! this is exact restriction) and the error is the relative L1 norm of the difference,
//! plus the error of the segregation index. Times are wall times of the solve alone;
//! the table also gives each time as a ratio to the fastest run, the number to compare
//! across machines. Nothing here asserts a time.
//!
//! The index error is not monotone in N: a box enters the 10-box index once the
//! flow front has brought material into it, so near a front a refinement can move a
//! box in or out (Table 7 3D: 3.9e-2 at 240 cells, 1.4e-3 at 480). The profile error
//! is the convergence measure; it roughly halves per doubling (first-order upwind).

use super::params::{Dimension, Integrator, Scheme, SlmParams};
use super::{LinearSolverKind, Solution, metrics, presets, solve_with, solve_with_solver};
use crate::error::Result;
use crate::output::plot::{Axes, Series, line_plot};
use crate::output::{ensure_dir, write_atomic};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// One row of the benchmark.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub case: String,
    /// Flux scheme (`upwind` or `tvd`).
    pub scheme: &'static str,
    /// Time integrator (`bdf` or `ssp`; an `ssp` row has no tolerances: rtol = atol = 0).
    pub integrator: &'static str,
    pub cells: usize,
    pub rtol: f64,
    pub atol: f64,
    pub profile_error: f64,
    pub index_error: f64,
    pub wall_time_s: f64,
    pub time_ratio: f64,
    pub steps: usize,
    pub rhs_evaluations: usize,
    pub jacobian_evaluations: usize,
}

/// Relative L1 error of the fines profile of `coarse` against `reference` (nested
/// grids, reference cells per coarse cell = ratio).
pub fn profile_error(coarse: &Solution, reference: &Solution) -> f64 {
    let (c, r) = (coarse.last(), reference.last());
    let ratio = r.x.len() / c.x.len();
    let mut num = 0.0;
    let mut den = 0.0;
    for i in 0..c.x.len() {
        let avg: f64 = r.fines[i * ratio..(i + 1) * ratio].iter().sum::<f64>() / ratio as f64;
        num += (c.fines[i] - avg).abs();
        den += avg.abs();
    }
    if den > 0.0 { num / den } else { num }
}

fn index_of(s: &Solution) -> f64 {
    metrics(&s.model, s.last())
        .segregation_index
        .unwrap_or(f64::NAN)
}

/// Absolute tolerance of a run at `rtol`: 1 % of it for the upwind scheme; for TVD
/// 10⁻⁶ of it, because the BDF's undershoot ahead of the TVD scheme's sharper fronts
/// reaches the solver's −10⁻⁶ h_t guard at looser `atol` (measured: −2.7e-6 h_t at
/// atol 1e-5, −1.1e-6 at 1e-8 on 480 cells, −4e-7 at 1e-9; Table 6).
pub fn atol_for(scheme: Scheme, rtol: f64) -> f64 {
    match scheme {
        Scheme::Upwind => rtol * 1e-2,
        Scheme::Tvd => rtol * 1e-6,
    }
}

/// The reference of a case: the TVD scheme (the more accurate one) with the BDF on
/// `n_ref` cells at rtol `tight`/10, whatever scheme or integrator is benchmarked (so
/// the SSP integrator is measured against another integrator), so both schemes are measured
/// against the same, best available solution.
pub fn reference(p: &SlmParams, n_ref: usize, tight: f64) -> Result<Solution> {
    let mut r = p.clone();
    r.numerics.scheme = Scheme::Tvd;
    r.numerics.integrator = Some(Integrator::Bdf);
    solve_with(&r, n_ref, tight * 0.1, atol_for(Scheme::Tvd, tight * 0.1))
}

/// Run the benchmark for one case with its own scheme (`p.numerics.scheme`);
/// `grids` ascending, `tols` descending; the reference is [`reference`] on 4 × the
/// largest grid.
pub fn bench_case(name: &str, p: &SlmParams, grids: &[usize], tols: &[f64]) -> Result<Vec<Row>> {
    let n_ref = 4 * grids.iter().copied().max().unwrap_or(60);
    let tight = tols.iter().copied().fold(f64::INFINITY, f64::min);
    let reference = reference(p, n_ref, tight)?;
    bench_against(name, p, grids, tols, &reference)
}

/// [`bench_case`] against a given reference (nested grids: its cell count must be a
/// multiple of every grid size).
pub fn bench_against(
    name: &str,
    p: &SlmParams,
    grids: &[usize],
    tols: &[f64],
    reference: &Solution,
) -> Result<Vec<Row>> {
    let ref_index = index_of(reference);
    let mut rows = Vec::new();
    let integrator = p.numerics.integrator();
    // the SSP integrator takes no tolerances: one run per grid
    let tols: &[f64] = if integrator == Integrator::Ssp {
        &[0.0]
    } else {
        tols
    };
    for &n in grids {
        for &rtol in tols {
            let atol = atol_for(p.numerics.scheme, rtol);
            let s = solve_with(p, n, rtol, atol)?;
            rows.push(Row {
                case: name.to_string(),
                scheme: p.numerics.scheme.name(),
                integrator: integrator.name(),
                cells: n,
                rtol,
                atol,
                profile_error: profile_error(&s, reference),
                index_error: (index_of(&s) - ref_index).abs(),
                wall_time_s: s.stats.wall_time_s,
                time_ratio: 0.0,
                steps: s.stats.steps,
                rhs_evaluations: s.stats.rhs_evaluations,
                jacobian_evaluations: s.stats.jacobian_evaluations,
            });
        }
    }
    let fastest = rows
        .iter()
        .map(|r| r.wall_time_s)
        .fold(f64::INFINITY, f64::min)
        .max(1e-9);
    for r in &mut rows {
        r.time_ratio = r.wall_time_s / fastest;
    }
    Ok(rows)
}

/// Both schemes on one case against one shared reference (TVD, 4 × the largest
/// grid): upwind with the BDF, TVD with the BDF and with the SSP integrator; time
/// ratios over the fastest run of the case.
pub fn bench_schemes(name: &str, p: &SlmParams, grids: &[usize], tols: &[f64]) -> Result<Vec<Row>> {
    let n_ref = 4 * grids.iter().copied().max().unwrap_or(60);
    let tight = tols.iter().copied().fold(f64::INFINITY, f64::min);
    let reference = reference(p, n_ref, tight)?;
    let mut rows = Vec::new();
    for (scheme, integrator) in [
        (Scheme::Upwind, Integrator::Bdf),
        (Scheme::Tvd, Integrator::Bdf),
        (Scheme::Tvd, Integrator::Ssp),
    ] {
        let mut q = p.clone();
        q.numerics.scheme = scheme;
        q.numerics.integrator = Some(integrator);
        rows.extend(bench_against(name, &q, grids, tols, &reference)?);
    }
    let fastest = rows
        .iter()
        .map(|r| r.wall_time_s)
        .fold(f64::INFINITY, f64::min)
        .max(1e-9);
    for r in &mut rows {
        r.time_ratio = r.wall_time_s / fastest;
    }
    Ok(rows)
}

/// Wall time of every solve of `heapseg slm study` (Figs. 16–28) with each scheme at
/// its study grid, run as the study runs them (in parallel), as a Markdown table.
pub fn study_timing() -> Result<String> {
    let mut md = String::from(
        "## `slm study` (all of Figs. 16-28) per scheme\n\n| scheme | integrator | cells | rtol | wall [s] | ratio |\n|---|---|---|---|---|---|\n",
    );
    let mut times = Vec::new();
    for scheme in [Scheme::Upwind, Scheme::Tvd] {
        let figs = super::study::figures_with(scheme);
        let start = std::time::Instant::now();
        super::study::solve_figures(&figs)?;
        times.push((scheme, start.elapsed().as_secs_f64()));
    }
    let base = times[0].1.max(1e-9);
    for (scheme, t) in times {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:e} | {:.3} | {:.2} |",
            scheme.name(),
            Integrator::for_scheme(scheme).name(),
            super::study::study_cells(scheme),
            super::study::STUDY_RTOL,
            t,
            t / base
        );
    }
    Ok(md)
}

/// Run the benchmark and write bench.csv, bench.md and bench.svg into `dir`;
/// returns the Markdown table.
pub fn run(dir: &Path, quick: bool) -> Result<String> {
    ensure_dir(dir)?;
    let (grids, tols): (Vec<usize>, Vec<f64>) = if quick {
        (vec![30, 60, 120], vec![1e-3, 1e-5])
    } else {
        (vec![30, 60, 120, 240, 480], vec![1e-3, 1e-4, 1e-5, 1e-6])
    };
    let mut rows = Vec::new();
    for (name, p) in [
        ("table6-2D", presets::table6()),
        ("table7-3D", presets::table7(Dimension::Three)),
    ] {
        rows.extend(bench_schemes(name, &p, &grids, &tols)?);
    }
    let mut csv = String::from(
        "case,scheme,integrator,cells,rtol,atol,profile_error,index_error,wall_time_s,time_ratio,steps,rhs_evaluations,jacobian_evaluations\n",
    );
    let mut md = format!(
        "# SLM speed vs accuracy\n\nError vs a reference solved with the TVD scheme on 4 x {} cells at rtol = {:e}. Time ratio: wall time over the fastest run of the case (both schemes). The ssp integrator takes no tolerances (rtol shown as 0).\n\n| case | scheme | integrator | cells | rtol | profile error (L1 rel.) | index error | wall [ms] | time ratio | steps | RHS | Jac |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        grids.last().copied().unwrap_or(0),
        tols.iter().copied().fold(f64::INFINITY, f64::min) * 0.1
    );
    for r in &rows {
        let _ = writeln!(
            csv,
            "{},{},{},{},{:e},{:e},{:.6e},{:.6e},{:.6e},{:.3},{},{},{}",
            r.case,
            r.scheme,
            r.integrator,
            r.cells,
            r.rtol,
            r.atol,
            r.profile_error,
            r.index_error,
            r.wall_time_s,
            r.time_ratio,
            r.steps,
            r.rhs_evaluations,
            r.jacobian_evaluations
        );
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {:e} | {:.3e} | {:.3e} | {:.2} | {:.1} | {} | {} | {} |",
            r.case,
            r.scheme,
            r.integrator,
            r.cells,
            r.rtol,
            r.profile_error,
            r.index_error,
            r.wall_time_s * 1e3,
            r.time_ratio,
            r.steps,
            r.rhs_evaluations,
            r.jacobian_evaluations
        );
    }
    let _ = writeln!(md, "\n{}", study_timing()?);
    // linear solver inside Newton: block-bidiagonal LU vs faer's sparse LU
    let _ = writeln!(
        md,
        "\n## Linear solver in the Newton iteration (same BDF, table6-2D, rtol 1e-4)\n\n| cells | block-bidiagonal [ms] | faer sparse LU [ms] | ratio |\n|---|---|---|---|"
    );
    let t6 = presets::table6();
    for &n in grids.iter().rev().take(2).rev() {
        let mut best = [f64::INFINITY; 2];
        for _ in 0..2 {
            for (k, kind) in [
                LinearSolverKind::BlockBidiagonal,
                LinearSolverKind::FaerSparseLu,
            ]
            .into_iter()
            .enumerate()
            {
                let s = solve_with_solver(&t6, n, 1e-4, 1e-6, kind)?;
                best[k] = best[k].min(s.stats.wall_time_s);
            }
        }
        let _ = writeln!(
            md,
            "| {n} | {:.2} | {:.2} | {:.2} |",
            best[0] * 1e3,
            best[1] * 1e3,
            best[1] / best[0]
        );
    }
    write_atomic(dir.join("bench.csv"), csv.as_bytes())?;
    write_atomic(dir.join("bench.md"), md.as_bytes())?;
    let mut series = Vec::new();
    for case in ["table6-2D", "table7-3D"] {
        let variants = [("upwind", "bdf"), ("tvd", "bdf")]
            .into_iter()
            .flat_map(|s| tols.iter().map(move |&t| (s, t)))
            .chain(std::iter::once((("tvd", "ssp"), 0.0)));
        for ((scheme, integrator), t) in variants {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| {
                    r.case == case
                        && r.rtol == t
                        && r.scheme == scheme
                        && r.integrator == integrator
                })
                .map(|r| {
                    (
                        (r.wall_time_s * 1e3).log10(),
                        r.profile_error.max(1e-16).log10(),
                    )
                })
                .collect();
            let label = if integrator == "ssp" {
                format!("{case} {scheme} {integrator}")
            } else {
                format!("{case} {scheme} {integrator}, rtol {t:e}")
            };
            series.push(Series::line_points(label, pts));
        }
    }
    line_plot(
        dir.join("bench.svg"),
        &Axes {
            title: "SLM: error vs wall time (points: 30 ... 480 cells)".into(),
            x_label: "log10 wall time [ms]".into(),
            y_label: "log10 relative L1 error of the fines profile".into(),
            x_range: None,
            y_range: None,
        },
        &series,
    )?;
    Ok(md)
}
