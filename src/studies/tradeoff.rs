//! `heapseg tradeoff`: what each DEM shortcut costs in accuracy and buys in time.
//!
//! # Method
//! A sweep varies scene keys (any `--set` path, plus the aliases of [`ALIASES`]). Each
//! setting is one scene; it runs as an ensemble of seeds on the native DEM
//! ([`crate::analysis::ensemble::run_ensemble`]), and the row records
//! - cost: wall time per run, particle-steps per second, steps per run;
//! - the heap metrics with 95 % CIs over seeds ([`MeanCi`]): angle of repose, packing
//!   fraction, segregation index and fine-fraction profile (binary mixtures only);
//! - the mean and largest particle–particle overlap of the final heap, as a fraction of
//!   the smaller radius of each pair. It is measured on the final frame (sphere pairs
//!   closer than the sum of their radii, found with a cell grid), not inside the DEM,
//!   so it needs no change to the engine and means the same for any code's frame.
//!
//! # Accuracy: against the most faithful setting, never against itself
//! The error of a metric is |m − m_ref| (with the combined 95 % half-width
//! √(CI² + CI_ref²) shown as its noise), and each metric gets the verdict `verify`
//! gives ([`crate::verify`], same margins, [`crate::verify::Margins`]; `--margin`):
//! Welch's 90 % interval of m − m_ref inside ±margin is `equivalent`, entirely outside
//! `different`, else `inconclusive` with the seeds per setting that would decide it;
//! fewer than 2 seeds on a side is `not compared`. A row is `different` when any metric
//! is, else `inconclusive` when any is, else `not compared` when any is, else
//! `equivalent` — so a noisier setting can only become harder to call equivalent,
//! never easier (the old "within noise" rule, error ≤ combined CI, was the reverse).
//! The fine-fraction profile is compared box by box at the fine-fraction margin. The
//! reference is either a stored summary (`--reference FILE`: an
//! [`EnsembleSummary`] JSON, a `verify` stored reference, or a tradeoff
//! `runs/*/summary.json`), against which every row is compared, or the most faithful
//! setting of the sweep, which is then marked "reference" and has no error of its own.
//! "Most faithful", per key ([`faithful_rule`]):
//! - Young's or shear modulus (`modulus`, `materials.X.youngs_modulus`, …): the
//!   largest — real glass is 7e10 Pa, every softening is a shortcut;
//! - time step (`dt`, `run.time_step_fraction`, `run.time_step`): the smallest;
//! - neighbour skin (`skin`, `run.skin`): the largest (the list then misses nothing
//!   even when particles move fast; a correct Verlet list makes the skin a cost-only
//!   knob, which the sweep can confirm);
//! - heap size (`pour`, `feed.stop`, `run.duration`): the largest;
//! - `dimension`: 3 (the planar model is the shortcut);
//! - anything else (rolling model, friction, …): the scene's own value when it is in
//!   the list, else the first value given. `--faithful KEY=VALUE` overrides any rule.
//!
//! With one key at a time each key is a group with its own reference; in a full grid
//! the reference is the setting that is most faithful on every key. Settings that give
//! the same scene (the base value of a key appears in several groups) run once.
//!
//! # Refused and failed settings
//! A time step above the critical one is refused by the DEM before it runs
//! ([`crate::model::plan::checked_time_step`]); so is a scene the validator rejects.
//! Such a setting is a row "refused: <message>", never run and never forced; a run that
//! goes unstable is a row "failed: <message>". Neither stops the sweep.
//!
//! # Pareto front
//! Per group, among the measured rows other than the reference: a row is on the front
//! when no other row is both at most as expensive and at most as wrong (primary metric:
//! the segregation index for a binary mixture, else the angle of repose), one of them
//! strictly. The cost is [`Cost`]: particle-steps per run by default (Σ over steps of
//! the particle count: exact, the same on any machine), steps per run, or wall time per
//! run (which follows the machine and its load). Nothing here asserts a time.
//!
//! # The SLM
//! [`slm_tradeoff`] reports grid size and BDF tolerance against cost, each case with
//! its own flux scheme (`numerics.scheme`, column `scheme`), by calling
//! [`crate::slm::bench::bench_case`] (error against a 4× refined, tighter-tolerance
//! TVD reference; deterministic, so no noise) and marks its Pareto front. Cases of
//! both schemes may be passed together (the Pareto front is per case name);
//! `heapseg slm bench` runs both schemes on Tables 6 and 7.

use crate::analysis::ensemble::{self, EnsembleSummary};
use crate::analysis::equivalence::{Comparison, Verdict};
use crate::analysis::stats::MeanCi;
use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::output::plot::PALETTE;
use crate::output::{ensure_dir, write_atomic, write_json};
use crate::scene::{self, Override, Scene};
use indicatif::ProgressBar;
use plotters::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The scene of the built-in default sweep: the CI-scale repose slot (a full sweep of
/// the report-scale `repose-slot` at 1e9 Pa is hours).
pub const DEFAULT_SCENE: &str = "repose-slot-ci";

/// Friendly keys and what they set.
pub const ALIASES: &[(&str, &str)] = &[
    (
        "modulus",
        "Young's modulus of every material, Pa (a material given by shear_modulus gets G = E/(2(1+ν)))",
    ),
    ("dt", "run.time_step_fraction"),
    ("skin", "run.skin"),
    (
        "pour",
        "feed.stop, s, with run.duration moved by the same amount (the heap size)",
    ),
    (
        "mu_r",
        "rolling friction of the coarse material with itself (the Table 3 parameter)",
    ),
    (
        "rolling_model",
        "rolling_model of every pair with rolling friction",
    ),
];

/// One swept key and its values (as typed).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Axis {
    pub key: String,
    pub values: Vec<String>,
}

impl Axis {
    /// Parse `KEY=V1,V2,...`.
    pub fn parse(s: &str) -> Result<Self> {
        let (k, v) = s.split_once('=').ok_or_else(|| {
            Error::Input(format!(
                "--vary {s}: expected KEY=V1,V2,..., e.g. modulus=1e6,1e7"
            ))
        })?;
        let key = k.trim().to_string();
        let values: Vec<String> = v
            .split(',')
            .map(|x| x.trim().to_string())
            .filter(|x| !x.is_empty())
            .collect();
        if key.is_empty() || values.is_empty() {
            return Err(Error::Input(format!(
                "--vary {s}: needs a key and at least one value"
            )));
        }
        Ok(Self { key, values })
    }
}

/// The built-in default sweep (one key at a time around the scene's own setting).
pub fn default_axes() -> Vec<Axis> {
    vec![
        Axis {
            key: "modulus".into(),
            values: ["1e6", "1e7", "1e8", "1e9"].map(String::from).to_vec(),
        },
        Axis {
            key: "dt".into(),
            values: ["0.05", "0.1", "0.2", "0.4", "0.8"]
                .map(String::from)
                .to_vec(),
        },
    ]
}

/// Which value of a key is the most faithful.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Faithful {
    Largest,
    Smallest,
    /// This value (as typed).
    Value(String),
}

/// The rule for `key` (see the module docs).
pub fn faithful_rule(key: &str) -> Option<Faithful> {
    let k = key.to_ascii_lowercase();
    let largest = k == "modulus"
        || k.ends_with("youngs_modulus")
        || k.ends_with("shear_modulus")
        || ["skin", "run.skin", "pour", "feed.stop", "run.duration"].contains(&k.as_str());
    if largest {
        Some(Faithful::Largest)
    } else if ["dt", "run.time_step_fraction", "run.time_step"].contains(&k.as_str()) {
        Some(Faithful::Smallest)
    } else if k == "dimension" {
        Some(Faithful::Value("3".into()))
    } else {
        None
    }
}

fn num(v: &toml::Value) -> Option<f64> {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

fn parse_value(key: &str, v: &str) -> Result<toml::Value> {
    Ok(scene::parse_overrides(&[format!("{key}={v}")])?
        .remove(0)
        .value)
}

/// The overrides one `key = value` stands for on `base` (aliases expanded).
pub fn expand(base: &Scene, key: &str, value: &str) -> Result<Vec<Override>> {
    let v = parse_value(key, value)?;
    let need_num = |what: &str| {
        num(&v)
            .ok_or_else(|| Error::Input(format!("--vary {key}={value}: {what} must be a number")))
    };
    let ov = |path: String, value: toml::Value| Override { path, value };
    Ok(match key {
        "modulus" => {
            let e = need_num("the modulus")?;
            base.materials
                .iter()
                .map(|m| {
                    if m.youngs_modulus.is_none() && m.shear_modulus.is_some() {
                        let g = e / (2.0 * (1.0 + m.poisson_ratio));
                        ov(
                            format!("materials.{}.shear_modulus", m.name),
                            toml::Value::Float(g),
                        )
                    } else {
                        ov(
                            format!("materials.{}.youngs_modulus", m.name),
                            toml::Value::Float(e),
                        )
                    }
                })
                .collect()
        }
        "dt" => {
            if base.run.time_step.is_some() {
                return Err(Error::Input(format!(
                    "--vary dt: scene {} gives run.time_step (s); vary run.time_step instead",
                    base.name
                )));
            }
            vec![ov(
                "run.time_step_fraction".into(),
                toml::Value::Float(need_num("dt")?),
            )]
        }
        "skin" => vec![ov("run.skin".into(), toml::Value::Float(need_num("skin")?))],
        "pour" => {
            let stop = need_num("pour")?;
            let f = base.feed.as_ref().ok_or_else(|| {
                Error::Input(format!("--vary pour: scene {} has no feed", base.name))
            })?;
            let tail = base.run.duration - f.stop_time(&base.run);
            vec![
                ov("feed.stop".into(), toml::Value::Float(stop)),
                ov(
                    "run.duration".into(),
                    toml::Value::Float(stop + tail.max(0.0)),
                ),
            ]
        }
        "mu_r" => vec![
            ensemble::rolling_override(base, need_num("mu_r")?).ok_or_else(|| {
                Error::Input(format!("--vary mu_r: scene {} has no species", base.name))
            })?,
        ],
        "rolling_model" => base
            .pairs
            .iter()
            .filter(|p| p.rolling_friction != 0.0)
            .map(|p| {
                ov(
                    format!("pairs.{}/{}.rolling_model", p.materials[0], p.materials[1]),
                    v.clone(),
                )
            })
            .collect(),
        _ => vec![ov(key.to_string(), v)],
    })
}

/// One setting of the sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Setting {
    /// The key (one at a time) or "grid".
    pub group: String,
    /// `key=value[, key=value]`.
    pub label: String,
    pub values: Vec<(String, String)>,
    /// The most faithful setting of its group (the in-sweep reference).
    pub reference: bool,
}

/// How the settings are formed from several keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Mode {
    /// Every combination.
    Grid,
    /// Each key alone, the others at the scene's own value.
    OneAtATime,
}

/// The cost axis of the Pareto front.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Cost {
    /// Σ over steps of the particle count, per run (exact).
    #[default]
    ParticleSteps,
    /// Time steps per run (exact).
    Steps,
    /// Wall time per run (follows the machine and its load).
    WallTime,
}

impl Cost {
    /// The cost of a measured row.
    pub fn of(self, m: &Measured) -> f64 {
        match self {
            Cost::ParticleSteps => m.particle_steps_per_run,
            Cost::Steps => m.steps_per_run,
            Cost::WallTime => m.wall_time_per_run_s,
        }
    }
    /// Axis label of the plot (log10 of the cost).
    pub fn label(self) -> &'static str {
        match self {
            Cost::ParticleSteps => "log10 particle-steps per run",
            Cost::Steps => "log10 steps per run",
            Cost::WallTime => "log10 wall time per run [s]",
        }
    }
}

/// Options of a DEM sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    pub seeds: usize,
    pub out: PathBuf,
    pub threads: Option<usize>,
    /// Runs at a time (1 keeps each run's wall time free of the others' load).
    pub jobs: usize,
    pub mode: Mode,
    /// `--faithful KEY=VALUE`: the reference value of a key, overriding the rule.
    pub faithful: Vec<(String, String)>,
    /// A stored reference to compare every row with (else the in-sweep reference).
    pub reference: Option<Reference>,
    /// Equivalence margins (verify's).
    pub margins: crate::verify::Margins,
    /// The cost axis of the Pareto front.
    pub cost: Cost,
}

/// A stored reference summary.
#[derive(Debug, Clone, Serialize)]
pub struct Reference {
    pub source: String,
    pub summary: EnsembleSummary,
    pub mean_overlap: Option<MeanCi>,
}

/// Read `--reference PATH` for a sweep of `scene`: a `verify` stored reference of frames
/// (its directory or its `provenance.json`: the frames re-analysed against `scene`, so
/// the hash of the scene they ran must match), else [`read_reference`].
pub fn read_reference_for(path: &Path, scene: &Scene) -> Result<Reference> {
    use crate::verify::reference::{self as stored, PROVENANCE_FILE};
    let prov = if path.is_dir() {
        path.join(PROVENANCE_FILE)
    } else {
        path.to_path_buf()
    };
    if prov.file_name().is_some_and(|n| n == PROVENANCE_FILE) {
        let p = stored::read_provenance(&prov)?;
        let dir = prov.parent().unwrap_or(Path::new("."));
        if p.scene_hash != scene.content_hash() {
            return Err(Error::Input(format!(
                "--reference {}: made from another scene (hash {}, this sweep's base scene is {}); give a reference of the base scene",
                prov.display(),
                p.scene_hash,
                scene.content_hash()
            )));
        }
        let runs = stored::load(dir, &p, scene)?;
        return Ok(Reference {
            source: format!(
                "{} ({} {}, re-analysed)",
                dir.display(),
                p.engine,
                p.engine_version
            ),
            summary: ensemble::summarize(&runs),
            mean_overlap: None,
        });
    }
    read_reference(path)
}

/// Read `--reference FILE`: an ensemble summary, a `verify` stored reference, or a
/// tradeoff `summary.json` (the last two hold it under `summary`).
pub fn read_reference(path: &Path) -> Result<Reference> {
    let text = crate::error::read_text(path)?;
    let bad = |e: serde_json::Error| {
        Error::Input(format!(
            "--reference {}: not an ensemble summary (or a file holding one under \"summary\"): {e}",
            path.display()
        ))
    };
    let v: serde_json::Value = serde_json::from_str(&text).map_err(bad)?;
    let (summary, overlap) = match v.get("summary") {
        Some(s) => (s.clone(), v.get("mean_overlap").cloned()),
        None => (v, None),
    };
    let summary: EnsembleSummary = serde_json::from_value(summary).map_err(bad)?;
    let problems = summary.problems();
    if !problems.is_empty() {
        return Err(Error::Invalid {
            file: format!("--reference {}", path.display()),
            problems,
        });
    }
    let mean_overlap = overlap.and_then(|o| serde_json::from_value(o).ok());
    Ok(Reference {
        source: path.display().to_string(),
        summary,
        mean_overlap,
    })
}

/// Index of the most faithful value of `axis` on `base`.
fn faithful_index(base: &Scene, axis: &Axis, explicit: &[(String, String)]) -> Result<usize> {
    let find = |want: &str| {
        let w = parse_value(&axis.key, want).ok();
        axis.values.iter().position(|v| {
            v == want
                || match (&w, parse_value(&axis.key, v).ok()) {
                    (Some(a), Some(b)) => match (num(a), num(&b)) {
                        (Some(x), Some(y)) => x == y,
                        _ => *a == b,
                    },
                    _ => false,
                }
        })
    };
    if let Some((_, want)) = explicit.iter().find(|(k, _)| *k == axis.key) {
        return find(want).ok_or_else(|| {
            Error::Input(format!(
                "--faithful {}={want}: not one of the swept values {}",
                axis.key,
                axis.values.join(",")
            ))
        });
    }
    let nums: Vec<Option<f64>> = axis
        .values
        .iter()
        .map(|v| parse_value(&axis.key, v).ok().as_ref().and_then(num))
        .collect();
    let extreme = |largest: bool| {
        let mut best: Option<(usize, f64)> = None;
        for (i, n) in nums.iter().enumerate() {
            if let Some(x) = *n {
                let better = match best {
                    None => true,
                    Some((_, b)) => (largest && x > b) || (!largest && x < b),
                };
                if better {
                    best = Some((i, x));
                }
            }
        }
        best.map(|b| b.0)
    };
    let by_rule = match faithful_rule(&axis.key) {
        Some(Faithful::Largest) => extreme(true),
        Some(Faithful::Smallest) => extreme(false),
        Some(Faithful::Value(v)) => find(&v),
        None => None,
    };
    if let Some(i) = by_rule {
        return Ok(i);
    }
    // No rule (or no value fits it): the scene's own value when listed, else the first.
    let base_hash = base.content_hash();
    for (i, v) in axis.values.iter().enumerate() {
        if let Ok(ov) = expand(base, &axis.key, v)
            && let Ok(s) = scene::load_str(&base.to_toml(), &base.name, &ov)
            && s.content_hash() == base_hash
        {
            return Ok(i);
        }
    }
    Ok(0)
}

/// The settings of a sweep, in order (group by group).
pub fn settings(base: &Scene, axes: &[Axis], opts: &SweepOptions) -> Result<Vec<Setting>> {
    if axes.is_empty() {
        return Err(Error::Input("tradeoff: nothing to vary".into()));
    }
    for (i, a) in axes.iter().enumerate() {
        if axes[..i].iter().any(|b| b.key == a.key) {
            return Err(Error::Input(format!("--vary {}: given twice", a.key)));
        }
    }
    let mut fi = Vec::new();
    for a in axes {
        fi.push(faithful_index(base, a, &opts.faithful)?);
    }
    let in_sweep_ref = opts.reference.is_none();
    let mut out = Vec::new();
    match opts.mode {
        Mode::OneAtATime => {
            for (a, &f) in axes.iter().zip(&fi) {
                for (i, v) in a.values.iter().enumerate() {
                    out.push(Setting {
                        group: a.key.clone(),
                        label: format!("{}={v}", a.key),
                        values: vec![(a.key.clone(), v.clone())],
                        reference: in_sweep_ref && i == f,
                    });
                }
            }
        }
        Mode::Grid => {
            let mut idx = vec![0usize; axes.len()];
            loop {
                let values: Vec<(String, String)> = axes
                    .iter()
                    .zip(&idx)
                    .map(|(a, &i)| (a.key.clone(), a.values[i].clone()))
                    .collect();
                out.push(Setting {
                    group: "grid".into(),
                    label: values
                        .iter()
                        .map(|(k, v)| format!("{k}={v}"))
                        .collect::<Vec<_>>()
                        .join(", "),
                    values,
                    reference: in_sweep_ref && idx == fi,
                });
                let mut k = axes.len();
                loop {
                    if k == 0 {
                        return Ok(out);
                    }
                    k -= 1;
                    idx[k] += 1;
                    if idx[k] < axes[k].values.len() {
                        break;
                    }
                    idx[k] = 0;
                }
            }
        }
    }
    Ok(out)
}

/// How a setting ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", content = "message", rename_all = "kebab-case")]
pub enum Status {
    Ok,
    /// Not run: the DEM (time step above critical) or the validator refused the scene.
    Refused(String),
    /// Ran and failed (went unstable).
    Failed(String),
}

impl Status {
    pub fn describe(&self) -> String {
        match self {
            Status::Ok => "ok".into(),
            Status::Refused(m) => format!("refused: {m}"),
            Status::Failed(m) => format!("failed: {m}"),
        }
    }
}

/// What one setting measured.
#[derive(Debug, Clone, Serialize)]
pub struct Measured {
    #[serde(flatten)]
    pub status: Status,
    pub scene_hash: String,
    pub runs: usize,
    pub wall_time_per_run_s: f64,
    pub particle_steps_per_s: f64,
    /// Mean over runs of Σ over steps of the particle count (recovered exactly from
    /// each run's particle-steps per second × its wall time, rounded).
    pub particle_steps_per_run: f64,
    pub steps_per_run: f64,
    pub particles: f64,
    pub time_step_s: f64,
    pub summary: Option<EnsembleSummary>,
    /// Mean overlap of touching particle pairs in the final heap / smaller radius.
    pub mean_overlap: Option<MeanCi>,
    /// Largest such overlap over all runs.
    pub max_overlap: Option<f64>,
}

/// Difference of one metric from the reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Diff {
    /// |m − m_ref| (for the profile: the mean over the boxes).
    pub error: f64,
    /// Combined 95 % half-width √(CI² + CI_ref²), for display.
    pub noise: f64,
    /// m − m_ref with its intervals, margin and verdict (for the profile: the verdict
    /// over the boxes, [`combine`], and the seeds that would decide the slowest box).
    pub comparison: Comparison,
}

fn diff(a: &MeanCi, r: &MeanCi, margin: f64) -> Option<Diff> {
    if !(a.mean.is_finite() && r.mean.is_finite()) {
        return None;
    }
    let error = (a.mean - r.mean).abs();
    let noise = (a.ci95.powi(2) + r.ci95.powi(2)).sqrt();
    Some(Diff {
        error,
        noise,
        comparison: crate::verify::compare_metric(Some(*a), Some(*r), margin),
    })
}

/// One verdict for several: `different` if any is, else `inconclusive` if any is, else
/// `not compared` if any is (or there are none), else `equivalent`; with the largest
/// seeds-to-decide of the inconclusive ones (None if one of them cannot be decided).
pub fn combine(cs: &[Comparison]) -> (Verdict, Option<usize>) {
    let has = |v: Verdict| cs.iter().any(|c| c.verdict == v);
    let verdict = if has(Verdict::Different) {
        Verdict::Different
    } else if has(Verdict::Inconclusive) {
        Verdict::Inconclusive
    } else if cs.is_empty() || has(Verdict::NotCompared) {
        Verdict::NotCompared
    } else {
        Verdict::Equivalent
    };
    let seeds = if verdict == Verdict::Inconclusive {
        cs.iter()
            .filter(|c| c.verdict == Verdict::Inconclusive)
            .map(|c| c.seeds_to_decide)
            .try_fold(0usize, |acc, n| n.map(|n| acc.max(n)))
    } else {
        None
    };
    (verdict, seeds)
}

/// Mean |Δ| over the boxes present in both profiles, with the mean combined CI, and the
/// boxes' verdicts combined.
fn profile_diff(a: &[Option<MeanCi>], r: &[Option<MeanCi>], margin: f64) -> Option<Diff> {
    let d: Vec<Diff> = a
        .iter()
        .zip(r)
        .filter_map(|(x, y)| diff(x.as_ref()?, y.as_ref()?, margin))
        .collect();
    if d.is_empty() {
        return None;
    }
    let n = d.len() as f64;
    let error = d.iter().map(|x| x.error).sum::<f64>() / n;
    let noise = d.iter().map(|x| x.noise).sum::<f64>() / n;
    let cs: Vec<Comparison> = d.iter().map(|x| x.comparison).collect();
    let (verdict, seeds_to_decide) = combine(&cs);
    let mean = |f: &dyn Fn(&Comparison) -> f64| cs.iter().map(f).sum::<f64>() / n;
    Some(Diff {
        error,
        noise,
        comparison: Comparison {
            difference: mean(&|c| c.difference),
            ci90: [f64::NAN; 2],
            ci95: [f64::NAN; 2],
            margin,
            verdict,
            seeds: cs[0].seeds,
            seeds_to_decide,
            seeds_to_decide_b: None,
            dof: f64::NAN,
            paired: false,
        },
    })
}

/// Errors of a row against the reference.
#[derive(Debug, Clone, Serialize)]
pub struct Errors {
    pub angle_deg: Option<Diff>,
    pub packing_fraction: Option<Diff>,
    pub segregation_index: Option<Diff>,
    pub fine_fraction_profile: Option<Diff>,
    /// Every compared metric's verdict combined ([`combine`]).
    pub verdict: Verdict,
    /// For an inconclusive row: seeds per setting that would decide every metric.
    pub seeds_to_decide: Option<usize>,
}

/// The metric the Pareto front and the plot use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Primary {
    AngleOfRepose,
    SegregationIndex,
}

impl Primary {
    fn name(self) -> &'static str {
        match self {
            Primary::AngleOfRepose => "angle of repose error (°)",
            Primary::SegregationIndex => "segregation index error",
        }
    }
    fn of(self, e: &Errors) -> Option<Diff> {
        match self {
            Primary::AngleOfRepose => e.angle_deg,
            Primary::SegregationIndex => e.segregation_index,
        }
    }
}

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub setting: Setting,
    pub measured: Measured,
    /// None for the reference row and for rows that did not run.
    pub errors: Option<Errors>,
    pub pareto: bool,
}

/// A finished sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub scene: String,
    pub base_scene_hash: String,
    pub seeds: usize,
    pub mode: Mode,
    pub axes: Vec<Axis>,
    /// "stored: FILE" or "most faithful setting of each group".
    pub reference: String,
    pub primary: Primary,
    /// The cost axis of the Pareto front.
    pub cost: Cost,
    pub rows: Vec<Row>,
}

/// Overlaps of touching sphere pairs in a frame, each divided by the smaller radius:
/// (mean, max, count). Cell grid of the largest diameter, so O(N).
pub fn overlaps(frame: &Frame) -> (f64, f64, usize) {
    let ps = &frame.particles;
    let rmax = ps.iter().map(|p| p.radius).fold(0.0, f64::max);
    if ps.len() < 2 || rmax <= 0.0 {
        return (f64::NAN, f64::NAN, 0);
    }
    let h = 2.0 * rmax;
    let cell = |x: [f64; 3]| -> [i64; 3] { x.map(|c| (c / h).floor() as i64) };
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, p) in ps.iter().enumerate() {
        grid.entry(cell(p.position)).or_default().push(i);
    }
    let (mut sum, mut max, mut n) = (0.0, 0.0f64, 0usize);
    for (i, p) in ps.iter().enumerate() {
        let c = cell(p.position);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else {
                        continue;
                    };
                    for &j in list {
                        if j <= i {
                            continue;
                        }
                        let q = &ps[j];
                        let d2: f64 = (0..3)
                            .map(|k| (p.position[k] - q.position[k]).powi(2))
                            .sum();
                        let s = p.radius + q.radius;
                        if d2 < s * s {
                            let o = (s - d2.sqrt()) / p.radius.min(q.radius);
                            sum += o;
                            max = max.max(o);
                            n += 1;
                        }
                    }
                }
            }
        }
    }
    if n == 0 {
        (0.0, 0.0, 0)
    } else {
        (sum / n as f64, max, n)
    }
}

fn slug(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "=.-_+".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn classify(e: Error) -> Status {
    if e.is_input() {
        Status::Refused(e.to_string())
    } else {
        Status::Failed(e.to_string())
    }
}

fn empty_measured(status: Status, hash: String) -> Measured {
    Measured {
        status,
        scene_hash: hash,
        runs: 0,
        wall_time_per_run_s: f64::NAN,
        particle_steps_per_s: f64::NAN,
        particle_steps_per_run: f64::NAN,
        steps_per_run: f64::NAN,
        particles: f64::NAN,
        time_step_s: f64::NAN,
        summary: None,
        mean_overlap: None,
        max_overlap: None,
    }
}

/// Build the scene of a setting. An unknown key (or enum value) is an error of the whole
/// sweep; a value the validator refuses is a refused row.
fn setting_scene(base: &Scene, s: &Setting) -> Result<std::result::Result<Scene, String>> {
    let mut ov = Vec::new();
    for (k, v) in &s.values {
        ov.extend(expand(base, k, v)?);
    }
    match scene::load_str(
        &base.to_toml(),
        &format!("{} [{}]", base.name, s.label),
        &ov,
    ) {
        Ok(sc) => Ok(Ok(sc)),
        Err(e @ Error::Input(_)) => Err(e),
        // A misspelt key or enum value is a mistake in the sweep, not a refused setting.
        Err(e)
            if {
                let m = e.to_string();
                m.contains(": unknown key") || m.contains("not a valid choice")
            } =>
        {
            Err(Error::Input(format!("--vary {}: {e}", s.label)))
        }
        Err(e) => Ok(Err(e.to_string())),
    }
}

/// Run one setting's ensemble.
fn measure(scene: &Scene, label: &str, opts: &SweepOptions, pb: &ProgressBar) -> Result<Measured> {
    let hash = scene.content_hash();
    if let Err(e) = crate::model::plan::checked_time_step(scene) {
        pb.inc(opts.seeds as u64);
        return Ok(empty_measured(classify(e), hash));
    }
    let dir = opts.out.join("runs").join(slug(label));
    let start = pb.position();
    let ens = crate::verify::ensemble::EnsembleOptions {
        jobs: opts.jobs.max(1),
        threads: opts.threads,
        reuse: true,
    };
    let runs = match crate::verify::ensemble::run_ensemble_with(
        crate::engines::Engine::Native,
        scene,
        opts.seeds,
        &dir,
        &ens,
        &mut |_| pb.inc(1),
    ) {
        Ok(r) => r,
        // SIGINT/SIGTERM: the sweep stops (finished runs are kept for the next call)
        Err(e @ crate::error::Error::Interrupted(_)) => return Err(e),
        Err(e) => {
            pb.set_position(start + opts.seeds as u64);
            return Ok(empty_measured(classify(e), hash));
        }
    };
    let sum = ensemble::summarize(&runs);
    let n = runs.len() as f64;
    let mut means = Vec::new();
    let mut max = 0.0f64;
    for r in &runs {
        let f = Frame::read_csv(dir.join(format!("seed-{}", r.seed)).join("final.csv"))?;
        let (m, x, _) = overlaps(&f);
        if m.is_finite() {
            means.push(m);
            max = max.max(x);
        }
    }
    let mean_overlap = (!means.is_empty()).then(|| MeanCi::of(&means, None));
    let measured = Measured {
        status: Status::Ok,
        scene_hash: hash.clone(),
        runs: runs.len(),
        wall_time_per_run_s: sum.wall_time_s / n,
        particle_steps_per_s: runs.iter().map(|r| r.run.particle_steps_per_s).sum::<f64>() / n,
        particle_steps_per_run: runs
            .iter()
            .map(|r| (r.run.particle_steps_per_s * r.run.wall_time_s).round())
            .sum::<f64>()
            / n,
        steps_per_run: runs.iter().map(|r| r.run.steps as f64).sum::<f64>() / n,
        particles: runs.iter().map(|r| r.run.particles as f64).sum::<f64>() / n,
        time_step_s: runs.first().map(|r| r.run.time_step_s).unwrap_or(f64::NAN),
        summary: Some(sum.clone()),
        mean_overlap,
        max_overlap: (!means.is_empty()).then_some(max),
    };
    write_json(
        dir.join("summary.json"),
        &serde_json::json!({
            "scene": scene.name,
            "setting": label,
            "scene_hash": hash,
            "seeds": runs.iter().map(|r| r.seed).collect::<Vec<_>>(),
            "summary": sum,
            "mean_overlap": measured.mean_overlap,
        }),
    )?;
    Ok(measured)
}

fn errors_against(
    m: &Measured,
    r: &EnsembleSummary,
    binary: bool,
    margins: &crate::verify::Margins,
) -> Option<Errors> {
    let s = m.summary.as_ref()?;
    let mut e = Errors {
        angle_deg: diff(
            &s.angle_deg,
            &r.angle_deg,
            margins.of("angle_of_repose_deg"),
        ),
        packing_fraction: diff(
            &s.packing_fraction,
            &r.packing_fraction,
            margins.of("packing_fraction"),
        ),
        segregation_index: None,
        fine_fraction_profile: None,
        verdict: Verdict::NotCompared,
        seeds_to_decide: None,
    };
    if binary {
        e.segregation_index = match (&s.segregation_index, &r.segregation_index) {
            (Some(a), Some(b)) => diff(a, b, margins.of("segregation_index")),
            _ => None,
        };
        e.fine_fraction_profile = profile_diff(
            &s.fine_fraction,
            &r.fine_fraction,
            margins.of("fine_fraction"),
        );
    }
    let all: Vec<Comparison> = [
        e.angle_deg,
        e.packing_fraction,
        e.segregation_index,
        e.fine_fraction_profile,
    ]
    .iter()
    .flatten()
    .map(|d| d.comparison)
    .collect();
    (e.verdict, e.seeds_to_decide) = combine(&all);
    Some(e)
}

/// Mark the Pareto front of each group (see the module docs).
fn mark_pareto(rows: &mut [Row], primary: Primary, cost: Cost) {
    let key = |r: &Row| -> Option<(f64, f64)> {
        let e = primary.of(r.errors.as_ref()?)?;
        let c = cost.of(&r.measured);
        (c.is_finite() && e.error.is_finite()).then_some((c, e.error))
    };
    let pts: Vec<(String, Option<(f64, f64)>)> = rows
        .iter()
        .map(|r| (r.setting.group.clone(), key(r)))
        .collect();
    for (i, r) in rows.iter_mut().enumerate() {
        let Some((c, e)) = pts[i].1 else { continue };
        let dominated = pts.iter().enumerate().any(|(j, (g, p))| {
            j != i
                && *g == pts[i].0
                && p.is_some_and(|(cj, ej)| cj <= c && ej <= e && (cj < c || ej < e))
        });
        r.pareto = !dominated;
    }
}

/// Run a DEM sweep on `base`. `pb` counts runs (length: settings × seeds is set here).
pub fn run_sweep(
    base: &Scene,
    axes: &[Axis],
    opts: &SweepOptions,
    pb: &ProgressBar,
) -> Result<Report> {
    if opts.seeds == 0 {
        return Err(Error::Input("--seeds must be at least 1".into()));
    }
    let sets = settings(base, axes, opts)?;
    // Build every scene first (a bad key fails before anything runs); equal scenes run once.
    let mut scenes = Vec::new();
    let mut unique: Vec<String> = Vec::new();
    for s in &sets {
        let sc = setting_scene(base, s)?;
        if let Ok(x) = &sc {
            let h = x.content_hash();
            if !unique.contains(&h) {
                unique.push(h);
            }
        } else {
            unique.push(format!("invalid {}", s.label));
        }
        scenes.push(sc);
    }
    ensure_dir(&opts.out)?;
    pb.set_length((unique.len() * opts.seeds) as u64);
    let mut done: HashMap<String, Measured> = HashMap::new();
    let mut measured = Vec::new();
    for (s, sc) in sets.iter().zip(&scenes) {
        let m = match sc {
            Err(msg) => {
                pb.inc(opts.seeds as u64);
                empty_measured(Status::Refused(msg.clone()), String::new())
            }
            Ok(sc) => {
                let h = sc.content_hash();
                if let Some(m) = done.get(&h) {
                    m.clone()
                } else {
                    pb.set_message(s.label.clone());
                    let m = measure(sc, &s.label, opts, pb)?;
                    done.insert(h, m.clone());
                    m
                }
            }
        };
        measured.push(m);
    }
    // References per group.
    let stored = opts.reference.as_ref().map(|r| r.summary.clone());
    let binary = |r: &EnsembleSummary| r.segregation_index.is_some();
    let mut ref_of: HashMap<String, Option<EnsembleSummary>> = HashMap::new();
    for (s, m) in sets.iter().zip(&measured) {
        if s.reference {
            ref_of.insert(s.group.clone(), m.summary.clone());
        }
    }
    let any_binary = stored.iter().chain(ref_of.values().flatten()).any(binary);
    let primary = if any_binary {
        Primary::SegregationIndex
    } else {
        Primary::AngleOfRepose
    };
    let mut rows: Vec<Row> = sets
        .into_iter()
        .zip(measured)
        .map(|(s, m)| {
            let r = match &stored {
                Some(r) => Some(r.clone()),
                None => ref_of.get(&s.group).cloned().flatten(),
            };
            let errors = if s.reference {
                None
            } else {
                r.and_then(|r| errors_against(&m, &r, binary(&r), &opts.margins))
            };
            Row {
                setting: s,
                measured: m,
                errors,
                pareto: false,
            }
        })
        .collect();
    mark_pareto(&mut rows, primary, opts.cost);
    Ok(Report {
        scene: base.name.clone(),
        base_scene_hash: base.content_hash(),
        seeds: opts.seeds,
        mode: opts.mode,
        axes: axes.to_vec(),
        reference: match &opts.reference {
            Some(r) => format!("stored: {}", r.source),
            None => "most faithful setting of each group".into(),
        },
        primary,
        cost: opts.cost,
        rows,
    })
}

fn f(v: f64, prec: usize) -> String {
    if v.is_finite() {
        format!("{v:.prec$}")
    } else {
        "—".into()
    }
}

fn ci(m: Option<&MeanCi>, prec: usize) -> String {
    match m {
        Some(m) if m.mean.is_finite() => {
            if m.ci95.is_finite() {
                format!("{} ± {}", f(m.mean, prec), f(m.ci95, prec))
            } else {
                f(m.mean, prec)
            }
        }
        _ => "—".into(),
    }
}

fn dcell(d: Option<Diff>, prec: usize) -> String {
    match d {
        Some(d) => {
            let v = verdict_word(d.comparison.verdict);
            if d.noise.is_finite() {
                format!("{} (noise {}, {v})", f(d.error, prec), f(d.noise, prec))
            } else {
                format!("{} ({v})", f(d.error, prec))
            }
        }
        None => "—".into(),
    }
}

fn verdict_word(v: Verdict) -> &'static str {
    match v {
        Verdict::Equivalent => "equivalent",
        Verdict::Different => "**different**",
        Verdict::Inconclusive => "inconclusive",
        Verdict::NotCompared => "not compared",
    }
}

fn verdict_cell(r: &Row) -> String {
    if r.setting.reference {
        return "reference".into();
    }
    match r.errors.as_ref() {
        Some(e) => match (e.verdict, e.seeds_to_decide) {
            (Verdict::Inconclusive, Some(n)) => format!("inconclusive ({n} seeds would decide)"),
            (Verdict::Inconclusive, None) => "inconclusive (> 1000 seeds)".into(),
            (v, _) => verdict_word(v).into(),
        },
        None => "—".into(),
    }
}

fn binary_report(rep: &Report) -> bool {
    rep.primary == Primary::SegregationIndex
}

/// The Markdown table of a sweep.
pub fn markdown(rep: &Report) -> String {
    let bin = binary_report(rep);
    let mut md = format!(
        "# Speed against accuracy: {} (native DEM)\n\n{} seed{} per setting, {}; reference: {}. Error = |metric − reference|, noise = combined 95 % CI √(CI² + CI_ref²). Verdict per metric and per row as in `verify`: the 90 % CI of (metric − reference) inside ±margin is equivalent, entirely outside different, else inconclusive (with the seeds per setting that would decide); a row is different if any metric is. Pareto cost: {}. Wall time per run depends on the machine and its load; particle-steps compare across machines. Overlap: mean over touching pairs of the final heap, % of the smaller radius.\n\n",
        rep.scene,
        rep.seeds,
        if rep.seeds == 1 { "" } else { "s" },
        match rep.mode {
            Mode::Grid => "full grid",
            Mode::OneAtATime => "one key at a time around the scene's own setting",
        },
        rep.reference,
        match rep.cost {
            Cost::ParticleSteps => "particle-steps per run",
            Cost::Steps => "steps per run",
            Cost::WallTime => "wall time per run",
        }
    );
    let mut head = String::from(
        "| setting | status | wall/run [s] | steps/run | particle-steps/s | angle [°] | angle error [°] | packing | packing error | mean overlap [%] |",
    );
    let mut rule = String::from("|---|---|---|---|---|---|---|---|---|---|");
    if bin {
        head.push_str(" seg. index | index error | profile error |");
        rule.push_str("---|---|---|");
    }
    head.push_str(" verdict | Pareto |");
    rule.push_str("---|---|");
    let _ = writeln!(md, "{head}\n{rule}");
    for r in &rep.rows {
        let m = &r.measured;
        let s = m.summary.as_ref();
        let e = r.errors.as_ref();
        let status = match &m.status {
            Status::Ok => format!("ok ({} runs)", m.runs),
            other => other.describe().replace('|', "\\|"),
        };
        let overlap = m.mean_overlap.map(|o| MeanCi {
            mean: 100.0 * o.mean,
            ci95: 100.0 * o.ci95,
            ..o
        });
        let _ = write!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.setting.label,
            status,
            f(m.wall_time_per_run_s, 1),
            f(m.steps_per_run, 0),
            if m.particle_steps_per_s.is_finite() {
                format!("{:.2e}", m.particle_steps_per_s)
            } else {
                "—".into()
            },
            ci(s.map(|s| &s.angle_deg), 2),
            dcell(e.and_then(|e| e.angle_deg), 2),
            ci(s.map(|s| &s.packing_fraction), 3),
            dcell(e.and_then(|e| e.packing_fraction), 3),
            ci(overlap.as_ref(), 2),
        );
        if bin {
            let _ = write!(
                md,
                " {} | {} | {} |",
                ci(s.and_then(|s| s.segregation_index.as_ref()), 3),
                dcell(e.and_then(|e| e.segregation_index), 3),
                dcell(e.and_then(|e| e.fine_fraction_profile), 3),
            );
        }
        let _ = writeln!(
            md,
            " {} | {} |",
            verdict_cell(r),
            if r.pareto { "◆" } else { "" }
        );
    }
    md
}

fn opt(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:?}"),
        _ => String::new(),
    }
}

/// The CSV of a sweep (one row per setting, full precision).
pub fn csv(rep: &Report) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let io = |e: csv::Error| Error::Run(format!("tradeoff.csv: {e}"));
    w.write_record([
        "group",
        "setting",
        "status",
        "message",
        "reference",
        "runs",
        "wall_time_per_run_s",
        "particle_steps_per_s",
        "steps_per_run",
        "particles",
        "time_step_s",
        "angle_deg",
        "angle_ci95_deg",
        "angle_error_deg",
        "angle_noise_deg",
        "packing_fraction",
        "packing_ci95",
        "packing_error",
        "packing_noise",
        "segregation_index",
        "segregation_ci95",
        "segregation_error",
        "segregation_noise",
        "profile_error",
        "profile_noise",
        "mean_overlap",
        "mean_overlap_ci95",
        "max_overlap",
        "particle_steps_per_run",
        "angle_difference_ci90_lo",
        "angle_difference_ci90_hi",
        "angle_verdict",
        "packing_verdict",
        "segregation_verdict",
        "profile_verdict",
        "verdict",
        "seeds_to_decide",
        "pareto",
    ])
    .map_err(io)?;
    for r in &rep.rows {
        let m = &r.measured;
        let s = m.summary.as_ref();
        let e = r.errors.as_ref();
        let (status, message) = match &m.status {
            Status::Ok => ("ok", String::new()),
            Status::Refused(x) => ("refused", x.clone()),
            Status::Failed(x) => ("failed", x.clone()),
        };
        let d = |x: Option<Diff>| (opt(x.map(|d| d.error)), opt(x.map(|d| d.noise)));
        let v = |x: Option<Diff>| {
            x.map(|d| d.comparison.verdict.as_str().to_string())
                .unwrap_or_default()
        };
        let (ae, an) = d(e.and_then(|e| e.angle_deg));
        let (pe, pn) = d(e.and_then(|e| e.packing_fraction));
        let (se, sn) = d(e.and_then(|e| e.segregation_index));
        let (fe, fnz) = d(e.and_then(|e| e.fine_fraction_profile));
        let seg = s.and_then(|s| s.segregation_index);
        w.write_record([
            r.setting.group.clone(),
            r.setting.label.clone(),
            status.to_string(),
            message,
            r.setting.reference.to_string(),
            m.runs.to_string(),
            opt(Some(m.wall_time_per_run_s)),
            opt(Some(m.particle_steps_per_s)),
            opt(Some(m.steps_per_run)),
            opt(Some(m.particles)),
            opt(Some(m.time_step_s)),
            opt(s.map(|s| s.angle_deg.mean)),
            opt(s.map(|s| s.angle_deg.ci95)),
            ae,
            an,
            opt(s.map(|s| s.packing_fraction.mean)),
            opt(s.map(|s| s.packing_fraction.ci95)),
            pe,
            pn,
            opt(seg.map(|x| x.mean)),
            opt(seg.map(|x| x.ci95)),
            se,
            sn,
            fe,
            fnz,
            opt(m.mean_overlap.map(|o| o.mean)),
            opt(m.mean_overlap.map(|o| o.ci95)),
            opt(m.max_overlap),
            opt(Some(m.particle_steps_per_run)),
            opt(e.and_then(|e| e.angle_deg).map(|d| d.comparison.ci90[0])),
            opt(e.and_then(|e| e.angle_deg).map(|d| d.comparison.ci90[1])),
            v(e.and_then(|e| e.angle_deg)),
            v(e.and_then(|e| e.packing_fraction)),
            v(e.and_then(|e| e.segregation_index)),
            v(e.and_then(|e| e.fine_fraction_profile)),
            e.map(|e| e.verdict.as_str().to_string())
                .unwrap_or_default(),
            e.and_then(|e| e.seeds_to_decide)
                .map(|n| n.to_string())
                .unwrap_or_default(),
            r.pareto.to_string(),
        ])
        .map_err(io)?;
    }
    w.into_inner()
        .map_err(|e| Error::Run(format!("tradeoff.csv: {e}")))
}

/// One labelled point of an error–cost plot.
#[derive(Debug, Clone)]
pub struct PlotPoint {
    pub label: String,
    pub cost: f64,
    pub error: f64,
    /// Drawn filled: the row is equivalent to its reference.
    pub equivalent: bool,
    pub pareto: bool,
}

/// Error against log10 cost, one colour per group, each point labelled; filled points
/// are equivalent to their reference, the dashed line joins each group's Pareto front.
pub fn pareto_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    log_y: bool,
    groups: &[(String, Vec<PlotPoint>)],
) -> Result<()> {
    let y = |e: f64| if log_y { e.max(1e-16).log10() } else { e };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 600)).into_drawing_area();
        let err = |e: &dyn std::fmt::Display| {
            Error::Run(format!("{}: cannot draw plot: {e}", path.display()))
        };
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let all: Vec<(f64, f64)> = groups
            .iter()
            .flat_map(|g| g.1.iter())
            .filter(|p| p.cost > 0.0 && p.cost.is_finite() && p.error.is_finite())
            .map(|p| (p.cost.log10(), y(p.error)))
            .collect();
        let span = |v: &mut dyn Iterator<Item = f64>| {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for x in v {
                lo = lo.min(x);
                hi = hi.max(x);
            }
            if !lo.is_finite() {
                return (0.0, 1.0);
            }
            let pad = if hi - lo > 1e-12 {
                0.1 * (hi - lo)
            } else {
                0.5
            };
            (lo - pad, hi + pad)
        };
        let xr = span(&mut all.iter().map(|p| p.0));
        let yr = span(&mut all.iter().map(|p| p.1));
        let yr = if log_y { yr } else { (0.0, yr.1.max(1e-12)) };
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .draw()
            .map_err(|e| err(&e))?;
        for (gi, (name, pts)) in groups.iter().enumerate() {
            let color = PALETTE[gi % PALETTE.len()];
            let pts: Vec<&PlotPoint> = pts
                .iter()
                .filter(|p| p.cost > 0.0 && p.cost.is_finite() && p.error.is_finite())
                .collect();
            chart
                .draw_series(pts.iter().map(|p| {
                    let style = if p.equivalent {
                        color.filled()
                    } else {
                        color.stroke_width(2)
                    };
                    Circle::new((p.cost.log10(), y(p.error)), 5, style)
                }))
                .map_err(|e| err(&e))?
                .label(format!("{name} (filled: equivalent)"))
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, color.filled()));
            chart
                .draw_series(pts.iter().map(|p| {
                    Text::new(
                        p.label.clone(),
                        (p.cost.log10(), y(p.error)),
                        ("sans-serif", 13).into_font().color(&color),
                    )
                }))
                .map_err(|e| err(&e))?;
            let mut front: Vec<(f64, f64)> = pts
                .iter()
                .filter(|p| p.pareto)
                .map(|p| (p.cost.log10(), y(p.error)))
                .collect();
            front.sort_by(|a, b| a.0.total_cmp(&b.0));
            if !front.is_empty() {
                chart
                    .draw_series(DashedLineSeries::new(front, 6, 4, color.stroke_width(2)))
                    .map_err(|e| err(&e))?
                    .label(format!("{name}: Pareto front"))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    write_atomic(path, svg.as_bytes())
}

/// Write `tradeoff.csv`, `tradeoff.md`, `tradeoff.svg` and `tradeoff.json` into `dir`.
pub fn write_report(dir: &Path, rep: &Report) -> Result<()> {
    ensure_dir(dir)?;
    write_atomic(dir.join("tradeoff.csv"), &csv(rep)?)?;
    write_atomic(dir.join("tradeoff.md"), markdown(rep).as_bytes())?;
    write_json(dir.join("tradeoff.json"), rep)?;
    let mut groups: Vec<(String, Vec<PlotPoint>)> = Vec::new();
    for r in &rep.rows {
        let Some(d) = r.errors.as_ref().and_then(|e| rep.primary.of(e)) else {
            continue;
        };
        let p = PlotPoint {
            label: r
                .setting
                .values
                .iter()
                .map(|(k, v)| format!("{k}={v}"))
                .collect::<Vec<_>>()
                .join(","),
            cost: rep.cost.of(&r.measured),
            error: d.error,
            equivalent: r
                .errors
                .as_ref()
                .is_some_and(|e| e.verdict == Verdict::Equivalent),
            pareto: r.pareto,
        };
        match groups.iter_mut().find(|g| g.0 == r.setting.group) {
            Some(g) => g.1.push(p),
            None => groups.push((r.setting.group.clone(), vec![p])),
        }
    }
    pareto_plot(
        &dir.join("tradeoff.svg"),
        &format!(
            "{}: {} against cost (reference: {})",
            rep.scene,
            rep.primary.name(),
            if rep.reference.starts_with("stored") {
                "stored"
            } else {
                "most faithful setting"
            }
        ),
        rep.cost.label(),
        rep.primary.name(),
        false,
        &groups,
    )
}

/// One row of the SLM trade-off: a bench row and its place on the Pareto front.
#[derive(Debug, Clone, Serialize)]
pub struct SlmRow {
    #[serde(flatten)]
    pub row: crate::slm::bench::Row,
    pub pareto: bool,
}

/// The SLM's grid size × tolerance against cost for each `(name, params)` case, by
/// [`crate::slm::bench::bench_case`]; writes `tradeoff.csv`, `.md`, `.svg` into `dir`
/// and returns the Markdown.
pub fn slm_tradeoff(
    dir: &Path,
    cases: &[(String, crate::slm::SlmParams)],
    grids: &[usize],
    tols: &[f64],
) -> Result<String> {
    ensure_dir(dir)?;
    let mut grids = grids.to_vec();
    grids.sort_unstable();
    grids.dedup();
    let mut tols = tols.to_vec();
    tols.sort_by(|a, b| b.total_cmp(a));
    tols.dedup();
    if grids.is_empty()
        || tols.is_empty()
        || grids[0] == 0
        || tols.iter().any(|t| t.is_nan() || *t <= 0.0)
    {
        return Err(Error::Input(
            "--cells and --rtol need at least one positive value each".into(),
        ));
    }
    let mut rows: Vec<SlmRow> = Vec::new();
    for (name, p) in cases {
        for row in crate::slm::bench::bench_case(name, p, &grids, &tols)? {
            rows.push(SlmRow { row, pareto: false });
        }
    }
    let pts: Vec<(String, f64, f64)> = rows
        .iter()
        .map(|r| (r.row.case.clone(), r.row.wall_time_s, r.row.profile_error))
        .collect();
    for (i, r) in rows.iter_mut().enumerate() {
        let (g, c, e) = &pts[i];
        r.pareto = !pts
            .iter()
            .enumerate()
            .any(|(j, (gj, cj, ej))| j != i && gj == g && cj <= c && ej <= e && (cj < c || ej < e));
    }
    let mut csv = String::from(
        "case,cells,rtol,atol,profile_error,index_error,wall_time_s,time_ratio,steps,scheme,pareto\n",
    );
    let mut md = format!(
        "# Speed against accuracy: the SLM\n\nEach case with its own flux scheme (`numerics.scheme`; the presets use the default, upwind; `heapseg slm bench` runs both) against a reference per case: the TVD scheme on 4 × {} cells at rtol {:.0e} (`slm::bench`); the SLM is deterministic, so there is no ensemble noise. Time ratio: wall time over the fastest run of the case. ◆: Pareto front of the case (no other setting is both faster and more accurate in the profile).\n\n| case | scheme | cells | rtol | profile error (L1 rel.) | index error | wall [ms] | time ratio | steps | Pareto |\n|---|---|---|---|---|---|---|---|---|---|\n",
        grids.last().copied().unwrap_or(0),
        tols.iter().copied().fold(f64::INFINITY, f64::min) * 0.1
    );
    for r in &rows {
        let b = &r.row;
        let _ = writeln!(
            csv,
            "{},{},{:e},{:e},{:.6e},{:.6e},{:.6e},{:.3},{},{},{}",
            b.case,
            b.cells,
            b.rtol,
            b.atol,
            b.profile_error,
            b.index_error,
            b.wall_time_s,
            b.time_ratio,
            b.steps,
            b.scheme,
            r.pareto
        );
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:e} | {:.3e} | {:.3e} | {:.2} | {:.1} | {} | {} |",
            b.case,
            b.scheme,
            b.cells,
            b.rtol,
            b.profile_error,
            b.index_error,
            b.wall_time_s * 1e3,
            b.time_ratio,
            b.steps,
            if r.pareto { "◆" } else { "" }
        );
    }
    write_atomic(dir.join("tradeoff.csv"), csv.as_bytes())?;
    write_atomic(dir.join("tradeoff.md"), md.as_bytes())?;
    write_json(dir.join("tradeoff.json"), &rows)?;
    let mut groups: Vec<(String, Vec<PlotPoint>)> = Vec::new();
    for r in &rows {
        let p = PlotPoint {
            label: format!("{} {}/{:e}", r.row.scheme, r.row.cells, r.row.rtol),
            cost: r.row.wall_time_s,
            error: r.row.profile_error,
            equivalent: false,
            pareto: r.pareto,
        };
        match groups.iter_mut().find(|g| g.0 == r.row.case) {
            Some(g) => g.1.push(p),
            None => groups.push((r.row.case.clone(), vec![p])),
        }
    }
    pareto_plot(
        &dir.join("tradeoff.svg"),
        "SLM: fines-profile error against wall time (labels: scheme cells/rtol)",
        "log10 wall time [s]",
        "log10 relative L1 error of the fines profile",
        true,
        &groups,
    )?;
    Ok(md)
}
