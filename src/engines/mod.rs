//! Engines: everything that turns a [`Scene`] into [`Frame`]s. The native DEM, and the
//! bridges to LIGGGHTS and YADE, all return a [`RunResult`] and are written to disk by
//! [`write_outputs`], so `DIR/final.csv` and `DIR/metrics.json` look the same whatever
//! code produced them.

pub mod external;
pub mod liggghts;
pub mod yade;

use crate::error::Result;
use crate::frame::Frame;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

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
}

impl RunOptions {
    pub fn new(out: impl Into<PathBuf>) -> Self {
        Self {
            out: out.into(),
            threads: None,
            ranks: None,
            progress: false,
            vtk: true,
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

/// Write `DIR/final.csv` and `DIR/metrics.json` (atomically) for any engine.
pub fn write_outputs(dir: &Path, result: &RunResult) -> Result<()> {
    crate::output::ensure_dir(dir)?;
    result.final_frame.write_csv(dir.join("final.csv"))?;
    crate::output::write_json(dir.join("metrics.json"), &result.metrics)
}

/// Names of the engines `heapseg run --engine` accepts.
pub const ENGINE_NAMES: &[&str] = &["native", "liggghts", "yade"];

/// The tail (last `n` lines) of a text, for error messages from external codes.
pub fn tail_lines(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// Helper for [`Scene`]-level facts engines all report.
pub fn base_metrics(engine: &str, version: &str, scene: &Scene) -> RunMetrics {
    RunMetrics {
        engine: engine.to_string(),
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
