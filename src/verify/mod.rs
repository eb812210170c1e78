//! Cross-code verification: the same scene on the native DEM, LIGGGHTS and YADE, each
//! as an ensemble over seeds, every final frame analysed by the same heap analysis, and
//! the metrics compared with a tolerance from the ensemble spread.
//!
//! # Verdicts: equivalence with a stated margin
//! Each metric has a margin m: the largest difference between two codes' ensemble means
//! that still counts as the same answer ([`DEFAULT_MARGINS`]: angle of repose 2°,
//! segregation index 0.05, every box's fine fraction 0.03, packing fraction 0.02;
//! `--margin METRIC=VALUE`). The difference of the means gets Welch's interval (Welch–
//! Satterthwaite degrees of freedom; [`crate::analysis::equivalence`]) and:
//! - `equivalent` when its 90 % CI lies inside ±m (two one-sided tests at 5 %);
//! - `different` when its 90 % CI lies entirely outside ±m;
//! - `inconclusive` otherwise, with the seeds per engine that would decide it at the
//!   measured spread;
//! - `not compared` with fewer than 2 seeds on a side, or no numbers: among them a
//!   scene the other code refuses ([`crate::engines::Engine::refuses`], e.g. LIGGGHTS
//!   3.8 and a restitution ≤ 0.05), which is a limit of that code, not a failed run.
//!
//! A wide interval can only make a row inconclusive, never equivalent: noise cannot pass
//! a check. Per-seed pairing is not used: only YADE receives native's feed schedule
//! (LIGGGHTS inserts with its own random numbers), and on the 5-seed repose ensembles
//! the per-seed angles of neither code correlate with native's; the paired 90 %
//! interval was wider than Welch's on all six angle rows (`docs/measured/angle-noise.md`).
//!
//! # Stored references
//! `reference/<case>/<engine>/` holds every seed's final frame and a provenance file
//! ([`reference`]); verify analyses the frames with today's analysis code, so a change
//! to the analysis can never leave a stale summary in use. Older references hold only
//! an ensemble summary (`summary.json`): they are still used, labelled "legacy summary,
//! not re-analysed" ([`Source::StoredLegacy`]), until regenerated; their packing
//! fraction, the surface boxes' mean of before 2026-12-24, is not compared with today's
//! bulk packing ([`crate::analysis::heap`]). A stored reference is
//! used for an external engine when its scene hash matches (unless `--live`); when it is
//! missing or stale and the engine is installed the engine runs live; otherwise the
//! engine is reported unavailable. Every row says where its numbers came from. A
//! corrupted stored reference is an input error naming the file.
//!
//! # Ensembles
//! Live ensembles run in parallel (`jobs`), reuse the finished runs of an earlier,
//! interrupted verification under the output directory, and go on past a failed run
//! (which fails the verification): [`ensemble`]. `heapseg verify` first [`prepare`]s
//! every (case, engine) pair (stored references loaded, live runs planned), then runs
//! all live runs of all cases in one pool, longest first ([`ensemble::run_batches`]),
//! and [`finish`]es each ensemble from its runs; [`outcome`] does the three for one.

pub mod compare;
pub mod emit;
pub mod ensemble;
pub mod plan;
pub mod reference;

use crate::analysis::ensemble::{self as summary_of, EnsembleSummary, SeedRun};
use crate::analysis::equivalence::{Comparison, comparison_of, welch_from_stats};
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
    /// Stored frames, re-analysed now.
    Stored,
    /// An older stored reference holding only an ensemble summary from the analysis
    /// code of its day: not re-analysed.
    StoredLegacy,
    Unavailable,
}

impl Source {
    /// How tables and summaries name the source.
    pub fn label(&self) -> &'static str {
        match self {
            Source::Live => "Live",
            Source::Stored => "Stored",
            Source::StoredLegacy => "Stored (legacy summary, not re-analysed)",
            Source::Unavailable => "Unavailable",
        }
    }
}

/// One run of an ensemble, as verify reports it (`outcomes.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedMetrics {
    pub seed: u64,
    pub angle_deg: f64,
    pub segregation_index: Option<f64>,
    pub fine_fraction: Vec<Option<f64>>,
    pub packing_fraction: Option<f64>,
    pub particles: usize,
}

impl SeedMetrics {
    pub fn of(r: &SeedRun) -> Self {
        Self {
            seed: r.seed,
            angle_deg: r.heap.angle_of_repose_deg,
            segregation_index: r.heap.segregation_index,
            fine_fraction: r.heap.fine_fraction_profile.clone(),
            packing_fraction: r.heap.packing_fraction,
            particles: r.heap.particles,
        }
    }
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
    /// Every run that went into the summary (empty for a legacy stored summary).
    #[serde(default)]
    pub runs: Vec<SeedMetrics>,
    /// Live runs reused from an earlier verification under the output directory.
    #[serde(default)]
    pub reused: usize,
}

/// A legacy stored reference (`reference/<case>/<engine>/summary.json`): an ensemble
/// summary, read as a fallback until the reference is regenerated as frames.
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

/// Read a legacy stored reference (`summary.json`), if any.
pub fn read_reference(root: &Path, case: &str, engine: Engine) -> Result<Option<StoredReference>> {
    let p = reference_dir(root, case, engine).join("summary.json");
    if !p.exists() {
        return Ok(None);
    }
    let text = crate::error::read_text(&p)?;
    let r: StoredReference = serde_json::from_str(&text).map_err(|e| Error::Parse {
        file: p.display().to_string(),
        line: e.line(),
        message: e.to_string(),
    })?;
    let problems = r.summary.problems();
    if !problems.is_empty() {
        return Err(Error::Invalid {
            file: p.display().to_string(),
            problems,
        });
    }
    Ok(Some(r))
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
    /// Threads per run (`None`: the engine's default with one job, 1 with several).
    pub threads: Option<usize>,
    /// Runs at a time ([`ensemble::default_jobs`]: the machine's cores).
    pub jobs: usize,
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

/// Run (or load) one engine's ensemble for one case. `each` hears of every run (for
/// progress). Errors only for a stored reference that cannot be read (an input error
/// naming the file); everything else is in the outcome.
pub fn outcome(
    case: &Case,
    engine: Engine,
    o: &VerifyOptions,
    each: &mut dyn FnMut(ensemble::Event),
) -> Result<EngineOutcome> {
    match prepare(case, engine, o, each)? {
        Prepared::Done(out) => Ok(out),
        Prepared::Live(live) => {
            let r = ensemble::run_seeds(
                live.engine,
                &live.scene,
                &live.seeds,
                &live.dir,
                &ensemble_options(o),
                each,
            );
            finish(live, r)
        }
    }
}

/// One engine's ensemble for one case as [`prepare`] leaves it: decided without
/// running anything (stored, unavailable, refused), or runs to make.
// one per (case, engine) of a verification: their size does not matter
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum Prepared {
    Done(EngineOutcome),
    Live(LiveEnsemble),
}

/// An ensemble [`prepare`] found to need live runs: the scene (with any perturbation),
/// the seeds, where they go, and the notes so far.
#[derive(Debug)]
pub struct LiveEnsemble {
    pub engine: Engine,
    pub scene: Scene,
    pub seeds: Vec<u64>,
    pub dir: PathBuf,
    notes: Vec<String>,
}

impl LiveEnsemble {
    /// Its runs as one batch of [`ensemble::run_batches`].
    pub fn batch(&self) -> ensemble::Batch<'_> {
        ensemble::Batch {
            engine: self.engine,
            scene: &self.scene,
            seeds: &self.seeds,
            out: &self.dir,
        }
    }
}

/// How verify runs its ensembles: `jobs` at a time, reusing finished runs.
pub fn ensemble_options(o: &VerifyOptions) -> ensemble::EnsembleOptions {
    ensemble::EnsembleOptions {
        jobs: o.jobs.max(1),
        threads: o.threads,
        reuse: true,
    }
}

/// The outcome of a [`LiveEnsemble`] from its runs (or from the error that kept them
/// from running).
pub fn finish(live: LiveEnsemble, runs: Result<ensemble::EnsembleRuns>) -> Result<EngineOutcome> {
    let LiveEnsemble {
        engine,
        scene,
        notes,
        ..
    } = live;
    match runs {
        Ok(ens) => {
            let failed: Vec<String> = ens
                .failed
                .iter()
                .map(|f| {
                    // the first line: the log tail went to the progress output
                    let e = f.error.to_string();
                    format!(
                        "seed {}: failed run, excluded: {}",
                        f.seed,
                        e.lines().next().unwrap_or_default()
                    )
                })
                .collect();
            let reused = ens.reused;
            let mut out = from_runs(engine, &scene, ens.runs, failed, notes, Source::Live);
            out.reused = reused;
            Ok(out)
        }
        // SIGINT/SIGTERM: verify stops (finished runs are kept for the next call)
        Err(e @ Error::Interrupted(_)) => Err(e),
        Err(e) => Ok(EngineOutcome {
            failed: true,
            ..unavailable(engine, notes, format!("run failed: {e}"))
        }),
    }
}

fn done(out: EngineOutcome) -> Result<Prepared> {
    Ok(Prepared::Done(out))
}

/// Load one engine's ensemble for one case, or say what it needs: a stored reference
/// (re-analysed) or an unavailable or refused engine is [`Prepared::Done`]; otherwise
/// the live runs to make ([`Prepared::Live`], run by [`outcome`] alone or by
/// [`ensemble::run_batches`] with the other cases' runs). Errors only for a stored
/// reference that cannot be read.
pub fn prepare(
    case: &Case,
    engine: Engine,
    o: &VerifyOptions,
    each: &mut dyn FnMut(ensemble::Event),
) -> Result<Prepared> {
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
            Err(e) => return done(unavailable(engine, notes, format!("bad --perturb: {e}"))),
        }
    }
    let hash = scene.content_hash();
    if engine.is_external() && !o.live {
        // the generated deck or script, built only for a reference that records its own
        let input_cell = std::cell::OnceCell::new();
        let input = || input_cell.get_or_init(|| engine.input_fingerprint(&scene));
        match reference::find(&o.reference_root, &case.label, engine)? {
            Some(reference::Stored::Frames { provenance, .. })
                if provenance.scene_hash == hash
                    && provenance
                        .input_fingerprint
                        .as_ref()
                        .is_some_and(|f| Some(f) != input().as_ref()) =>
            {
                notes.push(format!(
                    "the stored reference in {} was made from a different {} input than heapseg generates today (input {} then, {} now: the bridge changed), so it is not used; regenerate it: heapseg reference regenerate {} --engines {engine}",
                    reference_dir(&o.reference_root, &case.label, engine).display(),
                    engine,
                    provenance.input_fingerprint.as_deref().unwrap_or("?"),
                    input().as_deref().unwrap_or("none"),
                    case.label
                ));
            }
            Some(reference::Stored::Frames { dir, provenance })
                if provenance.scene_hash == hash =>
            {
                if provenance.input_fingerprint.is_none() && !provenance.imported {
                    notes.push(
                        "stored reference made before references recorded their generated input: not checked against today's bridge"
                            .into(),
                    );
                }
                // what the provenance says about the reference (a known flaw of the
                // bridge it was made with, say) belongs beside its rows
                notes.extend(
                    provenance
                        .notes
                        .iter()
                        .map(|n| format!("stored reference: {n}")),
                );
                let runs = reference::load(&dir, &provenance, &scene)?;
                each(ensemble::Event::Stored { seeds: o.seeds });
                if runs.len() < o.seeds {
                    notes.push(format!(
                        "the stored reference holds {} seed(s), {} asked for",
                        runs.len(),
                        o.seeds
                    ));
                }
                for f in &provenance.failed {
                    notes.push(format!(
                        "stored reference: seed {} failed when it was made, not stored: {}",
                        f.seed, f.reason
                    ));
                }
                let mut out = if provenance.imported {
                    notes.push(
                        "imported runs (made outside heapseg): particle accounting not checked"
                            .into(),
                    );
                    from_checked_runs(engine, runs, Vec::new(), notes, Source::Stored)
                } else {
                    from_runs(engine, &scene, runs, Vec::new(), notes, Source::Stored)
                };
                out.version = provenance.engine_version;
                return done(out);
            }
            Some(reference::Stored::Legacy(r)) if r.scene_hash == hash => {
                each(ensemble::Event::Stored { seeds: o.seeds });
                notes.push(format!(
                    "legacy summary, not re-analysed: {} holds no frames (regenerate it: heapseg reference regenerate {} --engines {engine})",
                    reference_dir(&o.reference_root, &case.label, engine).display(),
                    case.label
                ));
                // Its packing is the surface boxes' mean (the heap's packing fraction
                // before 2026-12-24), another quantity than today's bulk one.
                let mut summary = r.summary;
                if summary.packing_fraction.n > 0 {
                    summary.packing_fraction = MeanCi::of(&[], None);
                    notes.push(
                        "its packing fraction is the old surface-box mean, not today's bulk packing: not compared"
                            .into(),
                    );
                }
                return done(EngineOutcome {
                    engine,
                    version: r.engine_version,
                    source: Source::StoredLegacy,
                    seeds: r.seeds,
                    summary: Some(summary),
                    notes,
                    error: None,
                    failed: false,
                    runs: Vec::new(),
                    reused: 0,
                });
            }
            _ => {}
        }
    }
    // A scene this engine refuses is a limit of the engine, not a failed run: the row
    // says "not compared" and why, and verify's exit code does not count it as a failure.
    if let Some(why) = engine.refuses(&scene) {
        return done(unavailable(
            engine,
            notes,
            format!("not compared: {engine} cannot run this scene: {why}"),
        ));
    }
    if !engine.available() {
        return done(unavailable(
            engine,
            notes,
            format!("{engine} is not installed and no matching stored reference exists"),
        ));
    }
    if engine.is_external()
        && let (Some(budget), Some(est)) = (
            o.live_budget_s,
            live_cost_estimate_s(engine, &scene, o.seeds),
        )
        && est > budget
    {
        return done(unavailable(
            engine,
            notes,
            format!(
                "no matching stored reference, and a live ensemble would take about {:.0} min \
                 (over --live-budget {budget:.0} s): run `heapseg reference regenerate {} \
                 --engines {engine}` once, or raise --live-budget",
                est / 60.0,
                case.label
            ),
        ));
    }
    let dir = o.out.join(&case.label).join(engine.name());
    let seeds = ensemble::seeds_of(&scene, o.seeds);
    Ok(Prepared::Live(LiveEnsemble {
        engine,
        scene,
        seeds,
        dir,
        notes,
    }))
}

/// Read every stored reference verify would look at for `cases` (each frame checked
/// against its SHA-256, decompressed and parsed), so that a corrupted reference stops
/// verify with an input error naming the file before anything runs.
pub fn check_references(cases: &[Case], o: &VerifyOptions) -> Result<()> {
    if o.live {
        return Ok(());
    }
    for case in cases {
        for e in o.engines.iter().filter(|e| e.is_external()) {
            if let Some(reference::Stored::Frames { dir, provenance }) =
                reference::find(&o.reference_root, &case.label, *e)?
            {
                for r in &provenance.runs {
                    reference::read_frame(&dir, r)?;
                }
            }
        }
    }
    Ok(())
}

/// The outcome of an ensemble's runs (live or re-analysed from stored frames): the runs
/// that lost particles are excluded ([`account_particles`]) and, like `failed` (the
/// messages of runs that did not finish), fail the outcome.
fn from_runs(
    engine: Engine,
    scene: &Scene,
    runs: Vec<SeedRun>,
    failed: Vec<String>,
    notes: Vec<String>,
    source: Source,
) -> EngineOutcome {
    // Nothing lost: a run whose final frame lacks particles that were fed (none of the
    // slot scenes has an outlet) failed, and is not averaged in.
    let (runs, lost) = account_particles(scene, runs);
    let problems: Vec<String> = failed
        .into_iter()
        .chain(lost.into_iter().map(|l| l.1))
        .collect();
    from_checked_runs(engine, runs, problems, notes, source)
}

/// [`from_runs`] after the particle accounting (`problems`: the runs excluded).
fn from_checked_runs(
    engine: Engine,
    runs: Vec<SeedRun>,
    problems: Vec<String>,
    mut notes: Vec<String>,
    source: Source,
) -> EngineOutcome {
    let is_failed = !problems.is_empty();
    if runs.is_empty() {
        return EngineOutcome {
            failed: true,
            source: if source == Source::Stored {
                Source::Stored
            } else {
                Source::Unavailable
            },
            ..unavailable(engine, notes, problems.join("; "))
        };
    }
    notes.extend(problems);
    EngineOutcome {
        engine,
        version: runs
            .first()
            .map(|r| r.run.engine_version.clone())
            .unwrap_or_default(),
        source,
        seeds: runs.iter().map(|r| r.seed).collect(),
        summary: Some(summary_of::summarize(&runs)),
        notes,
        error: None,
        failed: is_failed,
        runs: runs.iter().map(SeedMetrics::of).collect(),
        reused: 0,
    }
}

/// Split an ensemble into the runs that kept every particle and messages for those that
/// did not: the particles fed (initial ones plus the seed's feed schedule,
/// [`crate::model::feed`]) against the particles in the final frame.
pub fn account_particles(scene: &Scene, runs: Vec<SeedRun>) -> (Vec<SeedRun>, Vec<(u64, String)>) {
    let mut kept = Vec::new();
    let mut lost = Vec::new();
    for r in runs {
        let fed = reference::particles_fed(scene, r.seed);
        let have = r.run.particles;
        if have < fed {
            lost.push((
                r.seed,
                format!(
                    "seed {}: failed run, excluded: {fed} particles fed, {have} in the final frame, {} lost (outside the domain or never inserted)",
                    r.seed,
                    fed - have
                ),
            ));
        } else {
            kept.push(r);
        }
    }
    (kept, lost)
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
        runs: Vec::new(),
        reused: 0,
    }
}

pub use crate::analysis::equivalence::Verdict;

/// Default equivalence margins: the largest difference between two codes' ensemble
/// means that still counts as the same answer.
pub const DEFAULT_MARGINS: [(&str, f64); 4] = [
    ("angle_of_repose_deg", 2.0),
    ("segregation_index", 0.05),
    ("fine_fraction", 0.03),
    ("packing_fraction", 0.02),
];

/// Margins per metric family (`angle_of_repose_deg`, `segregation_index`,
/// `fine_fraction` for every box, `packing_fraction`).
#[derive(Debug, Clone, PartialEq)]
pub struct Margins(pub Vec<(String, f64)>);

impl Default for Margins {
    fn default() -> Self {
        Self(
            DEFAULT_MARGINS
                .iter()
                .map(|(k, v)| (k.to_string(), *v))
                .collect(),
        )
    }
}

impl Margins {
    /// The family a metric belongs to (`fine_fraction_box03` → `fine_fraction`).
    pub fn family(metric: &str) -> &str {
        if metric.starts_with("fine_fraction") {
            "fine_fraction"
        } else {
            metric
        }
    }

    /// The margin of `metric`.
    pub fn of(&self, metric: &str) -> f64 {
        let fam = Self::family(metric);
        self.0
            .iter()
            .find(|(k, _)| k == fam)
            .map(|m| m.1)
            .unwrap_or(f64::NAN)
    }

    /// Apply `METRIC=VALUE` (METRIC: a family name or its short form `angle`,
    /// `segregation`, `fine`, `packing`; VALUE > 0).
    pub fn set(&mut self, spec: &str) -> Result<()> {
        let bad = |why: &str| {
            Error::Input(format!(
                "--margin {spec}: {why} (valid: METRIC=VALUE with METRIC one of angle_of_repose_deg, segregation_index, fine_fraction, packing_fraction (or angle, segregation, fine, packing) and VALUE > 0)"
            ))
        };
        let (k, v) = spec.split_once('=').ok_or_else(|| bad("no `=`"))?;
        let v: f64 = v
            .trim()
            .parse()
            .map_err(|_| bad("the value is not a number"))?;
        if !(v.is_finite() && v > 0.0) {
            return Err(bad("the margin must be positive and finite"));
        }
        let k = match k.trim() {
            "angle" => "angle_of_repose_deg",
            "segregation" => "segregation_index",
            "fine" => "fine_fraction",
            "packing" => "packing_fraction",
            other => other,
        };
        let slot = self
            .0
            .iter_mut()
            .find(|(name, _)| name == k)
            .ok_or_else(|| bad("unknown metric"))?;
        slot.1 = v;
        Ok(())
    }
}

/// One row of the verification table: one metric, one engine against native.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub case: String,
    pub metric: String,
    pub engine: Engine,
    pub source: Source,
    pub value: Option<MeanCi>,
    pub native: Option<MeanCi>,
    /// Engine minus native, with its 90 % and 95 % intervals, margin and verdict.
    #[serde(flatten)]
    pub comparison: Comparison,
    pub note: String,
}

impl Row {
    /// The row in the `verify.json` schema.
    pub fn json(&self) -> serde_json::Value {
        let c = &self.comparison;
        let num = |x: f64| {
            if x.is_finite() {
                serde_json::json!(x)
            } else {
                serde_json::Value::Null
            }
        };
        serde_json::json!({
            "case": self.case,
            "metric": self.metric,
            "engine": self.engine.name(),
            "source": self.source,
            "difference": num(c.difference),
            "difference_ci90": [num(c.ci90[0]), num(c.ci90[1])],
            "difference_ci95": [num(c.ci95[0]), num(c.ci95[1])],
            "margin": num(c.margin),
            "verdict": c.verdict.as_str(),
            "seeds": [c.seeds[1], c.seeds[0]],
            "seeds_to_decide": c.seeds_to_decide,
            "native_seeds_to_decide": c.seeds_to_decide_b,
            "detectable_difference": num(c.detectable_difference()),
            "note": self.note,
        })
    }
}

fn metrics_of(s: &EnsembleSummary) -> Vec<(String, Option<MeanCi>)> {
    let mut v = vec![
        ("angle_of_repose_deg".to_string(), Some(s.angle_deg)),
        (
            "packing_fraction".to_string(),
            (s.packing_fraction.n > 0).then_some(s.packing_fraction),
        ),
    ];
    if let Some(is) = s.segregation_index {
        v.push(("segregation_index".into(), Some(is)));
        for (j, b) in s.fine_fraction.iter().enumerate() {
            v.push((format!("fine_fraction_box{:02}", j + 1), *b));
        }
    }
    v
}

/// Engine minus native for one metric: Welch's interval from the two ensembles' means,
/// standard deviations and seed counts, and the equivalence verdict at `margin`
/// ([`crate::analysis::equivalence`]). Fewer than 2 seeds on a side: not compared.
pub fn compare_metric(value: Option<MeanCi>, native: Option<MeanCi>, margin: f64) -> Comparison {
    let stats = |m: Option<MeanCi>| m.map(|m| (m.mean, m.sd, m.n));
    let seeds = [
        value.map(|m| m.n).unwrap_or(0),
        native.map(|m| m.n).unwrap_or(0),
    ];
    let w = match (stats(value), stats(native)) {
        (Some(a), Some(b)) => welch_from_stats(a, b),
        _ => None,
    };
    comparison_of(w, seeds, margin, false)
}

fn not_compared(margin: f64) -> Comparison {
    comparison_of(None, [0, 0], margin, false)
}

/// Compare every engine's outcome with the native one (and list native itself).
pub fn compare(case: &str, outcomes: &[EngineOutcome], margins: &Margins) -> Vec<Row> {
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
                comparison: not_compared(f64::NAN),
                note,
            });
            continue;
        };
        for (metric, val) in metrics_of(sum) {
            let nat = native_metrics
                .iter()
                .find(|(m, _)| *m == metric)
                .and_then(|(_, v)| *v);
            let margin = margins.of(&metric);
            let comparison = if o.engine == Engine::Native {
                not_compared(margin)
            } else {
                compare_metric(val, nat, margin)
            };
            rows.push(Row {
                case: case.into(),
                metric,
                engine: o.engine,
                source: o.source.clone(),
                value: val,
                native: nat,
                comparison,
                note: note.clone(),
            });
        }
    }
    rows
}

/// A metric's value in a table: 2 decimals for degrees, 3 for fractions, `—` if unknown.
pub fn fmt_value(metric: &str, v: f64) -> String {
    if !v.is_finite() {
        "—".to_string()
    } else if metric.starts_with("angle") {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

/// `mean ± ci95 (n=N)` of a metric in a table.
pub fn fmt_mean_ci(metric: &str, v: &Option<MeanCi>) -> String {
    match v {
        Some(x) if x.ci95.is_finite() => format!(
            "{} ± {} (n={})",
            fmt_value(metric, x.mean),
            fmt_value(metric, x.ci95),
            x.n
        ),
        Some(x) => format!("{} (n={})", fmt_value(metric, x.mean), x.n),
        None => "—".into(),
    }
}

/// `difference [lo, hi]` (the 90 % interval) of a comparison in a table.
pub fn fmt_difference(metric: &str, c: &Comparison) -> String {
    if c.difference.is_finite() {
        format!(
            "{} [{}, {}]",
            fmt_value(metric, c.difference),
            fmt_value(metric, c.ci90[0]),
            fmt_value(metric, c.ci90[1])
        )
    } else {
        "—".into()
    }
}

/// A verdict in a table (a difference in bold capitals).
pub fn fmt_verdict(v: Verdict) -> &'static str {
    match v {
        Verdict::Equivalent => "equivalent",
        Verdict::Different => "**DIFFERENT**",
        Verdict::Inconclusive => "inconclusive",
        Verdict::NotCompared => "not compared",
    }
}

/// The verification table as Markdown; values rounded so float noise does not churn
/// snapshots (3 decimals for fractions, 2 for degrees). A row's notes (the model
/// differences of its engine, what the stored reference says of itself) are the same
/// for every metric of a case and engine, and run to several lines: the notes column
/// holds a reference `[k]`, and each distinct note is written once, in a numbered list
/// under the table.
pub fn table_markdown(rows: &[Row]) -> String {
    let mut notes: Vec<&str> = Vec::new();
    let mut s = String::from(
        "| case | metric | engine | source | value (mean ± 95 % CI) | native | difference [90 % CI] | margin | verdict | seeds to decide | detects ≥ | notes |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let fmt = fmt_value;
    let mc = fmt_mean_ci;
    for r in rows {
        if r.engine == Engine::Native {
            continue;
        }
        let c = &r.comparison;
        let diff = fmt_difference(&r.metric, c);
        let verdict = fmt_verdict(c.verdict);
        let decide = match (c.verdict, c.seeds_to_decide, c.seeds_to_decide_b) {
            // a stored reference is fixed: say when native seeds alone would do
            (Verdict::Inconclusive, Some(n), Some(b)) => {
                format!(
                    "{n} per engine, or {b} native with {} {}",
                    c.seeds[0], r.engine
                )
            }
            (Verdict::Inconclusive, Some(n), None) => format!("{n} per engine"),
            (Verdict::Inconclusive, None, _) => "> 1000 (on the margin)".into(),
            _ => "—".into(),
        };
        let detect = c.detectable_difference();
        let detect = if detect.is_finite() {
            fmt(&r.metric, detect)
        } else {
            "—".into()
        };
        let note = if r.note.is_empty() {
            String::new()
        } else {
            let k = match notes.iter().position(|n| *n == r.note) {
                Some(k) => k,
                None => {
                    notes.push(&r.note);
                    notes.len() - 1
                }
            };
            format!("[{}]", k + 1)
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.case,
            r.metric,
            r.engine,
            r.source.label(),
            mc(&r.metric, &r.value),
            mc(&r.metric, &r.native),
            diff,
            fmt(&r.metric, c.margin),
            verdict,
            decide,
            detect,
            note
        ));
    }
    if !notes.is_empty() {
        s.push_str("\nNotes:\n\n");
        for (k, n) in notes.iter().enumerate() {
            s.push_str(&format!("[{}] {n}\n\n", k + 1));
        }
    }
    s
}
