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

/// A domain edge longer than this many largest diameters gets a warning (the reference
/// scenes span at most 125).
pub const DOMAIN_WARN_DIAMETERS: f64 = 1000.0;

/// Neighbour-pair tests per second assumed for the warning's estimate.
const PAIR_TESTS_PER_S: f64 = 1e8;

/// Jamming limit of random sequential insertion of equal spheres in 3D: the solid
/// fraction at which no further sphere fits (0.3841; Torquato, Uche and Stillinger,
/// Phys. Rev. E 74, 061308, 2006).
pub const INSERTION_JAMMING_3D: f64 = 0.3841;
/// The same for equal discs in a plane (0.5472; Hinrichsen, Feder and Jøssang,
/// J. Stat. Phys. 44, 793, 1986).
pub const INSERTION_JAMMING_2D: f64 = 0.5472;
/// A feed stream above this share of the jamming limit gets a warning.
pub const FEED_WARN_SHARE: f64 = 0.75;

/// Solid fraction of the feed stream where it leaves the feed region: the solid volume
/// rate (planar: area rate of the discs) over the region's cross-section across gravity
/// times the feed velocity's component along gravity. The feed places its particles at
/// random, without overlap, in the region and they fall out of it, so this is the
/// fraction that the random placement must reach; near the jamming limit of random
/// insertion ([`INSERTION_JAMMING_3D`]) the schedule postpones insertions and a
/// particle that is late or knocked back into the region takes room that later ones
/// were planned into (measured on `bench-pour`: README, Speed). `None` without a feed,
/// with gravity off an axis, or with a feed velocity that does not point down.
pub fn feed_stream_fraction(scene: &Scene) -> Option<f64> {
    let f = scene.feed.as_ref()?;
    let g = scene.gravity;
    let axis = (0..3).find(|&k| g[k] != 0.0)?;
    if (0..3).any(|k| k != axis && g[k] != 0.0) {
        return None;
    }
    let down = f.velocity[axis] * g[axis].signum();
    if down.is_nan() || down <= 0.0 {
        return None;
    }
    let planar = scene.dimension == 2;
    let across: f64 = (0..3)
        .filter(|&k| k != axis && !(planar && k == 1))
        .map(|k| f.region.max[k] - f.region.min[k])
        .product();
    let rates = f.number_rates(scene)?;
    // one particle's mean volume (planar: its disc's mean area) over its size classes
    let measure = |name: &str| -> Option<f64> {
        let sp = scene.species_by_name(name)?;
        if !planar {
            return Some(sp.volume());
        }
        let c = sp.class_diameters();
        Some(
            c.iter()
                .map(|&d| std::f64::consts::PI * d * d / 4.0)
                .sum::<f64>()
                / c.len() as f64,
        )
    };
    let mut solid = rates.coarse * measure(&f.coarse)?;
    if let Some(fine) = &f.fine {
        solid += rates.fine * measure(fine)?;
    }
    let phi = solid / (across * down);
    (phi.is_finite() && across > 0.0).then_some(phi)
}

/// Warnings about a valid scene that would run, but expensively or not as asked: a
/// domain far larger than its particles (e.g. 1 km for 2 mm grains), and a feed whose
/// stream is near the jamming limit of random insertion ([`feed_stream_fraction`]).
pub fn warnings(scene: &Scene) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(phi) = feed_stream_fraction(scene) {
        let jam = if scene.dimension == 2 {
            INSERTION_JAMMING_2D
        } else {
            INSERTION_JAMMING_3D
        };
        if phi > FEED_WARN_SHARE * jam {
            out.push(format!(
                "feed: the stream leaves feed.region at a solid fraction of {phi:.3} (feed rate over the region's cross-section times the feed speed along gravity), {:.0} % of the {jam} at which random insertion jams; insertions will be postponed and wait for room, so the feed lags its schedule (`feed_insert_retries` in metrics.json). Widen feed.region across gravity or raise the feed velocity",
                100.0 * phi / jam
            ));
        }
    }
    domain_warning(scene, &mut out);
    out
}

/// The warning about a domain far larger than its particles.
fn domain_warning(scene: &Scene, out: &mut Vec<String>) {
    let d_max = scene.species.iter().map(|s| s.diameter).fold(0.0, f64::max);
    let dom = &scene.domain;
    let edges: Vec<f64> = (0..3).map(|k| dom.max[k] - dom.min[k]).collect();
    let longest = edges.iter().copied().fold(0.0, f64::max);
    if !(d_max > 0.0 && longest.is_finite() && longest > DOMAIN_WARN_DIAMETERS * d_max) {
        return;
    }
    let g = scene.gravity;
    let gn = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    // Extent of the domain along gravity: how far an escaped particle falls.
    let drop = if gn > 0.0 {
        (0..3).map(|k| edges[k] * (g[k] / gn).abs()).sum::<f64>()
    } else {
        0.0
    };
    let fall = if gn > 0.0 && drop > 0.0 {
        format!(
            " (a free fall of up to {} over {drop:.3e} m)",
            human_duration((2.0 * drop / gn).sqrt())
        )
    } else {
        String::new()
    };
    let n = cost_estimate(scene).map(|c| c.particles).unwrap_or(0.0);
    let tests = 0.5 * n * n;
    let grid = if n >= 2.0 {
        format!(
            ", and while it is far from the rest the neighbour grid stretches over it, so a neighbour-list rebuild may test up to N²/2 = {tests:.2e} pairs (N = {n:.3e} particles), about {} per rebuild at {PAIR_TESTS_PER_S:.0e} tests/s",
            human_duration(tests / PAIR_TESTS_PER_S)
        )
    } else {
        String::new()
    };
    out.push(format!(
        "domain: {longest:.3e} m across, {:.1e} diameters of the largest species (more than {DOMAIN_WARN_DIAMETERS}): a particle that escapes the walls is simulated until it leaves the domain{fall}{grid}; the energy check (measured from the domain's lowest corner) also loses its sensitivity. Shrink [domain] to where the particles can go",
        longest / d_max,
    ));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn preset(name: &str) -> Scene {
        crate::scene::load_any(name, &[]).expect("built-in scene")
    }

    // Arithmetic: bench-pour feeds 2000 spheres of 2 mm a second (8.3776e-6 m³/s)
    // downwards at 0.5 m/s out of a 5.6 mm × 7.6 mm footprint: 8.3776e-6 /
    // (42.56e-6 × 0.5) = 0.3937, above 0.75 of the 0.3841 jamming limit. The report's
    // slot scenes feed 3.17e-6 m³/s through the same footprint: 0.149, no warning.
    #[test]
    fn feed_stream_fraction_flags_the_benchmark_feed_only() {
        let b = preset("bench-pour");
        let phi = feed_stream_fraction(&b).expect("a feed");
        assert!((phi - 0.3937).abs() < 5e-4, "{phi}");
        let w = warnings(&b);
        assert!(
            w.iter()
                .any(|m| m.starts_with("feed:") && m.contains("0.394")),
            "{w:?}"
        );
        for name in [
            "repose-slot-ci",
            "segregation-slot-case3-ci",
            "conical-hopper-ci",
        ] {
            let s = preset(name);
            let phi = feed_stream_fraction(&s).expect("a feed");
            assert!(phi < 0.2, "{name}: {phi}");
            assert!(warnings(&s).is_empty(), "{name}");
        }
        let r = preset("repose-slot-ci");
        let phi = feed_stream_fraction(&r).unwrap();
        assert!((phi - 3.17e-6 / (42.56e-6 * 0.5)).abs() < 1e-3, "{phi}");
        // Planar: the discs' area rate over the region's width along x times the speed,
        // 2000 · π (2 mm)²/4 / (5.6 mm · 0.5 m/s) = 2.244, against the discs' 0.5472.
        let ov = crate::scene::parse_overrides(&["dimension=2".to_string()]).unwrap();
        let p = crate::scene::load_any("bench-pour", &ov).unwrap();
        let phi = feed_stream_fraction(&p).unwrap();
        let expect = 2000.0 * std::f64::consts::PI * 4e-6 / 4.0 / (5.6e-3 * 0.5);
        assert!((phi - expect).abs() < 1e-3 * expect, "{phi} vs {expect}");
        assert!(warnings(&p).iter().any(|m| m.contains("0.5472")));
    }
}
