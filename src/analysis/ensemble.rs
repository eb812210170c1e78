//! Ensembles: one scene run over several seeds on one engine, each final frame analysed
//! by the same heap analysis. The building block of calibration, the segregation study
//! and cross-code verification. This module only reads results; running them is
//! [`crate::verify::ensemble::run_ensemble`].

use super::heap::HeapMetrics;
use super::stats::MeanCi;
use crate::engines::RunMetrics;
use crate::scene::{Override, Scene};
use serde::{Deserialize, Serialize};

/// One run of an ensemble.
#[derive(Debug, Clone, Serialize)]
pub struct SeedRun {
    pub seed: u64,
    pub run: RunMetrics,
    pub heap: HeapMetrics,
}

/// Statistics of an ensemble.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EnsembleSummary {
    pub angle_deg: MeanCi,
    pub segregation_index: Option<MeanCi>,
    /// Per box, heap top first (None where a box was empty in every run).
    pub fine_fraction: Vec<Option<MeanCi>>,
    pub packing_fraction: MeanCi,
    pub wall_time_s: f64,
}

/// Summarise an ensemble.
pub fn summarize(runs: &[SeedRun]) -> EnsembleSummary {
    let angles: Vec<f64> = runs.iter().map(|r| r.heap.angle_of_repose_deg).collect();
    let se = runs.first().map(|r| r.heap.angle_stderr_deg);
    let seg: Vec<f64> = runs
        .iter()
        .filter_map(|r| r.heap.segregation_index)
        .collect();
    let nbox = runs
        .first()
        .map(|r| r.heap.fine_fraction_profile.len())
        .unwrap_or(0);
    let fine_fraction = (0..nbox)
        .map(|j| {
            let v: Vec<f64> = runs
                .iter()
                .filter_map(|r| r.heap.fine_fraction_profile.get(j).copied().flatten())
                .collect();
            (!v.is_empty()).then(|| MeanCi::of(&v, None))
        })
        .collect();
    let packing: Vec<f64> = runs.iter().map(|r| r.heap.packing_fraction).collect();
    EnsembleSummary {
        angle_deg: MeanCi::of(&angles, se),
        segregation_index: (!seg.is_empty()).then(|| MeanCi::of(&seg, None)),
        fine_fraction,
        packing_fraction: MeanCi::of(&packing, None),
        wall_time_s: runs.iter().map(|r| r.run.wall_time_s).sum(),
    }
}

/// The override that sets the rolling friction of the coarse species' material with
/// itself (the Table 3 calibration parameter).
pub fn rolling_override(scene: &Scene, mu_r: f64) -> Option<Override> {
    let coarse = scene
        .feed
        .as_ref()
        .map(|f| f.coarse.clone())
        .or_else(|| scene.species.first().map(|s| s.name.clone()))?;
    let mat = scene.species_by_name(&coarse)?.material.clone();
    Some(Override {
        path: format!("pairs.{mat}/{mat}.rolling_friction"),
        value: toml::Value::Float(mu_r),
    })
}
