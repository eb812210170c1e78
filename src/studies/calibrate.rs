//! Calibration of the rolling friction against the angle of repose (the report's
//! Table 3): one native ensemble per μr.

use crate::analysis::ensemble::{self, SeedRun};
use crate::analysis::equivalence::{Comparison, comparison_of, one_sample};
use crate::analysis::stats::MeanCi;
use crate::error::{Error, Result};
use crate::scene::{self, Scene};
use crate::verify::ensemble::{EnsembleOptions, run_native_pool};
use std::path::Path;

/// Table 3 of the report: (μr, angle of repose in degrees).
pub const TABLE3: [(f64, f64); 5] = [
    (0.1, 26.5),
    (0.2, 29.5),
    (0.3, 32.4),
    (0.4, 35.9),
    (0.5, 38.3),
];

/// Table 3's angle at `mu` (degrees), if the table has that μr.
pub fn table3(mu: f64) -> Option<f64> {
    TABLE3
        .iter()
        .find(|(m, _)| (m - mu).abs() < 1e-9)
        .map(|p| p.1)
}

/// A curve point against Table 3 at the angle margin `margin` (degrees; verify's
/// default is 2°): Δ = mean − Table 3 with the one-sample 90 % and 95 % intervals
/// ([`one_sample`]; Table 3 gives no spread of its own) and the same verdicts as
/// `verify` (equivalent / different / inconclusive with the seeds that would decide /
/// not compared with fewer than 2 seeds). `None` where Table 3 has no row for the μr.
pub fn against_table3(p: &CurvePoint, margin: f64) -> Option<Comparison> {
    let t = table3(p.mu_r)?;
    let m = MeanCi::of(&p.angles_deg, None);
    let w = one_sample((m.mean, m.sd, m.n), t);
    Some(comparison_of(w, [p.angles_deg.len(), 0], margin, false))
}

/// One point of the calibration curve.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CurvePoint {
    pub mu_r: f64,
    pub angle_deg: f64,
    pub ci95_deg: f64,
    pub runs: usize,
    pub wall_time_s: f64,
    /// Every seed's angle, degrees.
    pub angles_deg: Vec<f64>,
}

/// Run the native ensemble of `base` at rolling friction `mu_r` (`ens`: jobs, threads,
/// reuse of finished runs; `each` after every run, for progress).
pub fn angle_at(
    base: &Scene,
    mu_r: f64,
    seeds: usize,
    out: &Path,
    ens: &EnsembleOptions,
    each: &mut dyn FnMut(),
) -> Result<CurvePoint> {
    let mut pts = angles_at(base, &[mu_r], seeds, out, ens, &mut |_, _| each())?;
    Ok(pts.remove(0))
}

/// The native ensembles of `base` at every rolling friction of `mus`, all runs in one
/// pool of `ens.jobs`, the longest first ([`crate::verify::ensemble::run_batches`]), so that a core that
/// finishes one μr's last seed takes the next μr's first instead of waiting: 5 μr of 3
/// seeds on 2 jobs take 8 rounds of runs instead of 10. `each(k, seed run)` after every
/// run of `mus[k]` (reused or run). The points in `mus` order; the first failed run is
/// the error, once every run has ended.
pub fn angles_at(
    base: &Scene,
    mus: &[f64],
    seeds: usize,
    out: &Path,
    ens: &EnsembleOptions,
    each: &mut dyn FnMut(usize, &SeedRun),
) -> Result<Vec<CurvePoint>> {
    let mut scenes = Vec::with_capacity(mus.len());
    for &mu_r in mus {
        let ov = ensemble::rolling_override(base, mu_r)
            .ok_or_else(|| Error::Input(format!("scene {}: no species to calibrate", base.name)))?;
        scenes.push(scene::load_str(&base.to_toml(), &base.name, &[ov])?);
    }
    let dirs: Vec<_> = mus
        .iter()
        .map(|mu_r| out.join(format!("mu_r-{mu_r}")))
        .collect();
    let all = run_native_pool(&scenes, &dirs, seeds, ens, each)?;
    let mut pts = Vec::with_capacity(mus.len());
    for (&mu_r, runs) in mus.iter().zip(all) {
        let sum = ensemble::summarize(&runs);
        pts.push(CurvePoint {
            mu_r,
            angle_deg: sum.angle_deg.mean,
            ci95_deg: sum.angle_deg.ci95,
            runs: runs.len(),
            wall_time_s: sum.wall_time_s,
            angles_deg: runs.iter().map(|r| r.heap.angle_of_repose_deg).collect(),
        });
    }
    Ok(pts)
}
