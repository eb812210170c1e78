//! `heapseg tradeoff`: speed against accuracy, measured (see [`crate::studies::tradeoff`]).
//!
//! ```text
//! heapseg tradeoff [SCENE] [--vary KEY=V1,V2,...]... [--mode grid|one-at-a-time]
//!                  [--seeds N] [--out DIR] [--threads N] [--set KEY=VALUE]...
//!                  [--reference FILE] [--faithful KEY=VALUE]...
//! heapseg tradeoff --slm [--preset table6|table7|...]... [--dimension 2|3]
//!                  [--cells 30,60,...] [--rtol 1e-3,...] [--quick] [--out DIR]
//! ```
//!
//! Without `--vary`: the built-in default sweep (Young's modulus 1e6–1e9 Pa and
//! time-step fraction 0.05–0.8, one key at a time) on SCENE, by default
//! [`crate::studies::tradeoff::DEFAULT_SCENE`].

use crate::error::{Error, Result};
use crate::slm::{Dimension, presets};
use crate::studies::tradeoff::{self, Axis, Mode, SweepOptions};
use crate::{output, scene};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    /// Every combination of the values.
    Grid,
    /// Each key alone, the others at the scene's own value.
    OneAtATime,
}

#[derive(Debug, clap::Args)]
pub struct TradeoffArgs {
    /// Scene file or built-in name (default: repose-slot-ci).
    pub scene: Option<String>,
    /// A key and its values, `KEY=V1,V2,...`: any `--set` path, or modulus (every
    /// material's Young's modulus), dt (run.time_step_fraction), skin (run.skin), pour
    /// (feed.stop, duration moved along), mu_r, rolling_model (every pair with rolling friction).
    #[arg(long = "vary", value_name = "KEY=V1,V2,...")]
    pub vary: Vec<String>,
    /// How several --vary combine (default: grid; the built-in sweep: one-at-a-time).
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Seeds per setting (the CIs need at least 2).
    #[arg(long, default_value_t = 3)]
    pub seeds: usize,
    #[arg(long, default_value = "tradeoff")]
    pub out: PathBuf,
    /// Threads of each native run.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Equivalence margin of a metric against the reference, `METRIC=VALUE` (as in
    /// verify: angle, segregation, fine, packing; defaults 2°, 0.05, 0.03, 0.02).
    #[arg(long = "margin", value_name = "METRIC=VALUE")]
    pub margin: Vec<String>,
    /// Cost axis of the Pareto front (particle-steps and steps are exact; wall time
    /// follows the machine's load).
    #[arg(long, value_enum, default_value = "particle-steps")]
    pub cost: tradeoff::Cost,
    /// Runs at a time. Default 1: the wall time per run is part of the trade, and runs
    /// sharing the machine slow each other down.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Override scene keys of the base scene.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Compare every setting with this stored summary instead of the sweep's most
    /// faithful setting (a tradeoff runs/*/summary.json, a verify reference of frames —
    /// its directory or provenance.json, re-analysed against the base scene — a legacy
    /// verify summary.json, or an ensemble summary JSON).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// The most faithful value of a key, overriding the built-in rule.
    #[arg(long = "faithful", value_name = "KEY=VALUE")]
    pub faithful: Vec<String>,
    /// The screening layer model instead: grid size and tolerance against cost.
    #[arg(long)]
    pub slm: bool,
    /// SLM presets (with --slm; default table6 in 2D and table7 in 3D).
    #[arg(long, value_delimiter = ',')]
    pub preset: Vec<String>,
    /// Dimension of the SLM presets (2 or 3; default each table's own).
    #[arg(long)]
    pub dimension: Option<u8>,
    /// SLM grid sizes (cells).
    #[arg(long, value_delimiter = ',')]
    pub cells: Vec<usize>,
    /// SLM relative tolerances.
    #[arg(long, value_delimiter = ',')]
    pub rtol: Vec<f64>,
    /// SLM: fewer grids and tolerances.
    #[arg(long)]
    pub quick: bool,
}

fn bar(msg: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(0);
    b.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} runs, {elapsed} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    b.set_message(msg.to_string());
    b
}

pub fn run(a: TradeoffArgs) -> Result<()> {
    if a.slm {
        return slm(&a);
    }
    if !a.preset.is_empty() || !a.cells.is_empty() || !a.rtol.is_empty() || a.quick {
        return Err(Error::Input(
            "--preset, --cells, --rtol and --quick apply to --slm".into(),
        ));
    }
    if a.threads == Some(0) {
        return Err(Error::Input("--threads must be at least 1".into()));
    }
    if a.jobs == 0 {
        return Err(Error::Input(
            "--jobs 0: must be at least 1 (runs at a time)".into(),
        ));
    }
    let ov = scene::parse_overrides(&a.set)?;
    let name = a.scene.as_deref().unwrap_or(tradeoff::DEFAULT_SCENE);
    let base = scene::load_any(name, &ov)?;
    super::stop_on_signals()?;
    let (axes, mode) = if a.vary.is_empty() {
        (tradeoff::default_axes(), Mode::OneAtATime)
    } else {
        let axes = a
            .vary
            .iter()
            .map(|s| Axis::parse(s))
            .collect::<Result<Vec<_>>>()?;
        (axes, Mode::Grid)
    };
    let mode = match a.mode {
        Some(ModeArg::Grid) => Mode::Grid,
        Some(ModeArg::OneAtATime) => Mode::OneAtATime,
        None => mode,
    };
    let faithful = a
        .faithful
        .iter()
        .map(|s| {
            s.split_once('=')
                .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
                .ok_or_else(|| Error::Input(format!("--faithful {s}: expected KEY=VALUE")))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut margins = crate::verify::Margins::default();
    for m in &a.margin {
        margins.set(m)?;
    }
    let reference = a
        .reference
        .as_deref()
        .map(|p| tradeoff::read_reference_for(p, &base))
        .transpose()?;
    let opts = SweepOptions {
        seeds: a.seeds,
        out: a.out.clone(),
        threads: a.threads,
        jobs: a.jobs,
        mode,
        faithful,
        reference,
        margins,
        cost: a.cost,
    };
    let pb = bar("tradeoff");
    let report = tradeoff::run_sweep(&base, &axes, &opts, &pb)?;
    pb.finish_and_clear();
    tradeoff::write_report(&a.out, &report)?;
    println!("{}", tradeoff::markdown(&report));
    println!(
        "wrote {}/tradeoff.csv, tradeoff.md, tradeoff.svg, tradeoff.json",
        a.out.display()
    );
    Ok(())
}

fn slm(a: &TradeoffArgs) -> Result<()> {
    if a.scene.is_some() || !a.vary.is_empty() || a.reference.is_some() {
        return Err(Error::Input(
            "--slm takes no SCENE, --vary or --reference: it sweeps grid size (--cells) and tolerance (--rtol)".into(),
        ));
    }
    let dimension = match a.dimension {
        None => None,
        Some(n) => Some(
            Dimension::from_number(n as i64)
                .ok_or_else(|| Error::Input(format!("--dimension {n}: must be 2 or 3")))?,
        ),
    };
    let mut cases = Vec::new();
    if a.preset.is_empty() {
        match dimension {
            None => {
                cases.push(("table6-2D".to_string(), presets::table6()));
                cases.push(("table7-3D".to_string(), presets::table7(Dimension::Three)));
            }
            Some(d) => {
                for name in ["table6", "table7"] {
                    let p = presets::preset(name, Some(d))?;
                    cases.push((format!("{name}-{}D", d.number()), p));
                }
            }
        }
    } else {
        for name in &a.preset {
            let p = presets::preset(name, dimension)?;
            cases.push((format!("{name}-{}D", p.dimension.number()), p));
        }
    }
    let (grids, tols): (Vec<usize>, Vec<f64>) = if a.quick {
        (vec![30, 60, 120], vec![1e-3, 1e-5])
    } else {
        (vec![30, 60, 120, 240, 480], vec![1e-3, 1e-4, 1e-5, 1e-6])
    };
    let grids = if a.cells.is_empty() {
        grids
    } else {
        a.cells.clone()
    };
    let tols = if a.rtol.is_empty() {
        tols
    } else {
        a.rtol.clone()
    };
    output::ensure_dir(&a.out)?;
    let md = tradeoff::slm_tradeoff(&a.out, &cases, &grids, &tols)?;
    println!("{md}");
    println!(
        "wrote {}/tradeoff.csv, tradeoff.md, tradeoff.svg",
        a.out.display()
    );
    Ok(())
}
