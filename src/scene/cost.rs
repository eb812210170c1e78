//! What a run would cost, estimated from the scene alone before anything runs: steps,
//! particles (initial plus everything the feed schedules) and particle-steps, with the
//! limits above which validation refuses a scene unless `run.force_cost = true`.

use super::Scene;
use serde::Serialize;

/// The native engine's throughput assumed for estimates, particle-steps per second (the
/// measured figure on this project's 2-core machine is 4e6 to 7e6, `heapseg bench pour`).
pub const NATIVE_PARTICLE_STEPS_PER_S: f64 = 6e6;

/// Most particle-steps (steps × particles, particles counted as all the feed
/// delivers) a scene may ask for without `run.force_cost`: about 200 days of the native
/// engine at its estimated throughput (6e6 particle-steps/s). The largest report-scale
/// preset, `segregation-slot-case3`, asks for 1.1e13 by this (upper-bound) count.
pub const MAX_PARTICLE_STEPS: f64 = 1e14;

/// Most particles a scene may put in the domain (initial plus all the feed delivers)
/// without `run.force_cost`: memory of the particles, contacts and neighbour lists
/// (a few hundred bytes each) stays below tens of GB.
pub const MAX_PARTICLES: f64 = 5e7;

/// What a run would cost, estimated from the scene alone (before anything runs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CostEstimate {
    /// duration / Δt.
    pub steps: f64,
    /// Initial particles plus every particle the feed schedules (an upper bound on the
    /// particles in the domain: none leave).
    pub particles: f64,
    /// steps × particles.
    pub particle_steps: f64,
    /// particle_steps over the native engine's throughput, s.
    pub native_seconds: f64,
}

/// The cost of `scene`, or `None` when it has no usable time step or feed rates (those
/// are refused by validation with their own message).
pub fn cost_estimate(scene: &Scene) -> Option<CostEstimate> {
    let dt = scene.time_step().filter(|d| d.is_finite() && *d > 0.0)?;
    let steps = scene.run.duration / dt;
    let mut particles = scene.particles.len() as f64;
    if let Some(f) = &scene.feed {
        let r = f.number_rates(scene)?;
        particles += (r.coarse + r.fine) * (f.stop_time(&scene.run) - f.start).max(0.0);
    }
    let particle_steps = steps * particles;
    Some(CostEstimate {
        steps,
        particles,
        particle_steps,
        native_seconds: particle_steps / NATIVE_PARTICLE_STEPS_PER_S,
    })
}

/// A duration in words: "3.2 h", "41 days", "1e290 years".
pub fn human_duration(s: f64) -> String {
    if !s.is_finite() {
        return "forever".into();
    }
    let (v, unit) = if s < 120.0 {
        (s, "s")
    } else if s < 7200.0 {
        (s / 60.0, "min")
    } else if s < 2.0 * 86400.0 {
        (s / 3600.0, "h")
    } else if s < 2.0 * 365.25 * 86400.0 {
        (s / 86400.0, "days")
    } else {
        (s / (365.25 * 86400.0), "years")
    };
    if v < 1e4 {
        format!("{v:.3} {unit}")
    } else {
        format!("{v:.1e} {unit}")
    }
}
