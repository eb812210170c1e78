//! `heapseg compare --scene SCENE --a RUN... --b RUN...`: two ensembles of runs of one
//! scene, from any codes (your own runs included), analysed by the same code and
//! compared metric by metric with the verdicts of `verify`
//! ([`crate::verify::compare`]).

use crate::error::{Error, Result};
use crate::formats::{ColumnMap, Format, FrameSel, ReadOptions};
use crate::output::{ensure_dir, write_atomic, write_json};
use crate::scene;
use crate::verify::compare::{self, Member};
use crate::verify::{Margins, Verdict};
use std::io::Write;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
#[command(
    after_help = "Each run is a `heapseg run` directory (its final.csv and metrics.json, any engine), a stored reference's directory (all its seeds), or a frame file in any format `heapseg analyze` reads (LIGGGHTS dump, YADE text, VTK, heapseg CSV, a table with --columns), gzip-compressed or not. A run's seed comes from its metrics.json, else from a `seed-<k>` in its path.\n\nVerdicts per metric (difference = a − b): equivalent (90 % CI inside ±margin), different (entirely outside), inconclusive (neither; the table says how many seeds per side would decide), not compared (fewer than 2 runs on a side).\n\nExit codes: 0 every compared row equivalent; 1 any row different or any run excluded for lost particles; 3 otherwise (something inconclusive); 2 bad input."
)]
pub struct CompareArgs {
    /// The scene the runs are of (file or built-in name): heap line, boxes, species, feed.
    #[arg(long)]
    pub scene: String,
    /// Override scene keys of the analysis, `KEY=VALUE`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The first ensemble: run directories, frame files, or a stored reference's directory
    /// (`reference/CASE/ENGINE`: all its seeds).
    #[arg(long, num_args = 1.., required = true, value_name = "RUN")]
    pub a: Vec<PathBuf>,
    /// The second ensemble.
    #[arg(long, num_args = 1.., required = true, value_name = "RUN")]
    pub b: Vec<PathBuf>,
    /// Name of the first ensemble in the table (default: its engine, else `a`).
    #[arg(long)]
    pub label_a: Option<String>,
    /// Name of the second ensemble (default: its engine, else `b`).
    #[arg(long)]
    pub label_b: Option<String>,
    /// Equivalence margin, `METRIC=VALUE` (angle, segregation, fine, packing; repeatable).
    /// Defaults: angle 2°, segregation index 0.05, box fine fraction 0.03, packing 0.02.
    #[arg(long = "margin", value_name = "METRIC=VALUE")]
    pub margins: Vec<String>,
    /// Compare per-seed differences (both sides over the same seeds).
    #[arg(long)]
    pub paired: bool,
    /// Only these metrics, comma-separated (e.g. `angle_of_repose_deg,segregation_index`;
    /// short forms angle, segregation, packing, fine for every box).
    #[arg(long, value_delimiter = ',')]
    pub metrics: Vec<String>,
    /// Keep runs that lost particles (with a note) instead of excluding them.
    #[arg(long)]
    pub keep_lost: bool,
    /// Input format of every run (default: detected per file).
    #[arg(long, value_enum)]
    pub format: Option<Format>,
    /// For generic tables: which column is which (see `heapseg analyze --help`).
    #[arg(long)]
    pub columns: Option<String>,
    /// Write compare.md, compare.json, runs.csv and (segregation scenes) profiles.svg here.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Whether the `--metrics` entry `entry` selects `metric`.
fn selects(entry: &str, metric: &str) -> bool {
    let full = match entry {
        "angle" => "angle_of_repose_deg",
        "segregation" => "segregation_index",
        "packing" => "packing_fraction",
        "fine" => return metric.starts_with("fine_fraction_box"),
        other => other,
    };
    metric == full
}

fn label_of(given: Option<String>, members: &[Member], default: &str) -> String {
    given.unwrap_or_else(|| {
        let first = members.first().and_then(|m| m.engine.clone());
        match first {
            Some(e) if members.iter().all(|m| m.engine.as_deref() == Some(&e)) => e,
            _ => default.to_string(),
        }
    })
}

pub fn run(args: CompareArgs) -> Result<()> {
    let ov = scene::parse_overrides(&args.set)?;
    let scene = scene::load_any(&args.scene, &ov)?;
    let mut margins = Margins::default();
    for m in &args.margins {
        margins.set(m)?;
    }
    for e in &args.metrics {
        let known = ["angle", "segregation", "packing", "fine"].contains(&e.as_str())
            || [
                "angle_of_repose_deg",
                "segregation_index",
                "packing_fraction",
            ]
            .contains(&e.as_str())
            || e.strip_prefix("fine_fraction_box")
                .is_some_and(|k| k.parse::<usize>().is_ok_and(|k| k >= 1));
        if !known {
            return Err(Error::Input(format!(
                "--metrics {e}: unknown metric (valid: angle_of_repose_deg, segregation_index, packing_fraction, fine_fraction_boxNN, or angle, segregation, packing, fine)"
            )));
        }
    }
    let opts = ReadOptions {
        format: args.format,
        frame: FrameSel::Last,
        columns: args.columns.as_deref().map(ColumnMap::parse).transpose()?,
    };
    let (ma, mb) = (
        compare::load_side(&args.a, &scene, &opts)?,
        compare::load_side(&args.b, &scene, &opts)?,
    );
    let la = label_of(args.label_a, &ma, "a");
    let mut lb = label_of(args.label_b, &mb, "b");
    if lb == la {
        lb = format!("{lb} (b)");
    }
    let a = compare::side(&la, ma, args.keep_lost)?;
    let b = compare::side(&lb, mb, args.keep_lost)?;
    let mut rows = compare::compare(&a, &b, &margins, args.paired)?;
    if !args.metrics.is_empty() {
        rows.retain(|r| args.metrics.iter().any(|e| selects(e, &r.metric)));
    }
    let md = compare::markdown(&a, &b, &rows, &scene.name);
    // a closed pipe (`| head`) ends the printing, not the command
    let _ = Write::write_all(&mut std::io::stdout().lock(), md.as_bytes());
    if let Some(dir) = &args.out {
        ensure_dir(dir)?;
        write_atomic(dir.join("compare.md"), md.as_bytes())?;
        write_json(
            dir.join("compare.json"),
            &compare::json(&a, &b, &rows, &scene.name),
        )?;
        write_atomic(dir.join("runs.csv"), compare::runs_csv(&a, &b).as_bytes())?;
        let seg = rows.iter().any(|r| r.metric.starts_with("fine_fraction"));
        if seg {
            compare::plot_profiles(&dir.join("profiles.svg"), &a, &b, &scene.name)?;
        }
        let _ = writeln!(std::io::stdout(), "\nwrote {}", dir.display());
    }
    let count = |v: Verdict| rows.iter().filter(|r| r.comparison.verdict == v).count();
    let excluded = a.excluded.len() + b.excluded.len();
    let (bad, undecided) = (count(Verdict::Different), count(Verdict::Inconclusive));
    if excluded > 0 || bad > 0 {
        return Err(Error::Run(format!(
            "{bad} comparison(s) different (90 % CI of the difference outside its margin){}",
            if excluded > 0 {
                format!("; {excluded} run(s) excluded for lost particles")
            } else {
                String::new()
            }
        )));
    }
    if undecided > 0 {
        return Err(Error::Inconclusive(format!(
            "{undecided} comparison(s) inconclusive (the 90 % CI straddles the margin: the `seeds to decide` column says how many runs per side would decide)"
        )));
    }
    Ok(())
}
