//! Live LIGGGHTS runs (they need the `liggghts` binary; CI installs it).
//!
//! Physics: the same Scene runs on LIGGGHTS 3.8 and on heapseg's native engine.
//! - A sphere dropped head-on (no gravity, 1 m/s) onto a plane, and two spheres meeting
//!   head-on at ±1 m/s: both codes use the Hertz spring with the EDEM dashpot and clamp
//!   the normal force at zero (`limitForce on` in the deck), so the rebound speed ratio
//!   must agree within 0.5 %; for e = 0.5 both give about 0.55 (not 0.5: the EDEM β is
//!   exact for a linear spring only). With `restitution_mode = "effective"` the deck passes
//!   a corrected e and LIGGGHTS must rebound at the scene's e (within 0.5 %).
//! - The repose-slot-ci reference scene (≈900 spheres poured into the 10 mm slot with the
//!   moving feed tank): the final dump parses into a Frame holding every fed particle,
//!   all inside the domain, at rest (kinetic energy below the settle threshold), and
//!   heapseg's heap analysis gives an angle of repose between 10° and 50°.
//!
//! - The rolling-hold incline of `tests/dem_rolling_hold.rs` (one 2 mm sphere at rest,
//!   μ = 0.5, μr = 0.3, tan θ = 0.8 μr, e = 0.5, 1 s, Δt = 0.2, 0.1, 0.05 of the Rayleigh
//!   time): see [`rolling_hold_incline_matches_native`].
//!
//! A test skips only when `liggghts` is absent *and* `CI` is unset (it prints why); under
//! CI a missing binary fails the test.

mod common;

use heapseg::engines::{RunOptions, RunResult, liggghts};
use heapseg::scene::{self, Scene};

fn liggghts_present(test: &str) -> bool {
    common::require(
        liggghts::available(),
        &format!(
            "`{}` (apt-get install liggghts)",
            liggghts::liggghts_program()
        ),
        test,
    )
}

fn opts(dir: &std::path::Path) -> RunOptions {
    let mut o = RunOptions::new(dir);
    o.vtk = false;
    o.threads = Some(1);
    o
}

fn run_liggghts(scene: &Scene, dir: &std::path::Path) -> RunResult {
    liggghts::run(scene, &opts(dir)).unwrap_or_else(|e| panic!("liggghts run failed: {e}"))
}

fn run_native(scene: &Scene, dir: &std::path::Path) -> RunResult {
    heapseg::engines::native::run(scene, &opts(dir))
        .unwrap_or_else(|e| panic!("native run failed: {e}"))
}

/// A head-on impact scene: `wall` = sphere onto the plane z = 0, else two spheres.
fn impact_scene(e: f64, mode: &str, wall: bool) -> Scene {
    let particles = if wall {
        r#"
[[particles]]
species = "ball"
position = [0.0, 0.0, 0.0011]
velocity = [0.0, 0.0, -1.0]
"#
    } else {
        r#"
[[particles]]
species = "ball"
position = [-0.0011, 0.0, 0.005]
velocity = [1.0, 0.0, 0.0]

[[particles]]
species = "ball"
position = [0.0011, 0.0, 0.005]
velocity = [-1.0, 0.0, 0.0]
"#
    };
    let walls = if wall {
        r#"
[[walls]]
kind = "plane"
name = "floor"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "steel"
"#
    } else {
        ""
    };
    let text = format!(
        r#"
name = "impact"
dimension = 3
gravity = [0.0, 0.0, 0.0]

[domain]
min = [-0.005, -0.005, -0.0005]
max = [0.005, 0.005, 0.01]

[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poisson_ratio = 0.25

[[materials]]
name = "steel"
density = 7900.0
youngs_modulus = 1e7
poisson_ratio = 0.28

[[pairs]]
materials = ["glass", "glass"]
restitution = {e}
restitution_mode = "{mode}"
friction = 0.5

[[pairs]]
materials = ["glass", "steel"]
restitution = {e}
restitution_mode = "{mode}"
friction = 0.5

[[species]]
name = "ball"
diameter = 0.002
material = "glass"
{walls}{particles}
[run]
time_step = 1e-6
duration = 0.0006
"#
    );
    scene::load_str(&text, "impact", &[]).unwrap_or_else(|e| panic!("{e}"))
}

/// Rebound speed ratio from a final frame.
fn ratio(r: &RunResult, wall: bool) -> f64 {
    let p = &r.final_frame.particles;
    if wall {
        assert_eq!(p.len(), 1);
        p[0].velocity[2] / 1.0
    } else {
        assert_eq!(p.len(), 2, "both spheres must still be there");
        let (a, b) = if p[0].position[0] < p[1].position[0] {
            (p[0], p[1])
        } else {
            (p[1], p[0])
        };
        (b.velocity[0] - a.velocity[0]) / 2.0
    }
}

fn compare(e: f64, mode: &str, wall: bool, name: &str) -> (f64, f64) {
    let sc = impact_scene(e, mode, wall);
    let tmp = tempfile::tempdir().unwrap();
    let t0 = std::time::Instant::now();
    let lig = run_liggghts(&sc, &tmp.path().join("liggghts"));
    let t_lig = t0.elapsed().as_secs_f64();
    let nat = run_native(&sc, &tmp.path().join("native"));
    let (rl, rn) = (ratio(&lig, wall), ratio(&nat, wall));
    eprintln!(
        "{name}: e = {e} ({mode}): rebound ratio LIGGGHTS {rl:.6}, native {rn:.6}, difference {:.4} % (LIGGGHTS {t_lig:.2} s wall, {})",
        100.0 * (rl / rn - 1.0),
        lig.metrics.engine_version
    );
    assert_eq!(lig.metrics.engine, "liggghts");
    assert!(lig.metrics.engine_version.contains("3.8"));
    (rl, rn)
}

#[test]
fn sphere_on_plane_rebounds_like_native() {
    if !liggghts_present("sphere_on_plane_rebounds_like_native") {
        return;
    }
    let (rl, rn) = compare(0.5, "edem", true, "sphere on plane");
    assert!(
        (rl / rn - 1.0).abs() < 0.005,
        "LIGGGHTS {rl} vs native {rn}"
    );
    assert!(
        (rl - 0.55).abs() < 0.01,
        "e = 0.5 should rebound at ≈0.55, got {rl}"
    );
}

#[test]
fn head_on_pair_rebounds_like_native() {
    if !liggghts_present("head_on_pair_rebounds_like_native") {
        return;
    }
    let (rl, rn) = compare(0.5, "edem", false, "two spheres");
    assert!(
        (rl / rn - 1.0).abs() < 0.005,
        "LIGGGHTS {rl} vs native {rn}"
    );
    assert!(
        (rl - 0.55).abs() < 0.01,
        "e = 0.5 should rebound at ≈0.55, got {rl}"
    );
}

#[test]
fn effective_restitution_reaches_the_scene_e() {
    if !liggghts_present("effective_restitution_reaches_the_scene_e") {
        return;
    }
    for wall in [true, false] {
        let (rl, rn) = compare(0.3, "effective", wall, "effective mode");
        assert!(
            (rl / rn - 1.0).abs() < 0.005,
            "LIGGGHTS {rl} vs native {rn}"
        );
        assert!(
            (rl / 0.3 - 1.0).abs() < 0.005,
            "effective e = 0.3, got {rl}"
        );
    }
}

#[test]
fn repose_heap_dump_parses_into_a_settled_frame() {
    if !liggghts_present("repose_heap_dump_parses_into_a_settled_frame") {
        return;
    }
    let sc = scene::load_any("repose-slot-ci", &[]).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let t0 = std::time::Instant::now();
    let r = run_liggghts(&sc, tmp.path());
    let wall = t0.elapsed().as_secs_f64();
    let feed = sc.feed.as_ref().unwrap();
    let rates = feed.number_rates(&sc).unwrap();
    let expected = ((rates.coarse + rates.fine) * (feed.stop_time(&sc.run) - feed.start)).round();
    let f = &r.final_frame;
    eprintln!(
        "repose-slot-ci on LIGGGHTS: {} particles, stop {}, t = {:.3} s, {:.1} s wall",
        f.len(),
        r.metrics.stop_reason,
        f.time,
        wall
    );
    assert_eq!(
        f.len() as f64,
        expected,
        "every fed particle is in the final frame"
    );
    for p in &f.particles {
        assert!(sc.domain.contains(p.position), "{p:?} outside the domain");
        assert_eq!(p.species, 0);
        assert!((p.radius - 0.001).abs() < 1e-15);
        assert!(p.omega.is_some());
    }
    let dens = [2500.0];
    let ke = f.kinetic_energy(&dens);
    let thr = sc.run.settle.unwrap().kinetic_energy;
    assert_eq!(r.metrics.stop_reason, "settled");
    assert!(
        ke < thr,
        "final kinetic energy {ke} J ≥ settle threshold {thr} J"
    );
    // the heap rests on the floor and reaches above the initial feed region's bottom
    let top = f
        .particles
        .iter()
        .map(|p| p.position[2] + p.radius)
        .fold(0.0f64, f64::max);
    assert!(
        top > feed.region.min[2],
        "heap top {top} m: the tank had to rise above the initial region"
    );
    // the periodic dumps parse too, with time increasing
    let post = tmp.path().join(liggghts::WORK_DIR).join("post");
    let mut dumps: Vec<_> = std::fs::read_dir(&post)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("dump.")
        })
        .collect();
    dumps.sort();
    assert!(dumps.len() >= 10, "{} periodic dumps", dumps.len());
    let frames = liggghts::dump::read_dumps(&dumps).unwrap();
    assert_eq!(frames.len(), dumps.len());
    let metrics_ke = &r.metrics.kinetic_energy;
    assert!(metrics_ke.len() > 10);
    // the same analysis as for every engine: the angle of repose of the LIGGGHTS heap
    let heap = heapseg::analysis::heap::analyze(f, &sc).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "repose-slot-ci on LIGGGHTS: angle of repose {:.2}° ± {:.2}°",
        heap.angle_of_repose_deg, heap.angle_stderr_deg
    );
    assert!(
        heap.angle_of_repose_deg > 10.0 && heap.angle_of_repose_deg < 50.0,
        "angle {}",
        heap.angle_of_repose_deg
    );
    assert!(heap.angle_stderr_deg.is_finite());
}

fn load(name: &str, set: &[&str]) -> Scene {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let ov = scene::parse_overrides(&set).unwrap();
    scene::load_any(name, &ov).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn cone_mesh_and_binary_feed_run() {
    if !liggghts_present("cone_mesh_and_binary_feed_run") {
        return;
    }
    // a short pour into the conical hopper: the STL cone, two particle templates
    let sc = load(
        "conical-hopper-ci",
        &[
            "run.duration=0.12",
            "feed.stop=0.12",
            "run.output_interval=0.06",
        ],
    );
    let tmp = tempfile::tempdir().unwrap();
    let t0 = std::time::Instant::now();
    let r = run_liggghts(&sc, tmp.path());
    let f = &r.final_frame;
    eprintln!(
        "conical-hopper-ci (0.12 s) on LIGGGHTS: {} particles, {:.1} s wall, warnings {:?}",
        f.len(),
        t0.elapsed().as_secs_f64(),
        r.metrics.extra.get("liggghts_warnings")
    );
    assert!(f.len() > 50, "{} particles", f.len());
    let fines = f.particles.iter().filter(|p| p.species == 1).count();
    assert!(fines > 0 && fines < f.len(), "{fines} fines of {}", f.len());
    for p in &f.particles {
        assert!(sc.domain.contains(p.position), "{p:?}");
        // inside the cone (faceting ±1 % of the fine radius; overlap with the wall is
        // far below a radius)
        let z = p.position[2];
        let r_cone = 0.01 + (0.0388675 - 0.01) * z / 0.05;
        let rho = (p.position[0].powi(2) + p.position[1].powi(2)).sqrt();
        assert!(
            rho < r_cone,
            "particle {} at rho {rho} outside the cone {r_cone}",
            p.id
        );
        assert!(z > 0.0);
    }
}

#[test]
fn two_mpi_ranks_split_across_the_slot() {
    if !liggghts_present("two_mpi_ranks_split_across_the_slot") {
        return;
    }
    let sc = load(
        "segregation-slot-case2-ci",
        &[
            "run.duration=0.05",
            "feed.stop=0.05",
            "run.output_interval=0.025",
        ],
    );
    let tmp = tempfile::tempdir().unwrap();
    let mut o = opts(tmp.path());
    o.ranks = Some(2);
    let t0 = std::time::Instant::now();
    let r = liggghts::run(&sc, &o).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "segregation-slot-case2-ci (0.05 s) on 2 ranks: {} particles, {:.1} s wall",
        r.final_frame.len(),
        t0.elapsed().as_secs_f64()
    );
    assert_eq!(r.metrics.extra["processors"], serde_json::json!([1, 2, 1]));
    assert_eq!(r.metrics.extra["ranks"], serde_json::json!(2));
    let log = std::fs::read_to_string(tmp.path().join("liggghts/output.log")).unwrap();
    assert!(log.contains("1 by 2 by 1 MPI processor grid"), "{log}");
    assert!(r.final_frame.len() > 20);
    let ids: Vec<u64> = r.final_frame.particles.iter().map(|p| p.id).collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "sorted, unique ids");
}

#[test]
fn planar_scene_stays_in_its_plane() {
    if !liggghts_present("planar_scene_stays_in_its_plane") {
        return;
    }
    let text = liggghts::docs::FEATURE_SCENE;
    let mut sc = scene::load_str(text, "features", &[]).unwrap();
    sc.run.duration = 0.1;
    let tmp = tempfile::tempdir().unwrap();
    let r = run_liggghts(&sc, tmp.path());
    let f = &r.final_frame;
    assert!(f.len() > 5, "{}", f.len());
    let y = sc.plane_y();
    let wmax = f
        .particles
        .iter()
        .map(|p| p.omega.unwrap()[1].abs())
        .fold(0.0f64, f64::max);
    for p in &f.particles {
        assert!((p.position[1] - y).abs() <= 1e-9 * 0.01, "{p:?}");
        assert_eq!(p.velocity[1], 0.0, "{p:?}");
        let w = p.omega.unwrap();
        assert!(
            w[0].abs() <= 1e-6 * wmax.max(1.0) && w[2].abs() <= 1e-6 * wmax.max(1.0),
            "{p:?}"
        );
    }
}

/// Δx down the slope at 0.5 s and at the end of a 1 s LIGGGHTS run of `sc` (frames every
/// 0.5 s), and the native engine's for the same scene.
fn incline_x(sc: &Scene) -> ([f64; 2], [f64; 2]) {
    let tmp = tempfile::tempdir().unwrap();
    let r = run_liggghts(sc, tmp.path());
    assert_eq!(r.final_frame.len(), 1);
    let mut sim = heapseg::dem::Sim::<heapseg::math::D3>::new(sc).unwrap();
    let dt = sim.dt();
    let x0 = sc.particles[0].position[0];
    let post = tmp.path().join(liggghts::WORK_DIR).join("post");
    let half = (0.5 / dt).round() as u64;
    let mut at_half = None;
    for e in std::fs::read_dir(&post).unwrap().flatten() {
        for f in liggghts::dump::read_dump(e.path()).unwrap() {
            if f.timestep == half {
                at_half = Some(f.atoms[0].position[0] - x0);
            }
        }
    }
    let lig = [
        at_half.expect("a dump at 0.5 s"),
        r.final_frame.particles[0].position[0] - x0,
    ];
    sim.run_until(0.5).unwrap();
    let n_half = sim.frame().particles[0].position[0] - x0;
    sim.run_until(1.0).unwrap();
    (lig, [n_half, sim.frame().particles[0].position[0] - x0])
}

/// LIGGGHTS 3.8 on the rolling-hold incline (issue 14): its `rolling_friction cdt` (the
/// relative-ω CDT, a torque of constant size μr F_n R* against ω_r, with no cap at all)
/// creeps, like the native `cdt-relative` (capped at I|ω_r|/Δt), at a rate proportional
/// to Δt; its `epsd2` holds, like the native `epsd`.
///
/// - `cdt-relative` vs `rolling_friction cdt`: the native rate is exactly τ_o Δt/I (the
///   cap stops the rotation every step and the tangential force's torque τ_o = F_t L
///   restarts it, `tests/dem_rolling_hold.rs`). Without the cap, ω_{n+½} jumps by
///   (±T + τ_o) Δt/I every step and rattles in a band of that width around zero; its
///   mean, the creep, is again of order τ_o Δt/I but set by the limit cycle that the
///   rattle forms with the tangential spring. Measured here (e = 0.5): LIGGGHTS creeps at
///   0.91–0.95 of the native rate, and the native engine with the cap taken out (the
///   LIGGGHTS rule; a temporary patch, `docs/measured/rolling-hold/README.md`) at
///   0.89–0.94, LIGGGHTS within 3.3 % of it — so the difference is the cap, not a
///   different physics. Hence the margin: LIGGGHTS' rate within [0.85, 1.0] of the
///   native one (the uncapped spread with that 3.3 % below it; above the capped rate it
///   has not been seen), and each halving of Δt halves it within 10 % (1.93, 2.00
///   measured; a hold would give 0, a Δt-independent creep 1).
/// - `epsd` vs `epsd2`: both hold (no motion over the last half second beyond 1e-12 m)
///   after the same plastic slip of the step load, so their static displacements agree
///   within 1 % (0.3 % measured).
#[test]
fn rolling_hold_incline_matches_native() {
    if !liggghts_present("rolling_hold_incline_matches_native") {
        return;
    }
    let mut prev: Option<f64> = None;
    for fr in [0.2, 0.1, 0.05] {
        let sc = common::incline_hold(3, "cdt-relative", 0.5, 0.24, fr, 1.0, 0.5).load();
        let (lig, nat) = incline_x(&sc);
        let (rl, rn) = ((lig[1] - lig[0]) / 0.5, (nat[1] - nat[0]) / 0.5);
        eprintln!(
            "cdt-relative, Δt = {fr} T_R: rolled in 1 s LIGGGHTS {:.4e} m, native {:.4e} m; creep over the last 0.5 s LIGGGHTS {rl:.4e} m/s, native {rn:.4e} m/s (ratio {:.4})",
            lig[1],
            nat[1],
            rl / rn
        );
        assert!(rn > 0.0);
        assert!(
            rl / rn > 0.85 && rl / rn <= 1.0,
            "LIGGGHTS {rl} vs native {rn} m/s"
        );
        if let Some(p) = prev {
            let q = p / rl;
            assert!((q / 2.0 - 1.0).abs() < 0.1, "halving Δt: creep ratio {q}");
        }
        prev = Some(rl);
        let sc = common::incline_hold(3, "epsd", 0.5, 0.24, fr, 1.0, 0.5).load();
        let (lig, nat) = incline_x(&sc);
        eprintln!(
            "epsd, Δt = {fr} T_R: displacement LIGGGHTS {:.5e} m, native {:.5e} m; over the last 0.5 s LIGGGHTS {:.1e} m, native {:.1e} m",
            lig[1],
            nat[1],
            lig[1] - lig[0],
            nat[1] - nat[0]
        );
        assert!((lig[1] - lig[0]).abs() < 1e-12 && (nat[1] - nat[0]).abs() < 1e-12);
        assert!((lig[1] / nat[1] - 1.0).abs() < 0.01, "{lig:?} vs {nat:?}");
    }
}

/// LIGGGHTS 3.8 on the squeezed sphere of issue 14 (`common::squeezed_sphere` with μ = 0.5: four
/// walls, 1 rad/s at t = 0, 3 ms) at Δt = 0.1 and 0.2 T_R. LIGGGHTS' `rolling_friction cdt`
/// has no cap. At 0.2 T_R it spins the sphere up on the first step (27 rad/s measured,
/// not understood) and then damps it: 5e-12 rad/s at 3 ms. The native `cdt-relative`
/// shares its cap among a particle's contacts (since 2026-12-25): at 0.1 T_R it damps the
/// spin as LIGGGHTS does; at 0.2 T_R its dead-beat damper still drives the sphere's fastest
/// rotational mode (`tests/dem_rolling_hold.rs`, `docs/measured/rolling-multicontact/
/// README.md`). Asserted: LIGGGHTS below 1e-6 rad/s at 3 ms at both steps; the native run
/// below 1e-6 at 0.1 T_R and above 1 rad/s at 0.2 T_R, over its last four steps (the
/// native motion alternates in sign, so one step could catch it near 0). So the codes
/// agree at the smaller step and are seen to differ at the larger one, and a native fix
/// of the latter shows up as this test failing.
#[test]
fn squeezed_sphere_liggghts_and_native_cdt_relative_damp_the_spin_at_a_tenth_of_t_r() {
    let name = "squeezed_sphere_liggghts_and_native_cdt_relative_damp_the_spin_at_a_tenth_of_t_r";
    if !liggghts_present(name) {
        return;
    }
    for fraction in [0.1, 0.2] {
        let sc = common::squeezed_sphere(3, "cdt-relative", 0.3, fraction, 0.5).load();
        let tmp = tempfile::tempdir().unwrap();
        let r = run_liggghts(&sc, tmp.path());
        assert_eq!(r.final_frame.len(), 1);
        let w_lig = r.final_frame.particles[0].omega.unwrap()[1].abs();
        let w = common::omega_y_per_step::<heapseg::math::D3>(&sc);
        let w_nat = w[w.len() - 4..].iter().fold(0.0f64, |m, x| m.max(x.abs()));
        eprintln!(
            "squeezed sphere at {fraction} T_R, t = {:.4e} s: LIGGGHTS |ω| {w_lig:.3e} rad/s, native cdt-relative (last 4 steps) {w_nat:.3e} rad/s",
            r.final_frame.time
        );
        // the native run's step: its step count over the same duration
        let dt = sc.run.duration / w.len() as f64;
        assert!((r.final_frame.time - sc.run.duration).abs() < 2.0 * dt);
        assert!(
            w_lig < 1e-6,
            "LIGGGHTS at {fraction} T_R: {w_lig} rad/s left after 3 ms"
        );
        if fraction < 0.15 {
            assert!(w_nat < 1e-6, "native at {fraction} T_R: {w_nat} rad/s left");
        } else {
            assert!(
                w_nat > 1.0,
                "native at {fraction} T_R: {w_nat} rad/s: the documented fast-mode growth is gone"
            );
        }
    }
}
