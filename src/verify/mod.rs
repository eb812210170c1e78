//! Cross-code verification: the same scene on the native DEM, LIGGGHTS and YADE, each
//! as an ensemble over seeds, every final frame analysed by the same heap analysis, and
//! the metrics compared with a tolerance from the ensemble spread.
//!
//! # Agreement rule
//! For a metric with ensemble means m_a, m_b and 95 % confidence half-widths c_a, c_b,
//! the two codes agree when |m_a − m_b| ≤ max(√(c_a² + c_b²), floor): the first term is
//! the 95 % half-width of the difference of two independent means, the floor keeps a
//! difference smaller than the analysis' own resolution from being called a
//! disagreement. Floors: angle of repose 1.0°, segregation index 0.05, box fine fraction
//! 0.02, packing fraction 0.02. A metric with fewer than 2 seeds on either side has no
//! spread and is reported as "not compared" — a single chaotic DEM run proves nothing.
//!
//! # Stored references
//! `reference/<case>/<engine>/summary.json` holds an ensemble summary with the hash of
//! the scene it came from, the engine version, the seeds and the command; a
//! `PROVENANCE` file beside it says the same for people. A stored reference is used for
//! an external engine when its scene hash matches (unless `--live`); when it is missing
//! or stale and the engine is installed the engine runs live; otherwise the engine is
//! reported unavailable. Every row says whether its numbers were live or stored.

pub mod ensemble;

use crate::analysis::ensemble::{self as summary_of, EnsembleSummary};
use crate::analysis::stats::MeanCi;
use crate::engines::Engine;
use crate::error::{Error, Result};
use crate::scene::{self, Override, Scene};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One verification case: a labelled scene.
#[derive(Debug, Clone)]
pub struct Case {
    pub label: String,
    pub scene: Scene,
}

/// The built-in CI-scale set: repose-slot-ci at μr 0.1, 0.3, 0.5 and the reduced
/// segregation cases, all with the `epsd` rolling model — the one rolling resistance
/// all three codes implement (LIGGGHTS `epsd2`, YADE Mindlin `includeMoment`), so the
/// comparison tests the codes, not a model choice.
pub fn default_cases() -> Result<Vec<Case>> {
    let mut out = Vec::new();
    for mu in [0.1, 0.3, 0.5] {
        let mut ov = epsd_everywhere();
        ov.push(ov_of(
            "pairs.glass/glass.rolling_friction",
            toml::Value::Float(mu),
        ));
        out.push(Case {
            label: format!("repose-slot-ci-mu{mu}"),
            scene: scene::load_any("repose-slot-ci", &ov)?,
        });
    }
    for c in 1..=3 {
        let ov = epsd_everywhere();
        out.push(Case {
            label: format!("segregation-slot-case{c}-ci"),
            scene: scene::load_any(&format!("segregation-slot-case{c}-ci"), &ov)?,
        });
    }
    Ok(out)
}

/// The `epsd` rolling model on both glass pairs of the slot scenes.
fn epsd_everywhere() -> Vec<Override> {
    [
        "pairs.glass/glass.rolling_model",
        "pairs.glass/steel.rolling_model",
    ]
    .into_iter()
    .map(|p| ov_of(p, toml::Value::String("epsd".into())))
    .collect()
}

fn ov_of(path: &str, value: toml::Value) -> Override {
    Override {
        path: path.to_string(),
        value,
    }
}

/// Where an engine's numbers came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Source {
    Live,
    Stored,
    Unavailable,
}

/// One engine's ensemble on one case.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EngineOutcome {
    pub engine: Engine,
    pub version: String,
    pub source: Source,
    pub seeds: Vec<u64>,
    pub summary: Option<EnsembleSummary>,
    /// Model differences from heapseg's native model for this scene.
    pub notes: Vec<String>,
    /// Why there are no numbers (unavailable engine, failed run).
    pub error: Option<String>,
    /// True when the engine was there but its run or analysis failed (a verification
    /// failure, unlike an engine that is not installed).
    #[serde(default)]
    pub failed: bool,
}

/// A stored reference (`reference/<case>/<engine>/summary.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StoredReference {
    pub case: String,
    pub engine: Engine,
    pub engine_version: String,
    pub scene_hash: String,
    pub seeds: Vec<u64>,
    pub command: String,
    pub date: String,
    pub summary: EnsembleSummary,
}

/// Path of a stored reference.
pub fn reference_dir(root: &Path, case: &str, engine: Engine) -> PathBuf {
    root.join(case).join(engine.name())
}

/// Read a stored reference, if any.
pub fn read_reference(root: &Path, case: &str, engine: Engine) -> Result<Option<StoredReference>> {
    let p = reference_dir(root, case, engine).join("summary.json");
    if !p.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| Error::Parse {
            file: p.display().to_string(),
            line: e.line(),
            message: e.to_string(),
        })
}

/// Write a stored reference with its PROVENANCE file.
pub fn write_reference(root: &Path, r: &StoredReference) -> Result<()> {
    let dir = reference_dir(root, &r.case, r.engine);
    crate::output::write_json(dir.join("summary.json"), r)?;
    let prov = format!(
        "case: {}\nengine: {} {}\nscene hash: {}\nseeds: {:?}\ncommand: {}\ndate: {}\nmachine: {} ({} cores)\n",
        r.case,
        r.engine,
        r.engine_version,
        r.scene_hash,
        r.seeds,
        r.command,
        r.date,
        std::env::consts::ARCH,
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    );
    crate::output::write_atomic(dir.join("PROVENANCE"), prov.as_bytes())
}

/// Options of a verification.
#[derive(Debug, Clone)]
pub struct VerifyOptions {
    pub engines: Vec<Engine>,
    pub seeds: usize,
    /// Run external engines live even when a matching stored reference exists.
    pub live: bool,
    /// Root of the stored references (`reference/`).
    pub reference_root: PathBuf,
    /// Where the runs go.
    pub out: PathBuf,
    pub threads: Option<usize>,
    /// Overrides applied to one engine only (to show that verify can fail).
    pub perturb: Vec<(Engine, Override)>,
    /// Longest live ensemble of an external engine (estimated seconds, see
    /// [`live_cost_estimate_s`]) that verify starts on its own; None = no limit.
    pub live_budget_s: Option<f64>,
}

/// Estimated wall time (s) of an ensemble of `seeds` runs of `scene` on `engine`: the
/// particles the feed delivers (plus the initial ones) times the steps of the run, over
/// [`Engine::throughput_estimate`]. An upper bound when the run settles early.
pub fn live_cost_estimate_s(engine: Engine, scene: &Scene, seeds: usize) -> Option<f64> {
    let dt = scene.time_step()?;
    let steps = scene.run.duration / dt;
    let mut n = scene.particles.len() as f64;
    if let Some(f) = &scene.feed {
        let r = f.number_rates(scene)?;
        n += (r.coarse + r.fine) * (f.stop_time(&scene.run) - f.start).max(0.0);
    }
    Some(seeds as f64 * n * steps / engine.throughput_estimate())
}

/// Run (or load) one engine's ensemble for one case.
pub fn outcome(
    case: &Case,
    engine: Engine,
    o: &VerifyOptions,
    each: &mut dyn FnMut(),
) -> EngineOutcome {
    let mut scene = case.scene.clone();
    let pert: Vec<Override> = o
        .perturb
        .iter()
        .filter(|(e, _)| *e == engine)
        .map(|(_, ov)| ov.clone())
        .collect();
    let mut notes = engine.model_notes(&scene);
    if !pert.is_empty() {
        match scene::load_str(&scene.to_toml(), &case.label, &pert) {
            Ok(s) => {
                notes.push(format!(
                    "perturbed on purpose: {}",
                    pert.iter()
                        .map(|p| format!("{}={}", p.path, p.value))
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
                scene = s;
            }
            Err(e) => return unavailable(engine, notes, format!("bad --perturb: {e}")),
        }
    }
    let seeds: Vec<u64> = (0..o.seeds as u64).map(|k| scene.run.seed + k).collect();
    let hash = scene.content_hash();
    if engine.is_external() && !o.live {
        match read_reference(&o.reference_root, &case.label, engine) {
            Ok(Some(r)) if r.scene_hash == hash && r.seeds.len() >= o.seeds.min(r.seeds.len()) => {
                for _ in 0..o.seeds {
                    each();
                }
                return EngineOutcome {
                    engine,
                    version: r.engine_version,
                    source: Source::Stored,
                    seeds: r.seeds,
                    summary: Some(r.summary),
                    notes,
                    error: None,
                    failed: false,
                };
            }
            Ok(_) => {}
            Err(e) => notes.push(format!("stored reference unreadable: {e}")),
        }
    }
    if !engine.available() {
        return unavailable(
            engine,
            notes,
            format!("{engine} is not installed and no matching stored reference exists"),
        );
    }
    if engine.is_external()
        && let (Some(budget), Some(est)) = (
            o.live_budget_s,
            live_cost_estimate_s(engine, &scene, o.seeds),
        )
        && est > budget
    {
        return unavailable(
            engine,
            notes,
            format!(
                "no matching stored reference, and a live ensemble would take about {:.0} min \
                 (over --live-budget {budget:.0} s): run `heapseg reference regenerate {} \
                 --engines {engine}` once, or raise --live-budget",
                est / 60.0,
                case.label
            ),
        );
    }
    let dir = o.out.join(&case.label).join(engine.name());
    match ensemble::run_ensemble(engine, &scene, o.seeds, &dir, o.threads, &mut |_| each()) {
        Ok(runs) => EngineOutcome {
            engine,
            version: runs
                .first()
                .map(|r| r.run.engine_version.clone())
                .unwrap_or_default(),
            source: Source::Live,
            seeds,
            summary: Some(summary_of::summarize(&runs)),
            notes,
            error: None,
            failed: false,
        },
        Err(e) => EngineOutcome {
            failed: true,
            ..unavailable(engine, notes, format!("run failed: {e}"))
        },
    }
}

fn unavailable(engine: Engine, notes: Vec<String>, why: String) -> EngineOutcome {
    EngineOutcome {
        engine,
        version: String::new(),
        source: Source::Unavailable,
        seeds: Vec::new(),
        summary: None,
        notes,
        error: Some(why),
        failed: false,
    }
}

/// Verdict of one comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Agree,
    Disagree,
    NotCompared,
}

/// One row of the agreement table: one metric, one engine against native.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub case: String,
    pub metric: String,
    pub engine: Engine,
    pub source: Source,
    pub value: Option<MeanCi>,
    pub native: Option<MeanCi>,
    pub difference: Option<f64>,
    pub tolerance: Option<f64>,
    pub verdict: Verdict,
    pub note: String,
}

/// Floors of the agreement rule (see module docs).
pub fn floor_of(metric: &str) -> f64 {
    match metric {
        "angle_of_repose_deg" => 1.0,
        "segregation_index" => 0.05,
        // Packing fraction and every box's fine fraction.
        _ => 0.02,
    }
}

fn metrics_of(s: &EnsembleSummary) -> Vec<(String, Option<MeanCi>)> {
    let mut v = vec![
        ("angle_of_repose_deg".to_string(), Some(s.angle_deg)),
        ("packing_fraction".to_string(), Some(s.packing_fraction)),
    ];
    if let Some(is) = s.segregation_index {
        v.push(("segregation_index".into(), Some(is)));
        for (j, b) in s.fine_fraction.iter().enumerate() {
            v.push((format!("fine_fraction_box{:02}", j + 1), *b));
        }
    }
    v
}

/// Compare every engine's outcome with the native one (and list native itself).
pub fn compare(case: &str, outcomes: &[EngineOutcome]) -> Vec<Row> {
    let native = outcomes
        .iter()
        .find(|o| o.engine == Engine::Native)
        .and_then(|o| o.summary.as_ref());
    let native_metrics = native.map(metrics_of).unwrap_or_default();
    let mut rows = Vec::new();
    for o in outcomes {
        let note = o
            .error
            .clone()
            .into_iter()
            .chain(o.notes.iter().cloned())
            .collect::<Vec<_>>()
            .join("; ");
        let Some(sum) = &o.summary else {
            rows.push(Row {
                case: case.into(),
                metric: "*".into(),
                engine: o.engine,
                source: o.source.clone(),
                value: None,
                native: None,
                difference: None,
                tolerance: None,
                verdict: Verdict::NotCompared,
                note,
            });
            continue;
        };
        for (metric, val) in metrics_of(sum) {
            let nat = native_metrics
                .iter()
                .find(|(m, _)| *m == metric)
                .and_then(|(_, v)| *v);
            let (diff, tol, verdict) = if o.engine == Engine::Native {
                (None, None, Verdict::NotCompared)
            } else {
                match (val, nat) {
                    (Some(a), Some(b))
                        if a.n >= 2 && b.n >= 2 && a.ci95.is_finite() && b.ci95.is_finite() =>
                    {
                        let d = a.mean - b.mean;
                        let t = (a.ci95 * a.ci95 + b.ci95 * b.ci95)
                            .sqrt()
                            .max(floor_of(&metric));
                        (
                            Some(d),
                            Some(t),
                            if d.abs() <= t {
                                Verdict::Agree
                            } else {
                                Verdict::Disagree
                            },
                        )
                    }
                    (Some(a), Some(b)) => (Some(a.mean - b.mean), None, Verdict::NotCompared),
                    _ => (None, None, Verdict::NotCompared),
                }
            };
            rows.push(Row {
                case: case.into(),
                metric,
                engine: o.engine,
                source: o.source.clone(),
                value: val,
                native: nat,
                difference: diff,
                tolerance: tol,
                verdict,
                note: note.clone(),
            });
        }
    }
    rows
}

/// The agreement table as Markdown; values rounded so float noise does not churn
/// snapshots (3 significant decimals for fractions, 2 for degrees).
pub fn table_markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "| case | metric | engine | source | value (mean ± 95 % CI) | native | difference | tolerance | verdict | notes |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let fmt = |m: &str, v: f64| {
        if m.starts_with("angle") {
            format!("{v:.2}")
        } else {
            format!("{v:.3}")
        }
    };
    let mc = |m: &str, v: &Option<MeanCi>| match v {
        Some(x) if x.ci95.is_finite() => {
            format!("{} ± {} (n={})", fmt(m, x.mean), fmt(m, x.ci95), x.n)
        }
        Some(x) => format!("{} (n={})", fmt(m, x.mean), x.n),
        None => "—".into(),
    };
    for r in rows {
        if r.engine == Engine::Native {
            continue;
        }
        s.push_str(&format!(
            "| {} | {} | {} | {:?} | {} | {} | {} | {} | {} | {} |\n",
            r.case,
            r.metric,
            r.engine,
            r.source,
            mc(&r.metric, &r.value),
            mc(&r.metric, &r.native),
            r.difference
                .map(|d| fmt(&r.metric, d))
                .unwrap_or_else(|| "—".into()),
            r.tolerance
                .map(|d| fmt(&r.metric, d))
                .unwrap_or_else(|| "—".into()),
            match r.verdict {
                Verdict::Agree => "agree",
                Verdict::Disagree => "**DISAGREE**",
                Verdict::NotCompared => "not compared",
            },
            r.note
        ));
    }
    s
}
