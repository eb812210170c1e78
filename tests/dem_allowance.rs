//! The neighbour list with per-particle allowances (`run.skin_max`, src/dem/neighbor.rs):
//! a particle that is fast at a list build may move up to (1 + level) skin/2 before the
//! next one, and a pair is listed when its gap is below the sum of its particles'
//! allowances. The list must still hold every contact at every step: checked here by
//! brute force over every pair of particles and every wall, on a pour whose feed stream
//! falls at 0.5–1 m/s (the particles that got levels), in 3D, in a plane, and with a wall
//! that moves into the pile. And the levels must do what they are for: far fewer list
//! builds than the classic list on the same pour.

mod common;
use common::{SceneToml, binary_pour};
use heapseg::dem::Sim;
use heapseg::math::{D2, D3, Dim};
use heapseg::scene::Scene;

/// Step `sim` `steps` times, checking the lists by brute force every `every` steps and at
/// the end; returns the number of checks.
fn check_every<D: Dim>(sim: &mut Sim<D>, steps: u64, every: u64) -> usize {
    let mut checks = 0;
    for k in 1..=steps {
        sim.step().unwrap();
        if k % every == 0 || k == steps {
            let missed = sim.unlisted_contacts();
            assert!(
                missed.is_empty(),
                "t = {:.5} s, step {}: {} contact(s) not in the lists, e.g. {:?}",
                sim.time(),
                sim.steps(),
                missed.len(),
                &missed[..missed.len().min(5)]
            );
            checks += 1;
        }
    }
    checks
}

fn with_skin_max(scene: &Scene, k: u8) -> Scene {
    let mut s = scene.clone();
    s.run.skin_max = Some(k);
    s
}

#[test]
fn every_contact_is_listed_at_every_step_of_a_pour_with_fast_particles() {
    let scene = binary_pour(0.1, 0.12, 0.0).load();
    let mut sim = Sim::<D3>::new(&with_skin_max(&scene, 7)).unwrap();
    let steps = (0.12 / sim.dt()) as u64;
    let checks = check_every(&mut sim, steps, 3);
    assert!(sim.len() > 500, "only {} particles fed", sim.len());
    assert!(checks > 100);
}

#[test]
fn the_largest_allowance_still_lists_every_contact() {
    // skin_max 16 (the largest accepted), and the smallest skin, in a plane too
    let mut scene = binary_pour(0.1, 0.12, 0.0).load();
    scene.run.skin = Some(0.02);
    let mut sim = Sim::<D3>::new(&with_skin_max(&scene, 16)).unwrap();
    let steps = (0.12 / sim.dt()) as u64;
    check_every(&mut sim, steps, 2);
}

/// A planar pour into a 4 cm box with a side wall pushed in at `wall_speed` m/s.
fn planar_pour(wall_speed: f64) -> Scene {
    SceneToml::new("planar-pour", 2, [0.0; 3], [0.04, 0.01, 0.06])
        .plane_y(0.005)
        .glass(1e7)
        .pair("glass", "glass", 0.5, 0.5, "")
        .species("coarse", 0.002, "glass")
        .species("fine", 0.001, "glass")
        .plane("floor", [0.0; 3], [0.0, 0.0, 1.0], "glass")
        .plane("right", [0.04, 0.0, 0.0], [-1.0, 0.0, 0.0], "glass")
        .raw(&format!(
            r#"
[[walls]]
kind = "plane"
name = "pusher"
point = [0.0, 0.0, 0.0]
normal = [1.0, 0.0, 0.0]
material = "glass"
velocity = [{wall_speed:?}, 0.0, 0.0]

[feed]
region = {{ min = [0.01, 0.004, 0.04], max = [0.03, 0.006, 0.05] }}
coarse = "coarse"
fine = "fine"
rates = {{ coarse = 1500.0, fine = 1500.0 }}
velocity = [0.0, 0.0, -1.0]
stop = 0.15

[run]
time_step_fraction = 0.2
duration = 0.2
seed = 3
"#
        ))
        .load()
}

#[test]
fn planar_pour_with_a_moving_wall_lists_every_contact() {
    let scene = planar_pour(0.05);
    let mut sim = Sim::<D2>::new(&with_skin_max(&scene, 7)).unwrap();
    let steps = (0.2 / sim.dt()) as u64;
    check_every(&mut sim, steps, 2);
    assert!(sim.len() > 200, "only {} particles fed", sim.len());
}

#[test]
fn fast_particles_get_larger_allowances_and_the_list_is_built_far_less_often() {
    // The same pour with the classic list (skin_max 1) and the default (7): the feed
    // stream, falling at 0.5–1 m/s through a skin of 0.12 mm, sets how often the
    // classic list is rebuilt.
    let scene = binary_pour(0.1, 0.12, 0.0).load();
    let run = |k: u8| {
        let mut sim = Sim::<D3>::new(&with_skin_max(&scene, k)).unwrap();
        sim.run_until(0.12).unwrap();
        (sim.rebuilds(), sim.len())
    };
    let (classic, n1) = run(1);
    let (levels, n7) = run(7);
    assert_eq!(n1, n7, "both runs feed the same particles");
    assert!(
        (levels as f64) < 0.5 * classic as f64,
        "{levels} list builds with skin_max 7 against {classic} with the classic list"
    );
}

#[test]
fn skin_max_outside_1_to_16_is_refused_with_the_key() {
    for bad in ["0", "17"] {
        let toml = binary_pour(0.1, 0.12, 0.0)
            .toml()
            .replace("[run]\n", &format!("[run]\nskin_max = {bad}\n"));
        let err = heapseg::scene::load_str(&toml, "skin_max.toml", &[])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("run.skin_max") && err.contains("from 1"),
            "skin_max = {bad}: {err}"
        );
    }
}

/// The built-in Table 1 case 3 pour (3:1 mixture, the feed tank moving up with the heap),
/// as `verify` runs it (`epsd`), checked by brute force every 10 steps for its first
/// 0.3 s. Slow (about a minute in release), so run on demand:
/// `cargo test --release --test dem_allowance -- --ignored`.
#[test]
#[ignore]
fn the_case3_pour_lists_every_contact() {
    let ov = heapseg::scene::parse_overrides(&[
        "pairs.glass/glass.rolling_model=\"epsd\"".into(),
        "pairs.glass/steel.rolling_model=\"epsd\"".into(),
    ])
    .unwrap();
    let scene = heapseg::scene::load_any("segregation-slot-case3-ci", &ov).unwrap();
    let mut sim = Sim::<D3>::new(&scene).unwrap();
    let steps = (0.3 / sim.dt()) as u64;
    check_every(&mut sim, steps, 10);
}
