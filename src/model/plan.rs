//! The run plan: the time step, the number of steps and outputs, and the critical-step
//! checks every engine applies before it runs (and `scene check` and both exporters
//! before they write anything), so the same scene means the same thing everywhere.
//!
//! Steps: a run of `run.duration` takes round(duration / Δt) steps; frames are written
//! every round(output_interval / Δt) steps (at least 1), and the final frame always.
//!
//! # Critical steps (report Section 2.1.4)
//! - Rayleigh: T_R = π R √(ρ/G) / (0.1631 ν + 0.8766) of the smallest species
//!   ([`crate::scene::Scene::rayleigh_time`]).
//! - Hertz: the stability limit 2/ω_max of velocity Verlet for the stiffest mode of a
//!   close-packed assembly of the stiffest contacts the scene can produce. Each contact —
//!   any pair of species and any species–wall pair — is linearised at the largest overlap
//!   of a head-on impact at the scene's largest speed v_max:
//!   δ_max = (15 m* v² / (16 E* √R*))^{2/5}, k = dF/dδ = 2 E* √(R* δ_max). A particle
//!   with z such contacts has modes up to ω_max² = z k / m*; with the largest coordination
//!   of equal spheres, z = 12: Δt_H = 2 √(m*/k) / √12 (about 1/7 of the Hertz contact
//!   duration at v_max). The single-contact limit 2 √(m*/k) alone resolves a collision in
//!   two steps, and piles at 0.9 of it blow up (`tests/dem_extremes.rs`).
//!   v_max is the largest of the feed speed, initial particle speeds and wall speeds plus
//!   the free-fall speed √(2 |g| H) over the domain's height H along g (at least 1 mm/s).
//!
//! A step above min(T_R, Δt_H) is refused unless `run.force_time_step` is set.

use super::hertz::hertz_max_overlap;
use super::mesh::norm;
use super::pairs::PairTable;
use crate::error::{Error, Result};
use crate::scene::Scene;
use serde::Serialize;

/// Largest coordination number of equal spheres (the Hertz critical step's z).
pub const MAX_COORDINATION: f64 = 12.0;

/// The critical time steps of a scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CriticalSteps {
    /// Rayleigh time of the smallest species, s.
    pub rayleigh: f64,
    pub rayleigh_species: String,
    /// Verlet limit of a close-packed assembly of the stiffest Hertz contacts at v_max, s.
    pub hertz: f64,
    /// Which pair ("a/b" or "a/wall:N").
    pub hertz_pair: String,
    /// The speed estimate used, m/s.
    pub v_max: f64,
}

impl CriticalSteps {
    /// min(T_R, Δt_H).
    pub fn critical(&self) -> f64 {
        self.rayleigh.min(self.hertz)
    }
}

/// The scene's largest speed estimate (see module docs).
pub fn speed_estimate(scene: &Scene) -> f64 {
    let g = norm(scene.gravity);
    let h = if g > 0.0 {
        (0..3)
            .map(|k| (scene.gravity[k] / g).abs() * (scene.domain.max[k] - scene.domain.min[k]))
            .sum::<f64>()
    } else {
        0.0
    };
    let fall = (2.0 * g * h).sqrt();
    let mut v: f64 = 0.0;
    if let Some(f) = &scene.feed {
        v = v.max(norm(f.velocity));
    }
    for p in &scene.particles {
        v = v.max(norm(p.velocity));
    }
    let wall = scene
        .walls
        .iter()
        .map(|w| norm(w.velocity()))
        .fold(0.0, f64::max);
    (v + fall + wall).max(1e-3)
}

/// Rayleigh and Hertz critical steps.
pub fn critical_steps(scene: &Scene) -> Result<CriticalSteps> {
    critical_steps_of(scene, &PairTable::new(scene)?)
}

/// Rayleigh and Hertz critical steps from an already derived pair table.
pub fn critical_steps_of(scene: &Scene, pairs: &PairTable) -> Result<CriticalSteps> {
    let (rayleigh, rs) = scene
        .rayleigh_time()
        .ok_or_else(|| Error::Input("scene has no species with a valid material".into()))?;
    let v = speed_estimate(scene);
    let mut hertz = f64::INFINITY;
    let mut which = String::new();
    let mut consider = |m_star: f64, r_star: f64, e_star: f64, name: String| {
        let d = hertz_max_overlap(m_star, r_star, e_star, v);
        let k = 2.0 * e_star * (r_star * d).sqrt();
        let t = 2.0 * (m_star / k).sqrt() / MAX_COORDINATION.sqrt();
        if t < hertz {
            hertz = t;
            which = name;
        }
    };
    // Over size classes (species without `size_spread`), named by species, with the
    // class diameter of a polydisperse one.
    let classes = scene.size_classes();
    let name = |a: usize| {
        let c = &classes[a];
        let sp = &scene.species[c.species];
        if sp.polydisperse() {
            format!("{}[d={:e}]", sp.name, c.diameter)
        } else {
            sp.name.clone()
        }
    };
    for a in 0..classes.len() {
        for b in a..classes.len() {
            let p = pairs.species(a, b);
            consider(
                p.m_star,
                p.r_star,
                pairs.material_of(p).e_star,
                format!("{}/{}", name(a), name(b)),
            );
        }
        for w in 0..scene.walls.len() {
            let p = pairs.wall(a, w);
            consider(
                p.m_star,
                p.r_star,
                pairs.material_of(p).e_star,
                format!("{}/wall:{w}", name(a)),
            );
        }
    }
    Ok(CriticalSteps {
        rayleigh,
        rayleigh_species: rs.to_string(),
        hertz,
        hertz_pair: which,
        v_max: v,
    })
}

/// What an engine runs: the checked time step, the step counts and the critical steps.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunPlan {
    /// Δt, s.
    pub dt: f64,
    /// round(duration / Δt).
    pub steps: u64,
    /// Steps between frames (`None`: only the final frame).
    pub output_every: Option<u64>,
    pub critical: CriticalSteps,
}

impl RunPlan {
    /// The plan of a scene from its pair table; a time step above the critical one is
    /// refused (exit 2) unless `run.force_time_step`.
    pub fn new(scene: &Scene, pairs: &PairTable) -> Result<Self> {
        let critical = critical_steps_of(scene, pairs)?;
        let dt = checked_step(scene, &critical)?;
        let steps = (scene.run.duration / dt).round() as u64;
        let output_every = (scene.run.output_interval > 0.0)
            .then(|| ((scene.run.output_interval / dt).round() as u64).max(1));
        Ok(Self {
            dt,
            steps,
            output_every,
            critical,
        })
    }

    /// Δt as a fraction of the Rayleigh time.
    pub fn rayleigh_fraction(&self) -> f64 {
        self.dt / self.critical.rayleigh
    }
}

/// The scene's time step, refused when above the critical one (unless forced).
pub fn checked_time_step(scene: &Scene) -> Result<(f64, CriticalSteps)> {
    let crit = critical_steps(scene)?;
    let dt = checked_step(scene, &crit)?;
    Ok((dt, crit))
}

fn checked_step(scene: &Scene, crit: &CriticalSteps) -> Result<f64> {
    let dt = scene
        .time_step()
        .ok_or_else(|| Error::Input("run: needs time_step or time_step_fraction".into()))?;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::Input(format!(
            "run.time_step = {dt}: must be positive"
        )));
    }
    if dt > crit.critical() && !scene.run.force_time_step {
        return Err(Error::Input(format!(
            "run.time_step = {dt:e} s is above the critical step {:e} s (Rayleigh time {:e} s of \"{}\"; Hertz limit {:e} s of the {} contact at {:.3} m/s); use a smaller step (0.1–0.3 of critical is typical) or set run.force_time_step = true",
            crit.critical(),
            crit.rayleigh,
            crit.rayleigh_species,
            crit.hertz,
            crit.hertz_pair,
            crit.v_max
        )));
    }
    Ok(dt)
}

/// The cost estimate lives with the scene (validation refuses absurd scenes with it, and
/// the scene is below the model); re-exported here where the run plan is.
pub use crate::scene::cost::{
    CostEstimate, MAX_PARTICLE_STEPS, MAX_PARTICLES, cost_estimate, human_duration,
};
