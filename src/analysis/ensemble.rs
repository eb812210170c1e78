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

impl EnsembleSummary {
    /// Every inconsistency of a summary read from a file (a stored reference): each
    /// statistic's mean finite when it has values (`n` ≥ 1; JSON `null` is read as NaN),
    /// its ci95 and sd absent (null) or finite and ≥ 0, the wall time finite and ≥ 0.
    /// Empty when valid.
    pub fn problems(&self) -> Vec<String> {
        let mut p = Vec::new();
        let mut stat = |key: &str, m: &MeanCi| {
            if m.n >= 1 && !m.mean.is_finite() {
                p.push(format!(
                    "summary.{key}.mean = {}: must be a finite number (n = {})",
                    m.mean, m.n
                ));
            }
            if m.n == 0 && !m.mean.is_nan() {
                p.push(format!(
                    "summary.{key}: n = 0 but mean = {}; a statistic of no values has mean null",
                    m.mean
                ));
            }
            for (what, v) in [("ci95", m.ci95), ("sd", m.sd)] {
                if !(v.is_nan() || (v.is_finite() && v >= 0.0)) {
                    p.push(format!(
                        "summary.{key}.{what} = {v}: must be null or a finite number ≥ 0"
                    ));
                }
            }
        };
        stat("angle_deg", &self.angle_deg);
        if let Some(m) = &self.segregation_index {
            stat("segregation_index", m);
        }
        for (i, m) in self.fine_fraction.iter().enumerate() {
            if let Some(m) = m {
                stat(&format!("fine_fraction[{i}]"), m);
            }
        }
        stat("packing_fraction", &self.packing_fraction);
        let w = self.wall_time_s;
        if !(w.is_finite() && w >= 0.0) {
            p.push(format!(
                "summary.wall_time_s = {w}: must be a finite number ≥ 0 (seconds)"
            ));
        }
        p
    }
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
    let packing: Vec<f64> = runs
        .iter()
        .filter_map(|r| r.heap.packing_fraction)
        .collect();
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
