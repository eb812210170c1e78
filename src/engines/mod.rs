//! Engines: everything that turns a [`Scene`] into [`Frame`]s. The native DEM
//! ([`native`]), and the bridges to LIGGGHTS and YADE, all return a [`RunResult`] and are
//! written to disk by [`write_outputs`], so `DIR/final.csv` and `DIR/metrics.json` look
//! the same whatever code produced them.
//!
//! [`Engine`] is the one seam: per engine it owns running a scene, availability,
//! exporting its input, the model differences it must declare and its throughput
//! estimate (reading frames, heapseg's and anyone else's, is [`crate::formats`]). Nothing else matches engine names. A fourth engine is one new
//! folder here and one new variant of [`Engine`].

pub mod external;
pub mod liggghts;
pub mod native;
pub mod yade;

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::model::Model;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The codes heapseg runs.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Engine {
    /// heapseg's own DEM.
    Native,
    /// LIGGGHTS 3.8 (Debian `liggghts`).
    Liggghts,
    /// YADE 2023 (Debian `yade`).
    Yade,
}

/// What [`Engine::export`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Export {
    /// The main input file (relative to the output directory).
    pub main_file: String,
    /// Extra files beside it (meshes, feed schedule).
    pub extra_files: usize,
    pub warnings: Vec<String>,
    /// How to run it by hand, from the output directory.
    pub run_command: String,
}

impl Engine {
    /// Every engine, native first.
    pub const ALL: [Engine; 3] = [Engine::Native, Engine::Liggghts, Engine::Yade];

    /// The name used on the command line, in metrics and in `reference/`.
    pub fn name(self) -> &'static str {
        match self {
            Engine::Native => "native",
            Engine::Liggghts => "liggghts",
            Engine::Yade => "yade",
        }
    }

    /// The engine called `name`, or an input error listing the valid names.
    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|e| e.name() == name)
            .ok_or_else(|| {
                Error::Input(format!(
                    "engine \"{name}\": unknown (valid: {})",
                    ENGINE_NAMES.join(", ")
                ))
            })
    }

    /// True for the codes heapseg runs as external programs.
    pub fn is_external(self) -> bool {
        self != Engine::Native
    }

    /// Is the engine installed here?
    pub fn available(self) -> bool {
        match self {
            Engine::Native => true,
            Engine::Liggghts => liggghts::available(),
            Engine::Yade => yade::available(),
        }
    }

    /// Run `scene`. The scene's [`Model`] is derived first, so a scene one engine would
    /// refuse (a time step above the critical one, …) is refused by every engine with
    /// the same message.
    pub fn run(self, scene: &Scene, opts: &RunOptions) -> Result<RunResult> {
        let model = Model::new(scene)?;
        match self {
            Engine::Native => native::run_with_model(scene, &model, opts),
            Engine::Liggghts => liggghts::run_with_model(scene, &model, opts),
            Engine::Yade => yade::run_with_model(scene, &model, opts),
        }
    }

    /// Why this engine cannot run `scene` at all — a value it refuses or a model it lacks
    /// (LIGGGHTS 3.8: a restitution at or below 0.05) — found by generating its input
    /// without running anything; `None` when it can. A scene whose [`Model`] fails is
    /// refused by every engine alike, so that is not this engine's limit: `None` too, and
    /// the run reports the error.
    pub fn refuses(self, scene: &Scene) -> Option<String> {
        let model = Model::new(scene).ok()?;
        let made = match self {
            Engine::Native => return None,
            Engine::Liggghts => {
                liggghts::deck::generate_with(scene, &model, &Default::default()).map(|_| ())
            }
            Engine::Yade => {
                yade::script::generate_with(scene, &model, &Default::default()).map(|_| ())
            }
        };
        match made {
            Err(Error::Input(why)) => Some(why),
            _ => None,
        }
    }

    /// SHA-256 (first 16 hex digits) of the input heapseg generates for `scene` on this
    /// external engine (deck or script and their extra files, default options); `None`
    /// for native or when the input cannot be generated. A finished external run is
    /// reused only under the same fingerprint: a changed bridge (a fixed deck) must not
    /// reuse runs made from the old input.
    pub fn input_fingerprint(self, scene: &Scene) -> Option<String> {
        use sha2::{Digest, Sha256};
        let model = Model::new(scene).ok()?;
        let (text, files) = match self {
            Engine::Native => return None,
            Engine::Liggghts => {
                let d = liggghts::deck::generate_with(scene, &model, &Default::default()).ok()?;
                (d.input, d.files)
            }
            Engine::Yade => {
                let s = yade::script::generate_with(scene, &model, &Default::default()).ok()?;
                (s.text, s.files)
            }
        };
        let mut h = Sha256::new();
        h.update(text.as_bytes());
        for (name, body) in &files {
            h.update([0u8]);
            h.update(name.as_bytes());
            h.update([0u8]);
            h.update(body.as_bytes());
        }
        let d = h.finalize();
        Some(d.iter().take(8).map(|b| format!("{b:02x}")).collect())
    }

    /// Write the engine's input for `scene` to `dir` (external engines only; `ranks`
    /// lays a LIGGGHTS deck out for `mpirun -np ranks`).
    pub fn export(self, scene: &Scene, dir: &Path, ranks: usize) -> Result<Export> {
        let model = Model::new(scene)?;
        match self {
            Engine::Native => Err(Error::Input(
                "export native: the native engine has no input file; run it with `heapseg run`"
                    .into(),
            )),
            Engine::Liggghts => liggghts::export_with_model(scene, &model, dir, ranks),
            Engine::Yade => yade::export_with_model(scene, &model, dir),
        }
    }

    /// The version of the code installed here, asked of the program itself (`liggghts
    /// -h`, `yade --version`; heapseg's own version for native), in the form a run
    /// reports in [`RunMetrics::engine_version`]; `None` when it is not installed or does
    /// not say.
    pub fn installed_version(self) -> Option<String> {
        match self {
            Engine::Native => Some(env!("CARGO_PKG_VERSION").to_string()),
            Engine::Liggghts => liggghts::installed_version(),
            Engine::Yade => yade::installed_version(),
        }
    }

    /// Known model differences of this engine against the native model, for `scene`.
    pub fn model_notes(self, scene: &Scene) -> Vec<String> {
        match self {
            Engine::Native => Vec::new(),
            Engine::Liggghts => liggghts::model_notes(scene),
            Engine::Yade => yade::model_notes(scene),
        }
    }

    /// Typical particle-steps per second of one run on the 2-core CI machine class, used
    /// only to decide whether a live run is affordable: native and LIGGGHTS about 6e6
    /// (repose-slot-ci, tiny-repose), YADE 1.5e6 (repose-slot-ci, 908 particles × 105 k
    /// steps in 60–80 s), from the wall times of `reference/*/*/summary.json`.
    pub fn throughput_estimate(self) -> f64 {
        match self {
            Engine::Yade => 1.5e6,
            Engine::Native | Engine::Liggghts => crate::scene::cost::NATIVE_PARTICLE_STEPS_PER_S,
        }
    }
}

impl std::fmt::Display for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Engine {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Self::from_name(s)
    }
}

/// Options every engine understands.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output directory (created if missing).
    pub out: PathBuf,
    /// Threads (native: rayon pool size; YADE: `-j`). `None`: the machine's default.
    pub threads: Option<usize>,
    /// MPI ranks (LIGGGHTS: `mpirun -np N`). `None` or 1: no MPI.
    pub ranks: Option<usize>,
    /// Show a progress bar (only on a terminal).
    pub progress: bool,
    /// Write VTK files (`.vtu` series, `.pvd`, walls `.vtp`) beside the CSV frames.
    pub vtk: bool,
    /// Native: continue from `out/checkpoint.bin` when there is one (else start at t = 0).
    pub resume: bool,
    /// Set to a signal's number (non-zero) to stop the run: native at the end of the
    /// current step with a checkpoint, an external program by SIGTERM (exit code 130).
    /// [`RunOptions::new`] takes the process's flag ([`stop_flag`]), which the CLI sets on
    /// SIGINT/SIGTERM.
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicUsize>>,
    /// Native, when the scene sets no `run.checkpoint_interval`: a checkpoint every this
    /// much wall time ([`DEFAULT_CHECKPOINT_WALL`]); `None`: none.
    pub checkpoint_wall: Option<std::time::Duration>,
}

/// The process's stop flag: set to a signal's number by the handlers that
/// [`install_stop_flag`] was given (the CLI installs them for the commands that run
/// simulations). Every [`RunOptions::new`] and [`external::External::new`] picks it up,
/// so a native run stops at the end of its step with a checkpoint and an external program
/// is terminated, and an ensemble starts no further run.
static STOP: std::sync::OnceLock<std::sync::Arc<std::sync::atomic::AtomicUsize>> =
    std::sync::OnceLock::new();

/// Make `flag` the process's stop flag (the first call wins; later calls return the
/// flag already installed).
pub fn install_stop_flag(
    flag: std::sync::Arc<std::sync::atomic::AtomicUsize>,
) -> std::sync::Arc<std::sync::atomic::AtomicUsize> {
    std::sync::Arc::clone(STOP.get_or_init(|| flag))
}

/// The process's stop flag, when one is installed.
pub fn stop_flag() -> Option<std::sync::Arc<std::sync::atomic::AtomicUsize>> {
    STOP.get().cloned()
}

/// The signal that set `flag` (0: none yet, or no flag).
pub fn signal_of(flag: Option<&std::sync::Arc<std::sync::atomic::AtomicUsize>>) -> usize {
    flag.map(|f| f.load(std::sync::atomic::Ordering::SeqCst))
        .unwrap_or(0)
}

/// The signal that set the process's stop flag (0: none, or no flag installed).
pub fn stop_signal() -> usize {
    signal_of(STOP.get())
}

/// The name of a stop signal, for messages.
pub fn signal_name(sig: usize) -> String {
    match sig {
        2 => "SIGINT".into(),
        15 => "SIGTERM".into(),
        n => format!("signal {n}"),
    }
}

/// Wall time between checkpoints of a native run whose scene sets no
/// `run.checkpoint_interval`: 10 minutes (a long run loses at most that; a short one
/// writes none).
pub const DEFAULT_CHECKPOINT_WALL: std::time::Duration = std::time::Duration::from_secs(600);

impl RunOptions {
    pub fn new(out: impl Into<PathBuf>) -> Self {
        Self {
            out: out.into(),
            threads: None,
            ranks: None,
            progress: false,
            vtk: true,
            resume: false,
            stop: stop_flag(),
            checkpoint_wall: Some(DEFAULT_CHECKPOINT_WALL),
        }
    }
}

/// Metrics every engine reports (`metrics.json`). Engine-specific extras go in `extra`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// "native", "liggghts" or "yade".
    pub engine: String,
    /// Version string of the code that ran (heapseg's own for native).
    pub engine_version: String,
    pub scene: String,
    /// [`Scene::content_hash`] of the scene that ran (after overrides).
    pub scene_hash: String,
    pub seed: u64,
    /// Particles at the end of the run.
    pub particles: usize,
    pub steps: u64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Σ over steps of the particle count, divided by wall time.
    pub particle_steps_per_s: f64,
    pub time_step_s: f64,
    pub rayleigh_time_s: f64,
    /// (time, total kinetic energy in J) at each output.
    pub kinetic_energy: Vec<(f64, f64)>,
    /// Why the run ended: "duration", "settled", or an error description.
    pub stop_reason: String,
    #[serde(default, skip_serializing_if = "serde_json::Map::is_empty")]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

/// What a finished run hands back.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub final_frame: Frame,
    pub metrics: RunMetrics,
}

/// Write the scene's walls (the shared meshes of [`crate::model::mesh`]) as
/// `DIR/walls.vtp`, at their initial position.
pub fn write_walls(dir: &Path, scene: &Scene) -> Result<()> {
    let meshes = crate::model::mesh::wall_meshes_at(scene, 0.0);
    crate::output::vtk::write_walls_vtp(
        dir.join("walls.vtp"),
        &format!("{} walls", scene.name),
        &meshes,
    )
}

/// Write `DIR/final.csv` and `DIR/metrics.json` (atomically) for any engine.
pub fn write_outputs(dir: &Path, result: &RunResult) -> Result<()> {
    crate::output::ensure_dir(dir)?;
    result.final_frame.write_csv(dir.join("final.csv"))?;
    crate::output::write_json(dir.join("metrics.json"), &result.metrics)
}

/// With VTK on, make sure the final frame is in the `.vtu` series: when
/// `DIR/frames.pvd` (if any) lists no frame at the final time (e.g. `run.output_interval
/// = 0`, where the engines write no periodic frames), write `DIR/frames/final.vtu` and
/// add it to `frames.pvd` (creating it). Does nothing with `opts.vtk` off.
pub fn write_final_vtk(opts: &RunOptions, result: &RunResult) -> Result<()> {
    if !opts.vtk {
        return Ok(());
    }
    let pvd = opts.out.join("frames.pvd");
    let mut entries = crate::output::vtk::read_pvd(&pvd)?;
    let t = result.final_frame.time;
    if entries
        .iter()
        .any(|(et, f)| *et == t && opts.out.join(f).exists())
    {
        return Ok(());
    }
    let name = "frames/final.vtu".to_string();
    crate::output::vtk::write_frame_vtu(opts.out.join(&name), &result.final_frame)?;
    entries.retain(|(_, f)| *f != name);
    entries.push((t, name));
    crate::output::vtk::write_pvd(pvd, &entries)
}

/// Names of the engines, in [`Engine::ALL`] order.
pub const ENGINE_NAMES: &[&str] = &["native", "liggghts", "yade"];

/// The tail (last `n` lines) of a text, for error messages from external codes.
pub fn tail_lines(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// Helper for [`Scene`]-level facts engines all report.
pub fn base_metrics(engine: Engine, version: &str, scene: &Scene) -> RunMetrics {
    RunMetrics {
        engine: engine.name().to_string(),
        engine_version: version.to_string(),
        scene: scene.name.clone(),
        scene_hash: scene.content_hash(),
        seed: scene.run.seed,
        particles: 0,
        steps: 0,
        sim_time_s: 0.0,
        wall_time_s: 0.0,
        particle_steps_per_s: 0.0,
        time_step_s: scene.time_step().unwrap_or(f64::NAN),
        rayleigh_time_s: scene.rayleigh_time().map(|t| t.0).unwrap_or(f64::NAN),
        kinetic_energy: Vec::new(),
        stop_reason: String::new(),
        extra: serde_json::Map::new(),
    }
}

/// The YADE bridge does not map polydisperse species (`size_spread`) yet (its feed file
/// gives each insertion its species, not a diameter): the native engine runs them as size
/// classes and LIGGGHTS as one particle template per class (issue 14, experiment 4); YADE
/// refuses them by name instead of running a monodisperse scene under the same name.
pub(crate) fn refuse_size_spread(scene: &Scene, engine: &str) -> Result<()> {
    match scene.species.iter().position(|s| s.size_spread.is_some()) {
        Some(i) => Err(Error::Input(format!(
            "species[{i}] (\"{}\").size_spread: polydisperse species run on the native engine and LIGGGHTS only; {engine} through heapseg's bridge has one diameter per species (remove size_spread, or run this scene with --engine native or liggghts)",
            scene.species[i].name
        ))),
        None => Ok(()),
    }
}
