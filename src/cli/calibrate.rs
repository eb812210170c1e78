//! `heapseg calibrate repose`: the angle of repose against the coefficient of rolling
//! friction on the native DEM (the report's Table 3), and the inverse question users
//! ask: which μr gives my measured angle?

use crate::analysis::equivalence::Verdict;
use crate::error::{Error, Result};
use crate::output::plot::{Axes, Series, line_plot};
use crate::output::{ensure_dir, write_atomic};
use crate::scene::{self, Scene};
use crate::studies::calibrate::{CurvePoint, TABLE3, against_table3, angle_at, angles_at, table3};
use crate::verify::ensemble::EnsembleOptions;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(Debug, clap::Subcommand)]
pub enum CalibrateCmd {
    /// Angle of repose against rolling friction (Table 3), or the μr for a target angle.
    Repose(ReposeArgs),
}

#[derive(Debug, clap::Args)]
pub struct ReposeArgs {
    /// Scene (file or built-in). The default is the CI-scale slot; use `repose-slot` for
    /// the report's scale (Table 2 stiffness: long).
    #[arg(long, default_value = "repose-slot-ci")]
    pub scene: String,
    /// Rolling-friction values to run (comma separated).
    #[arg(long, value_delimiter = ',', default_value = "0.1,0.2,0.3,0.4,0.5")]
    pub mu_r: Vec<f64>,
    /// Instead of a sweep: find the μr that gives this angle (degrees) by bisection.
    #[arg(long)]
    pub target: Option<f64>,
    /// Seeds per setting (an ensemble; the CI of the mean needs at least 2).
    #[arg(long, default_value_t = 1)]
    pub seeds: usize,
    #[arg(long, default_value = "calibration")]
    pub out: PathBuf,
    /// Threads per run (default: all with one job, 1 with several).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Runs at a time (default: the machine's cores). Finished runs under --out are
    /// reused when the same calibration runs again.
    #[arg(long)]
    pub jobs: Option<usize>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Equivalence margin against Table 3, degrees (verify's angle margin).
    #[arg(long, default_value_t = 2.0)]
    pub margin: f64,
}

fn bar(len: u64, msg: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(len);
    b.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} runs, {elapsed} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    b.set_message(msg.to_string());
    b
}

pub fn run(cmd: CalibrateCmd) -> Result<()> {
    let CalibrateCmd::Repose(a) = cmd;
    if a.seeds == 0 {
        return Err(Error::Input("--seeds must be at least 1".into()));
    }
    if let Some(bad) = a
        .mu_r
        .iter()
        .find(|m| !(m.is_finite() && **m >= 0.0 && **m <= 1.0))
    {
        return Err(Error::Input(format!(
            "--mu-r {bad}: each value must be in [0, 1]"
        )));
    }
    if !(a.margin.is_finite() && a.margin > 0.0) {
        return Err(Error::Input(format!(
            "--margin {}: must be a positive number of degrees",
            a.margin
        )));
    }
    let ov = scene::parse_overrides(&a.set)?;
    let base = scene::load_any(&a.scene, &ov)?;
    ensure_dir(&a.out)?;
    super::stop_on_signals()?;
    match a.target {
        None => sweep(&a, &base),
        Some(t) => target(&a, &base, t),
    }
}

/// `--jobs` and `--threads` as ensemble options.
fn ens_of(a: &ReposeArgs) -> Result<EnsembleOptions> {
    Ok(EnsembleOptions {
        jobs: super::verify::jobs_of(a.jobs)?,
        threads: a.threads,
        reuse: true,
    })
}

fn sweep(a: &ReposeArgs, base: &Scene) -> Result<()> {
    let pb = bar((a.mu_r.len() * a.seeds) as u64, "calibrate repose");
    // every μr's runs in one pool, the longest first
    pb.set_message(format!("μr = {:?}", a.mu_r));
    let mut done: Vec<Vec<crate::analysis::ensemble::SeedRun>> = vec![Vec::new(); a.mu_r.len()];
    let pts = angles_at(base, &a.mu_r, a.seeds, &a.out, &ens_of(a)?, &mut |k, r| {
        pb.inc(1);
        done[k].push(r.clone());
        // Without a terminal, one line per run and one per finished setting: a
        // report-scale sweep runs for hours and must not be silent until the end.
        if pb.is_hidden() {
            eprintln!(
                "finished: μr = {} seed {} in {:.1} s: angle {:.2}°",
                a.mu_r[k], r.seed, r.run.wall_time_s, r.heap.angle_of_repose_deg
            );
            if done[k].len() == a.seeds {
                // the same summary as the table below (one run: its own fit's error)
                done[k].sort_by_key(|r| r.seed);
                let m = crate::analysis::ensemble::summarize(&done[k]).angle_deg;
                eprintln!(
                    "finished: μr = {}: angle {:.2} ± {:.2}° (95 %, {} runs)",
                    a.mu_r[k], m.mean, m.ci95, m.n
                );
            }
        }
    })?;
    pb.finish_and_clear();
    let mut csv = String::from(
        "mu_r,angle_deg,ci95_deg,runs,table3_deg,difference_deg,wall_time_s,difference_ci90_lo,difference_ci90_hi,margin_deg,verdict,seeds_to_decide\n",
    );
    println!(
        "{:>6} {:>16} {:>9} {:>24} verdict",
        "μr", "measured (°)", "Table 3", "diff [90 % CI]"
    );
    let num = |v: f64| {
        if v.is_finite() {
            format!("{v:?}")
        } else {
            String::new()
        }
    };
    for p in &pts {
        let t3 = table3(p.mu_r);
        let c = against_table3(p, a.margin);
        let verdict = c
            .map(|c| match (c.verdict, c.seeds_to_decide) {
                (Verdict::Inconclusive, Some(n)) => {
                    format!("inconclusive ({n} seeds would decide)")
                }
                (Verdict::Inconclusive, None) => "inconclusive (> 1000 seeds)".into(),
                (Verdict::NotCompared, _) => "not compared (fewer than 2 seeds)".into(),
                (v, _) => v.as_str().to_string(),
            })
            .unwrap_or_else(|| "— (not in Table 3)".into());
        let diff = match c {
            Some(c) if c.ci90[0].is_finite() => format!(
                "{:+.2} [{:+.2}, {:+.2}]",
                c.difference, c.ci90[0], c.ci90[1]
            ),
            // one seed: no interval, the plain difference
            Some(_) => t3.map_or_else(|| "—".into(), |t| format!("{:+.2}", p.angle_deg - t)),
            None => "—".into(),
        };
        println!(
            "{:>6} {:>8.2} ± {:<5.2} {:>9} {:>24} {}",
            p.mu_r,
            p.angle_deg,
            p.ci95_deg,
            t3.map(|v| format!("{v:.1}")).unwrap_or_else(|| "—".into()),
            diff,
            verdict
        );
        csv.push_str(&format!(
            "{},{:?},{:?},{},{},{},{:?},{},{},{:?},{},{}\n",
            p.mu_r,
            p.angle_deg,
            p.ci95_deg,
            p.runs,
            t3.map(|v| v.to_string()).unwrap_or_default(),
            t3.map(|v| format!("{:?}", p.angle_deg - v))
                .unwrap_or_default(),
            p.wall_time_s,
            c.map(|c| num(c.ci90[0])).unwrap_or_default(),
            c.map(|c| num(c.ci90[1])).unwrap_or_default(),
            a.margin,
            c.map(|c| c.verdict.as_str().to_string())
                .unwrap_or_default(),
            c.and_then(|c| c.seeds_to_decide)
                .map(|n| n.to_string())
                .unwrap_or_default(),
        ));
    }
    println!(
        "verdicts against Table 3 at ±{} °: the 90 % CI of (measured − Table 3) inside the margin = equivalent, outside = different, else inconclusive",
        a.margin
    );
    let increasing = pts.windows(2).all(|w| w[1].angle_deg > w[0].angle_deg);
    println!(
        "angle {} with μr; scene {} ({} seed{} per point); wrote {}",
        if increasing {
            "increases"
        } else {
            "does NOT increase monotonically"
        },
        base.name,
        a.seeds,
        if a.seeds == 1 { "" } else { "s" },
        a.out.display()
    );
    write_atomic(a.out.join("calibration.csv"), csv.as_bytes())?;
    let mut ci_lo = Vec::new();
    let mut ci_hi = Vec::new();
    for p in &pts {
        if p.ci95_deg.is_finite() {
            ci_lo.push((p.mu_r, p.angle_deg - p.ci95_deg));
            ci_hi.push((p.mu_r, p.angle_deg + p.ci95_deg));
        }
    }
    let mut series = vec![
        Series::line_points(
            "heapseg native DEM",
            pts.iter().map(|p| (p.mu_r, p.angle_deg)).collect(),
        ),
        Series::points("Table 3 (report, EDEM)", TABLE3.to_vec()),
    ];
    if !ci_lo.is_empty() {
        series.push(Series::line("95 % CI (low)", ci_lo));
        series.push(Series::line("95 % CI (high)", ci_hi));
    }
    line_plot(
        a.out.join("calibration.svg"),
        &Axes {
            title: format!("Angle of repose against rolling friction ({})", base.name),
            x_label: "coefficient of rolling friction μr".into(),
            y_label: "angle of repose (°)".into(),
            x_range: None,
            y_range: None,
        },
        &series,
    )
}

fn target(a: &ReposeArgs, base: &Scene, target: f64) -> Result<()> {
    if !(target > 0.0 && target < 90.0) {
        return Err(Error::Input(format!(
            "--target {target}: must be an angle in (0, 90) degrees"
        )));
    }
    let pb = bar(0, "calibrate repose --target");
    let eval = |mu: f64| -> Result<CurvePoint> {
        pb.inc_length(a.seeds as u64);
        pb.set_message(format!("μr = {mu:.4}"));
        angle_at(base, mu, a.seeds, &a.out, &ens_of(a)?, &mut || pb.inc(1))
    };
    let (mut lo, mut hi) = (eval(0.05)?, eval(0.6)?);
    if !(lo.angle_deg <= target && target <= hi.angle_deg) {
        pb.finish_and_clear();
        return Err(Error::Run(format!(
            "target {target}° is outside the measured range {:.2}° (μr = 0.05) – {:.2}° (μr = 0.6): the angle cannot be reached by rolling friction alone in scene {}",
            lo.angle_deg, hi.angle_deg, base.name
        )));
    }
    let mut history = vec![lo.clone(), hi.clone()];
    for _ in 0..5 {
        let mid = eval(0.5 * (lo.mu_r + hi.mu_r))?;
        history.push(mid.clone());
        if mid.angle_deg < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    pb.finish_and_clear();
    // Interpolate inside the final bracket; the uncertainty combines the bracket width
    // with the angle's own uncertainty propagated through the local slope dθ/dμr.
    let slope = (hi.angle_deg - lo.angle_deg) / (hi.mu_r - lo.mu_r);
    let mu = if slope > 0.0 {
        lo.mu_r + (target - lo.angle_deg) / slope
    } else {
        0.5 * (lo.mu_r + hi.mu_r)
    };
    let ang_ci = lo.ci95_deg.max(hi.ci95_deg);
    let from_angle = if slope > 0.0 && ang_ci.is_finite() {
        ang_ci / slope
    } else {
        f64::NAN
    };
    let half = 0.5 * (hi.mu_r - lo.mu_r);
    let unc = (half * half + from_angle * from_angle).sqrt();
    println!(
        "μr = {mu:.4} ± {unc:.4} gives {target}° in scene {} (bracket {:.4}–{:.4}: {:.2}°–{:.2}°; local slope {slope:.1}°/unit μr)",
        base.name, lo.mu_r, hi.mu_r, lo.angle_deg, hi.angle_deg
    );
    let mut csv = String::from("mu_r,angle_deg,ci95_deg,runs\n");
    for p in &history {
        csv.push_str(&format!(
            "{:?},{:?},{:?},{}\n",
            p.mu_r, p.angle_deg, p.ci95_deg, p.runs
        ));
    }
    csv.push_str(&format!(
        "# result: mu_r = {mu:?} +- {unc:?} for target {target}\n"
    ));
    write_atomic(a.out.join("target.csv"), csv.as_bytes())
}
