//! Output of one solve (`profiles.csv`, `metrics.json`, plots like Figs. 18–19) and the
//! report's parameter studies, Figs. 16–29 (`heapseg slm study`).
//!
//! The report's figures themselves are not available (only their captions and the
//! tables), so the swept values and the times are ours, chosen to span the ranges the
//! captions name (Fig. 20: Q = 0.01–0.2 cm/s) around Tables 6 and 7. Figs. 16–17 compare
//! the model with experiments in the report; the experimental points are not available,
//! so only the model curves with Tables 4–5 are regenerated.
//!
//! The sweeps of Table 6 (Figs. 20–25) are shown at t = [`SWEEP_TIME_2D`], while the
//! fines' front is still on the heap line: in this model the separated sub-layer
//! ends in a front moving at R v_r, and behind it the mixing ratio settles to the
//! plateau M* fixed by the flux balance of fines (slow layer) and coarse (fast layer),
//! which does not depend on Q. Long after the front has left the heap, the profiles
//! of different Q differ only near the centre.

use super::model::Fields;
use super::params::{DEFAULT_SCHEME, Dimension, Penetration, Scheme, SlmParams};
use super::{Solution, metrics, presets};
use crate::error::{Error, Result};
use crate::output::plot::{Axes, Series, line_plot};
use crate::output::{ensure_dir, write_atomic, write_json};
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// Grid of the study solves. `heapseg slm bench` measures, against a 4× refined
/// reference, a relative L1 error of the fines profile of about 1 % (2D, Table 6) and
/// 2 % (3D, Table 7) at 160 cells, halving with each doubling; the BDF tolerance
/// hardly matters at this grid (error changes < 0.1 % between rtol 1e-3 and 1e-6).
pub const STUDY_CELLS: usize = 160;
/// Grid of the study solves with the TVD scheme (see [`study_cells`]).
pub const STUDY_CELLS_TVD: usize = 160;

/// Grid of the study solves for `scheme`.
pub fn study_cells(scheme: Scheme) -> usize {
    match scheme {
        Scheme::Upwind => STUDY_CELLS,
        Scheme::Tvd => STUDY_CELLS_TVD,
    }
}
/// BDF relative tolerance of the study solves (absolute: 1 % of it).
pub const STUDY_RTOL: f64 = 1e-3;

/// Time at which the Table 6 sweeps (Figs. 20–25) are compared, s.
pub const SWEEP_TIME_2D: f64 = 1.5;
/// Time of the heap-length sweep (Fig. 25), s: late enough for the fines to cover
/// even the longest heap line (50 cm), since "more chances to separate along a longer
/// path" compares heaps that are covered.
pub const LENGTH_TIME: f64 = 10.0;
/// Time at which the Table 7 comparisons (Figs. 27–28) are made, s.
pub const SWEEP_TIME_3D: f64 = 3.0;

const CM: f64 = 1e-2;

fn fmt_opt(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.6e}")).unwrap_or_default()
}

/// CSV of the profiles at every output time: x, t, M, h_r, h_rs, h_s, h_sp, v_r (SI;
/// M is empty where the flow has not arrived yet).
pub fn profiles_csv(sol: &Solution) -> String {
    let mut s = String::from("x,t,M,h_r,h_rs,h_s,h_sp,v_r\n");
    for f in &sol.snapshots {
        for i in 0..f.x.len() {
            let _ = writeln!(
                s,
                "{:.6e},{},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
                f.x[i],
                f.t,
                fmt_opt(f.mixing_ratio[i]),
                f.h_r[i],
                f.h_rs[i],
                f.h_s[i],
                f.h_sp[i],
                f.v_r[i]
            );
        }
    }
    s
}

/// metrics.json of one solve.
#[derive(Debug, Serialize)]
pub struct RunReport<'a> {
    pub segregation_index: Option<f64>,
    pub peak_mixing_ratio: Option<f64>,
    /// m.
    pub segregation_zone_width: Option<f64>,
    pub definitions: Definitions,
    pub end: super::Metrics,
    pub at_output_times: Vec<super::Metrics>,
    pub solver: &'a super::SolverStats,
    pub params: &'a SlmParams,
}

/// Plain-words definitions written next to the numbers.
#[derive(Debug, Serialize)]
pub struct Definitions {
    pub segregation_index: &'static str,
    pub peak_mixing_ratio: &'static str,
    pub segregation_zone_width: &'static str,
    pub units: &'static str,
}

const DEFINITIONS: Definitions = Definitions {
    segregation_index: "Eqs. 94-95 on 10 equal boxes along the heap line [x_0, L] at the end time; box mixing ratio = fines solids / all solids in the box (flowing + packed); boxes not reached by the flow are left out",
    peak_mixing_ratio: "largest mixing ratio M (Eq. 83) along the heap line at the end time",
    segregation_zone_width: "distance from x_0 within which 90 % of the fines on the heap line lie (fines solids per unit area integrated along x), m",
    units: "SI: m, s, m/s, m^3/s; x is measured along the heap line from the heap centre (3D: slant distance; the line starts at x_0 = feeder_opening/(2 cos phi))",
};

fn m_series(label: &str, f: &Fields) -> Series {
    Series::line(
        label,
        f.x.iter()
            .zip(&f.mixing_ratio)
            .filter_map(|(x, m)| m.map(|m| (x / CM, m)))
            .collect(),
    )
}

fn thickness_series(label: &str, f: &Fields, h: &[f64]) -> Series {
    Series::line(
        label,
        f.x.iter().zip(h).map(|(x, h)| (x / CM, h / CM)).collect(),
    )
}

fn axes(title: &str, y: &str) -> Axes {
    Axes {
        title: title.into(),
        x_label: "distance from heap centre x [cm]".into(),
        y_label: y.into(),
        x_range: None,
        y_range: None,
    }
}

/// Write profiles.csv, metrics.json and the Fig. 18/19-like plots of one solve into
/// `dir`; returns a short summary.
pub fn write_run(dir: &Path, sol: &Solution) -> Result<String> {
    ensure_dir(dir)?;
    write_atomic(dir.join("profiles.csv"), profiles_csv(sol).as_bytes())?;
    let end = metrics(&sol.model, sol.last());
    let report = RunReport {
        segregation_index: end.segregation_index,
        peak_mixing_ratio: end.peak_mixing_ratio,
        segregation_zone_width: end.segregation_zone_width_m,
        definitions: DEFINITIONS,
        at_output_times: sol
            .snapshots
            .iter()
            .map(|f| metrics(&sol.model, f))
            .collect(),
        end: end.clone(),
        solver: &sol.stats,
        params: &sol.model.params,
    };
    write_json(dir.join("metrics.json"), &report)?;
    let lab = |f: &Fields| format!("t = {} s", f.t);
    let series: Vec<Series> = sol.snapshots.iter().map(|f| m_series(&lab(f), f)).collect();
    line_plot(
        dir.join("mixing_ratio.svg"),
        &axes(
            "Mixing ratio along the heap line (cf. Fig. 18)",
            "mixing ratio M [-]",
        ),
        &series,
    )?;
    for (file, title, pick) in [
        (
            "thickness_segregating.svg",
            "(a) segregating sub-layer h_rs",
            0,
        ),
        ("thickness_separated.svg", "(b) separated sub-layer h_s", 1),
        ("thickness_remained.svg", "(c) remained sub-layer h_r", 2),
    ] {
        let series: Vec<Series> = sol
            .snapshots
            .iter()
            .map(|f| {
                let h = match pick {
                    0 => &f.h_rs,
                    1 => &f.h_s,
                    _ => &f.h_r,
                };
                thickness_series(&lab(f), f, h)
            })
            .collect();
        line_plot(
            dir.join(file),
            &axes(&format!("{title} (cf. Fig. 19)"), "thickness [cm]"),
            &series,
        )?;
    }
    let b = &end.balance;
    Ok(format!(
        "SLM {}D, Q = {:.4} cm/s, {} cells, t = {} s: segregation index {}, peak M {}, zone width {} cm; \
         fines balance error {:.1e}, coarse {:.1e}; {} steps, {} RHS, {} Jacobians, {:.1} ms; wrote {}",
        sol.model.params.dimension.number(),
        sol.model.q / CM,
        sol.model.cells(),
        end.time_s,
        fmt_opt(end.segregation_index),
        fmt_opt(end.peak_mixing_ratio),
        end.segregation_zone_width_m
            .map(|w| format!("{:.2}", w / CM))
            .unwrap_or_default(),
        b.fines_relative_error,
        b.coarse_relative_error,
        sol.stats.steps,
        sol.stats.rhs_evaluations,
        sol.stats.jacobian_evaluations,
        sol.stats.wall_time_s * 1e3,
        dir.display()
    ))
}

/// One curve of a study: a label and the parameters.
#[derive(Debug, Clone)]
pub struct Case {
    pub label: String,
    pub params: SlmParams,
}

/// What a figure shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// M vs x, one curve per case at the end time (or per output time if one case).
    Mixing,
    /// Sub-layer thicknesses vs x at the output times of the single case.
    Thickness,
}

/// A figure of the report to regenerate.
#[derive(Debug, Clone)]
pub struct Figure {
    pub id: &'static str,
    pub title: String,
    pub kind: Kind,
    pub cases: Vec<Case>,
}

fn at(mut p: SlmParams, t: f64) -> SlmParams {
    p.numerics.end_time = t;
    p.numerics.output_times = vec![t];
    p
}

fn sweep(
    base: &SlmParams,
    t: f64,
    values: &[f64],
    label: impl Fn(f64) -> String,
    set: impl Fn(&mut SlmParams, f64),
) -> Vec<Case> {
    values
        .iter()
        .map(|&v| {
            let mut p = at(base.clone(), t);
            set(&mut p, v);
            Case {
                label: label(v),
                params: p,
            }
        })
        .collect()
}

/// The figures of `heapseg slm study` (Figs. 16–28; Fig. 29 needs no solve) with
/// the default scheme.
pub fn figures() -> Vec<Figure> {
    figures_with(DEFAULT_SCHEME)
}

/// The figures of `heapseg slm study`, every case solved with `scheme`.
pub fn figures_with(scheme: Scheme) -> Vec<Figure> {
    let mut figs = figures_base();
    for f in &mut figs {
        for c in &mut f.cases {
            c.params.numerics.scheme = scheme;
        }
    }
    figs
}

fn figures_base() -> Vec<Figure> {
    let t6 = presets::table6();
    let t2 = SWEEP_TIME_2D;
    let t7 = |d| presets::table7(d);
    let t3 = SWEEP_TIME_3D;
    let mut figs = vec![
        Figure {
            id: "fig16",
            title: "Fig. 16: 2D model with Table 4 (model curves only; no experimental points)"
                .into(),
            kind: Kind::Mixing,
            cases: vec![Case {
                label: "Table 4".into(),
                params: presets::table4(),
            }],
        },
        Figure {
            id: "fig17",
            title: "Fig. 17: 3D model with Table 5 (model curves only; no experimental points)"
                .into(),
            kind: Kind::Mixing,
            cases: vec![Case {
                label: "Table 5".into(),
                params: presets::table5(),
            }],
        },
        Figure {
            id: "fig18",
            title: "Fig. 18: mixing ratio at several times (Table 6)".into(),
            kind: Kind::Mixing,
            cases: vec![Case {
                label: "Table 6".into(),
                params: t6.clone(),
            }],
        },
        Figure {
            id: "fig19",
            title: "Fig. 19: sub-layer thicknesses at several times (Table 6)".into(),
            kind: Kind::Thickness,
            cases: vec![Case {
                label: "Table 6".into(),
                params: t6.clone(),
            }],
        },
    ];
    let q = |p: &mut SlmParams, v: f64| p.penetration = Penetration::Given(v * CM);
    figs.push(Figure {
        id: "fig20",
        title: format!("Fig. 20: effect of penetration rate Q (Table 6, t = {t2} s)"),
        kind: Kind::Mixing,
        cases: sweep(
            &t6,
            t2,
            &[0.01, 0.05, 0.1, 0.15, 0.2],
            |v| format!("Q = {v} cm/s"),
            q,
        ),
    });
    figs.push(Figure {
        id: "fig21",
        title: format!("Fig. 21: effect of packing rate P (Table 6, t = {t2} s)"),
        kind: Kind::Mixing,
        cases: sweep(
            &t6,
            t2,
            &[0.0, 0.005, 0.01, 0.02],
            |v| format!("P = {v} cm/s"),
            |p, v| p.packing_rate = v * CM,
        ),
    });
    figs.push(Figure {
        id: "fig22",
        title: format!("Fig. 22: effect of velocity ratio R (Table 6, t = {t2} s)"),
        kind: Kind::Mixing,
        cases: sweep(
            &t6,
            t2,
            &[0.1, 0.2, 0.3, 0.5],
            |v| format!("R = {v}"),
            |p, v| p.velocity_ratio = v,
        ),
    });
    figs.push(Figure {
        id: "fig23",
        title: format!("Fig. 23: effect of initial mixing ratio M_i (Table 6, t = {t2} s)"),
        kind: Kind::Mixing,
        cases: sweep(
            &t6,
            t2,
            &[0.1, 0.2, 0.3, 0.4],
            |v| format!("M_i = {v}"),
            |p, v| p.mixing_ratio = v,
        ),
    });
    figs.push(Figure {
        id: "fig24",
        title: format!("Fig. 24: effect of feed rate F_V (Table 6, t = {t2} s)"),
        kind: Kind::Mixing,
        cases: sweep(
            &t6,
            t2,
            &[21.0, 42.0, 63.0, 84.0],
            |v| format!("F_V = {v} cm3/s"),
            |p, v| p.feed_rate = v * 1e-6,
        ),
    });
    figs.push(Figure {
        id: "fig25",
        title: format!(
            "Fig. 25: effect of heap line length L (Table 6, t = {LENGTH_TIME} s, heap covered)"
        ),
        kind: Kind::Mixing,
        cases: sweep(
            &t6,
            LENGTH_TIME,
            &[20.0, 30.0, 40.0, 50.0],
            |v| format!("L = {v} cm"),
            |p, v| p.heap_length = v * CM,
        ),
    });
    for (id, d) in [("fig26a", Dimension::Two), ("fig26b", Dimension::Three)] {
        figs.push(Figure {
            id,
            title: format!(
                "Fig. 26{}: sub-layer thicknesses, {}D model (Table 7)",
                &id[5..],
                d.number()
            ),
            kind: Kind::Thickness,
            cases: vec![Case {
                label: format!("Table 7, {}D", d.number()),
                params: t7(d),
            }],
        });
    }
    let mut c27 = Vec::new();
    let mut c28 = Vec::new();
    for d in [Dimension::Two, Dimension::Three] {
        let n = d.number();
        c27.extend(sweep(
            &t7(d),
            t3,
            &[0.02, 0.05, 0.1],
            |v| format!("{n}D, Q = {v} cm/s"),
            q,
        ));
        c28.extend(sweep(
            &t7(d),
            t3,
            &[0.1, 0.3, 0.5],
            |v| format!("{n}D, M_i = {v}"),
            |p, v| p.mixing_ratio = v,
        ));
    }
    figs.push(Figure {
        id: "fig27",
        title: format!("Fig. 27: effect of penetration rate, 2D and 3D (Table 7, t = {t3} s)"),
        kind: Kind::Mixing,
        cases: c27,
    });
    figs.push(Figure {
        id: "fig28",
        title: format!("Fig. 28: effect of initial mixing ratio, 2D and 3D (Table 7, t = {t3} s)"),
        kind: Kind::Mixing,
        cases: c28,
    });
    figs
}

/// Correlation constants used for Fig. 29. The report fits A, B, p to experiments
/// without giving them; we take p = 2, B = 0.9, d_s/d_f = 0.25 and d_f = 3 mm in both
/// dimensions and calibrate A so that Eq. 76 reproduces Q of Table 4 (2D) and Table 5
/// (3D) at M_i = 0.2.
///
/// Not reproduced: the report states Q_3D > Q_2D in Fig. 29. With this calibration
/// the 3D curve lies *below* the 2D one, because the report's own fitted rates are
/// Q = 0.032 cm/s in Table 5 (3D) and 0.12 cm/s in Table 4 (2D); the shape in M_i is
/// that of Eq. 76, the ordering cannot be recovered without the report's A, B, p.
pub fn fig29_correlation(dimension: Dimension) -> super::params::Correlation {
    let base = super::params::Correlation {
        a: 1.0,
        b: 0.9,
        p: 2.0,
        size_ratio: 0.25,
        coarse_diameter: 3e-3,
    };
    let t = match dimension {
        Dimension::Two => presets::table4(),
        Dimension::Three => presets::table5(),
    };
    let k = t.feed_rate / (1.0 - t.voidage_segregating);
    let unit = super::penetration::q_eq76(&base, t.mixing_ratio, t.feed_rate, k);
    let q_target = t.penetration_rate();
    super::params::Correlation {
        a: q_target / unit,
        ..base
    }
}

/// Fig. 29 data: (M_i, Q_2D, Q_3D) in (-, m/s, m/s).
pub fn fig29_data() -> Vec<(f64, f64, f64)> {
    let mut out = Vec::new();
    for k in 1..=16 {
        let mi = 0.04 * k as f64;
        let mut q = [0.0; 2];
        for (j, d) in [Dimension::Two, Dimension::Three].into_iter().enumerate() {
            let t = match d {
                Dimension::Two => presets::table4(),
                Dimension::Three => presets::table5(),
            };
            let c = fig29_correlation(d);
            let k = t.feed_rate / (1.0 - t.voidage_segregating);
            q[j] = super::penetration::q_eq76(&c, mi, t.feed_rate, k);
        }
        out.push((mi, q[0], q[1]));
    }
    out
}

/// Solve every case of `figs` in parallel (rayon), keeping the order.
pub fn solve_figures(figs: &[Figure]) -> Result<Vec<Vec<Solution>>> {
    let flat: Vec<(usize, &Case)> = figs
        .iter()
        .enumerate()
        .flat_map(|(i, f)| f.cases.iter().map(move |c| (i, c)))
        .collect();
    let solved: Vec<Result<(usize, Solution)>> = flat
        .par_iter()
        .map(|(i, c)| {
            let p = c
                .params
                .clone()
                .validated(&format!("{} / {}", figs[*i].id, c.label))?;
            let cells = study_cells(p.numerics.scheme);
            let atol = super::bench::atol_for(p.numerics.scheme, STUDY_RTOL);
            super::solve_with(&p, cells, STUDY_RTOL, atol).map(|s| (*i, s))
        })
        .collect();
    let mut out: Vec<Vec<Solution>> = figs.iter().map(|_| Vec::new()).collect();
    for r in solved {
        let (i, s) = r?;
        out[i].push(s);
    }
    Ok(out)
}

fn figure_csv(fig: &Figure, sols: &[Solution]) -> String {
    let mut s = String::from("case,x,t,M,h_r,h_rs,h_s,h_sp,v_r\n");
    for (c, sol) in fig.cases.iter().zip(sols) {
        for f in &sol.snapshots {
            for i in 0..f.x.len() {
                let _ = writeln!(
                    s,
                    "\"{}\",{:.6e},{},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
                    c.label,
                    f.x[i],
                    f.t,
                    fmt_opt(f.mixing_ratio[i]),
                    f.h_r[i],
                    f.h_rs[i],
                    f.h_s[i],
                    f.h_sp[i],
                    f.v_r[i]
                );
            }
        }
    }
    s
}

fn plot_figure(dir: &Path, fig: &Figure, sols: &[Solution]) -> Result<()> {
    match fig.kind {
        Kind::Mixing => {
            let series: Vec<Series> = if sols.len() == 1 {
                sols[0]
                    .snapshots
                    .iter()
                    .map(|f| m_series(&format!("t = {} s", f.t), f))
                    .collect()
            } else {
                fig.cases
                    .iter()
                    .zip(sols)
                    .map(|(c, s)| m_series(&c.label, s.last()))
                    .collect()
            };
            line_plot(
                dir.join(format!("{}.svg", fig.id)),
                &axes(&fig.title, "mixing ratio M [-]"),
                &series,
            )
        }
        Kind::Thickness => {
            let sol = &sols[0];
            for (suffix, name, pick) in [
                ("a", "segregating h_rs", 0),
                ("b", "separated h_s", 1),
                ("c", "remained h_r", 2),
            ] {
                let series: Vec<Series> = sol
                    .snapshots
                    .iter()
                    .map(|f| {
                        let h = match pick {
                            0 => &f.h_rs,
                            1 => &f.h_s,
                            _ => &f.h_r,
                        };
                        thickness_series(&format!("t = {} s", f.t), f, h)
                    })
                    .collect();
                let id = if fig.id == "fig19" {
                    format!("{}{}", fig.id, suffix)
                } else {
                    format!("{}-{}", fig.id, suffix)
                };
                line_plot(
                    dir.join(format!("{id}.svg")),
                    &axes(&format!("{}: {name}", fig.title), "thickness [cm]"),
                    &series,
                )?;
            }
            Ok(())
        }
    }
}

/// Coverages at which `slm study` compares the 2D and 3D models of Table 7.
pub const COVERAGES: [f64; 4] = [0.25, 0.5, 0.75, 0.9];

/// Table 7 in 2D and in 3D, each solved with output where its front covers
/// [`COVERAGES`] of the heap line (`scheme` on [`study_cells`] of it).
pub fn coverage_runs(scheme: Scheme) -> Result<Vec<(Dimension, super::coverage::CoverageRun)>> {
    [Dimension::Two, Dimension::Three]
        .par_iter()
        .map(|&d| {
            let mut p = presets::table7(d);
            p.numerics.scheme = scheme;
            let p = p.validated(&format!("fig26 coverage / {}D", d.number()))?;
            let atol = super::bench::atol_for(scheme, STUDY_RTOL);
            super::coverage::solve_at_coverage(
                &p,
                &COVERAGES,
                study_cells(scheme),
                STUDY_RTOL,
                atol,
            )
            .map(|r| (d, r))
        })
        .collect()
}

/// CSV of [`coverage_runs`]: one row per model and coverage (lengths in m from x_0).
pub fn coverage_csv(runs: &[(Dimension, super::coverage::CoverageRun)]) -> String {
    let mut s = String::from(
        "dimension,target,coverage,time_s,front_m,screening_length_m,zone_width_m,peak_m,peak_position_m,segregation_index\n",
    );
    for (d, run) in runs {
        for r in &run.rows {
            let m = &r.metrics;
            let _ = writeln!(
                s,
                "{},{},{:.6},{:.6e},{:.6e},{},{},{},{},{}",
                d.number(),
                r.target,
                r.coverage,
                m.time_s,
                m.front_m,
                fmt_opt(m.screening_length_m),
                fmt_opt(m.segregation_zone_width_m),
                fmt_opt(m.peak_mixing_ratio),
                fmt_opt(m.peak_position_m),
                fmt_opt(m.segregation_index)
            );
        }
    }
    s
}

fn write_coverage(dir: &Path, runs: &[(Dimension, super::coverage::CoverageRun)]) -> Result<()> {
    write_atomic(
        dir.join("fig26-coverage.csv"),
        coverage_csv(runs).as_bytes(),
    )?;
    // one colour per coverage; 2D with points, 3D plain lines
    let series = |pick: &dyn Fn(&Fields, usize) -> Option<f64>| -> Vec<Series> {
        let mut out = Vec::new();
        for (d, run) in runs {
            for (k, (r, f)) in run.rows.iter().zip(&run.solution.snapshots).enumerate() {
                let pts: Vec<(f64, f64)> = (0..f.x.len())
                    .filter_map(|i| {
                        pick(f, i).map(|v| ((f.x[i] - run.solution.model.grid.faces[0]) / CM, v))
                    })
                    .collect();
                let label = format!(
                    "{}D, coverage {:.2} (t = {:.2} s)",
                    d.number(),
                    r.coverage,
                    f.t
                );
                let s = match d {
                    Dimension::Two => Series::line_points(label, pts),
                    Dimension::Three => Series::line(label, pts),
                };
                out.push(s.with_color(k));
            }
        }
        out
    };
    let ht = presets::table7(Dimension::Two).layer_thickness;
    let ax = |title: &str, y: &str| Axes {
        title: title.into(),
        x_label: "distance from x_0 along the heap line [cm]".into(),
        y_label: y.into(),
        x_range: None,
        y_range: None,
    };
    line_plot(
        dir.join("fig26-coverage-hrs.svg"),
        &ax(
            "Fig. 26 at equal front coverage: segregating sub-layer (Table 7; 2D points, 3D lines)",
            "h_rs / h_t [-]",
        ),
        &series(&|f, i| Some(f.h_rs[i] / ht)),
    )?;
    line_plot(
        dir.join("fig26-coverage-m.svg"),
        &ax(
            "Mixing ratio at equal front coverage (Table 7; 2D points, 3D lines)",
            "mixing ratio M [-]",
        ),
        &series(&|f, i| f.mixing_ratio[i]),
    )
}

/// Run every study into `dir` (CSV + SVG per figure) and return a Markdown summary
/// with the metrics of each curve and the wall time of the solves.
pub fn run_all(dir: &Path) -> Result<String> {
    run_all_with(dir, DEFAULT_SCHEME)
}

/// [`run_all`] with every solve on `scheme` (at [`study_cells`] of it).
pub fn run_all_with(dir: &Path, scheme: Scheme) -> Result<String> {
    ensure_dir(dir)?;
    let figs = figures_with(scheme);
    let start = std::time::Instant::now();
    let sols = solve_figures(&figs)?;
    let solve_time = start.elapsed().as_secs_f64();
    let n_solves: usize = sols.iter().map(|s| s.len()).sum();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# SLM studies\n\n{n_solves} solves in {:.3} s wall ({} threads), {} scheme on {} cells\n",
        solve_time,
        rayon::current_num_threads(),
        scheme.name(),
        study_cells(scheme)
    );
    let _ = writeln!(
        md,
        "| figure | case | t [s] | segregation index | peak M | zone width [cm] | packed centroid [cm] | steps | ms |\n|---|---|---|---|---|---|---|---|---|"
    );
    for (fig, s) in figs.iter().zip(&sols) {
        write_atomic(
            dir.join(format!("{}.csv", fig.id)),
            figure_csv(fig, s).as_bytes(),
        )?;
        plot_figure(dir, fig, s)?;
        for (c, sol) in fig.cases.iter().zip(s) {
            let m = metrics(&sol.model, sol.last());
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {:.1} |",
                fig.id,
                c.label,
                m.time_s,
                m.segregation_index
                    .map(|v| format!("{v:.3}"))
                    .unwrap_or_default(),
                m.peak_mixing_ratio
                    .map(|v| format!("{v:.3}"))
                    .unwrap_or_default(),
                m.segregation_zone_width_m
                    .map(|v| format!("{:.2}", v / CM))
                    .unwrap_or_default(),
                m.packed_fines_centroid_m
                    .map(|v| format!("{:.2}", v / CM))
                    .unwrap_or_default(),
                sol.stats.steps,
                sol.stats.wall_time_s * 1e3
            );
        }
    }
    // Fig. 26 at equal front coverage instead of equal time (src/slm/coverage.rs)
    let start = std::time::Instant::now();
    let runs = coverage_runs(scheme)?;
    let coverage_time = start.elapsed().as_secs_f64();
    write_coverage(dir, &runs)?;
    let _ = writeln!(
        md,
        "\nFig. 26 at equal front coverage (Table 7, {} scheme, {} cells; {:.3} s): each model read when its front covers the same fraction of the heap line (fig26-coverage.csv, fig26-coverage-hrs.svg, fig26-coverage-m.svg).\n\n| model | coverage | t [s] | front [cm] | screening length [cm] | zone width [cm] | peak M | peak at [cm] |\n|---|---|---|---|---|---|---|---|",
        scheme.name(),
        study_cells(scheme),
        coverage_time
    );
    for (d, run) in runs.iter() {
        for r in &run.rows {
            let m = &r.metrics;
            let cm = |v: Option<f64>| v.map(|v| format!("{:.2}", v / CM)).unwrap_or("—".into());
            let _ = writeln!(
                md,
                "| {}D | {:.3} | {:.3} | {:.2} | {} | {} | {} | {} |",
                d.number(),
                r.coverage,
                m.time_s,
                m.front_m / CM,
                cm(m.screening_length_m),
                cm(m.segregation_zone_width_m),
                m.peak_mixing_ratio
                    .map(|v| format!("{v:.3}"))
                    .unwrap_or("—".into()),
                cm(m.peak_position_m)
            );
        }
    }
    // Fig. 29: Eq. 76 vs M_i
    let data = fig29_data();
    let mut csv = String::from("mixing_ratio,q_2d_m_s,q_3d_m_s\n");
    for (m, a, b) in &data {
        let _ = writeln!(csv, "{m},{a:.6e},{b:.6e}");
    }
    write_atomic(dir.join("fig29.csv"), csv.as_bytes())?;
    line_plot(
        dir.join("fig29.svg"),
        &Axes {
            title: "Fig. 29: penetration rate from Eq. 76 vs M_i (A calibrated to Tables 4/5)"
                .into(),
            x_label: "initial mixing ratio M_i [-]".into(),
            y_label: "penetration rate Q [cm/s]".into(),
            x_range: None,
            y_range: None,
        },
        &[
            Series::line_points("2D", data.iter().map(|d| (d.0, d.1 / CM)).collect()),
            Series::line_points("3D", data.iter().map(|d| (d.0, d.2 / CM)).collect()),
        ],
    )?;
    let _ = writeln!(
        md,
        "\nFig. 29 (no solve): Eq. 76 with p = 2, B = 0.9, d_s/d_f = 0.25, d_f = 3 mm, A calibrated to Q of Table 4 (2D) and Table 5 (3D) at M_i = 0.2. Figs. 16-17: model curves only, the experimental points of the report are not available.\nWrote {}",
        dir.display()
    );
    write_atomic(dir.join("README.md"), md.as_bytes())?;
    if n_solves == 0 {
        return Err(Error::Run("no study was solved".into()));
    }
    Ok(md)
}
