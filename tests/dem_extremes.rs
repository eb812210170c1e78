//! Stability at the extremes.
//!
//! Physics/numerics: a pile of spheres dropped into a box must settle — no blow-up, the
//! mechanical energy (kinetic + gravitational) never above its initial value (contacts
//! only dissipate), and the pile at rest at the end (mean speed below 1 mm/s) — for time
//! steps from 0.05 to 0.9 of the critical step (min of the Rayleigh time and the Verlet
//! limit of a close-packed assembly of Hertz contacts, `dem::integrate`), for e = 0.06 and 0.99, μr = 0 and 1, and size ratios
//! 1, 3 and 10. A step above the critical one is refused unless forced; a forced step far
//! above it stops with an error naming a particle and writes the last good frame.

use heapseg::dem::Sim;
use heapseg::engines::RunOptions;
use heapseg::error::Error;
use heapseg::math::D3;
mod common;
use common::SceneToml;
use heapseg::scene::Scene;

struct Case {
    n: usize,
    dt_fraction: f64,
    e: f64,
    mu_r: f64,
    ratio: f64,
    duration: f64,
}

const DC: f64 = 0.002;
const BOX: f64 = 0.03;

fn pile_scene(c: &Case, dt: Option<f64>, force: bool) -> Scene {
    let df = DC / c.ratio;
    let model = if c.mu_r > 0.0 { "cdt" } else { "none" };
    let mut s = SceneToml::new("pile", 3, [0.0; 3], [BOX, BOX, 0.1])
        .material("g", 2500.0, 1e6, 0.25)
        .pair(
            "g",
            "g",
            c.e,
            0.5,
            &format!(
                "rolling_friction = {:?}\nrolling_model = \"{model}\"",
                c.mu_r
            ),
        )
        .species("c", DC, "g")
        .species("f", df, "g")
        .open_box([0.0; 3], [BOX, BOX, 0.1], "g");
    // A loose lattice with a deterministic jitter; with a size ratio, the upper half of the
    // sites holds fines (they percolate into the coarse bed; a coarse falling onto a fine
    // on the floor would crush it far beyond a Hertz contact with these soft materials).
    let a = 1.05 * DC;
    let per = ((BOX - DC) / a).floor() as usize;
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.04 * DC
    };
    for k in 0..c.n {
        let (ix, iy, iz) = (k % per, (k / per) % per, k / (per * per));
        let sp = if c.ratio > 1.0 && 2 * k >= c.n {
            "f"
        } else {
            "c"
        };
        let x = DC * 0.55 + ix as f64 * a + rnd();
        let y = DC * 0.55 + iy as f64 * a + rnd();
        let z = DC * 0.55 + iz as f64 * a;
        s = s.raw(&format!(
            "[[particles]]\nspecies = \"{sp}\"\nposition = [{x:e}, {y:e}, {z:e}]\n"
        ));
    }
    let step = match dt {
        Some(dt) => format!("time_step = {dt:e}"),
        None => format!("time_step_fraction = {}", c.dt_fraction),
    };
    s.raw(&format!(
        "[run]\n{step}\nforce_time_step = {force}\nduration = {}\n",
        c.duration
    ))
    .load()
}

/// Run a pile with the step at `dt_fraction` of the critical one.
fn settle(c: &Case) {
    // The critical step depends on the scene only; build once to read it.
    let probe = pile_scene(c, Some(1e-7), false);
    let crit = heapseg::model::plan::critical_steps(&probe).unwrap();
    let dt = c.dt_fraction * crit.critical();
    let scene = pile_scene(c, Some(dt), false);
    let mut sim = Sim::<D3>::new(&scene).unwrap();
    let e0 = sim.mechanical_energy();
    let mass: f64 = {
        let f = sim.frame();
        f.particles
            .iter()
            .map(|p| 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * p.radius.powi(3))
            .sum()
    };
    let mut e_max: f64 = e0;
    let mut history = Vec::new();
    while sim.time() < c.duration {
        let next = sim.time() + 0.01;
        if ((next * 100.0).round() as u64).is_multiple_of(10) {
            history.push(format!(
                "{:.2e}",
                (2.0 * sim.kinetic_energy() / mass).sqrt()
            ));
        }
        sim.run_until(next).unwrap_or_else(|e| {
            panic!(
                "n={} dt={} e={} μr={} ratio={}: {e}",
                c.n, c.dt_fraction, c.e, c.mu_r, c.ratio
            )
        });
        e_max = e_max.max(sim.mechanical_energy());
    }
    let ke = sim.kinetic_energy();
    let mean_speed = (2.0 * ke / mass).sqrt();
    println!("mean speed every 0.1 s: {}", history.join(" "));
    println!(
        "n = {}, dt = {:.2} × critical ({:.3e} s), e = {}, μr = {}, ratio {}: {} steps, max E/E0 = {:.6}, final mean speed {:.2e} m/s, removed {}",
        c.n,
        c.dt_fraction,
        crit.critical(),
        c.e,
        c.mu_r,
        c.ratio,
        sim.steps(),
        e_max / e0,
        mean_speed,
        sim.removed()
    );
    assert_eq!(sim.removed(), 0);
    assert_eq!(sim.len(), c.n);
    assert!(e_max <= e0 * (1.0 + 1e-9), "energy grew: {}", e_max / e0);
    assert!(mean_speed < 1e-3, "pile not at rest: {mean_speed} m/s");
}

const BASE: Case = Case {
    n: 1000,
    dt_fraction: 0.9,
    e: 0.5,
    mu_r: 0.1,
    ratio: 1.0,
    duration: 0.6,
};

#[test]
fn pile_of_1000_at_09_and_005_of_critical() {
    settle(&BASE);
    settle(&Case {
        n: 300,
        dt_fraction: 0.05,
        ..BASE
    });
}

#[test]
fn restitution_extremes() {
    for e in [0.06, 0.99] {
        settle(&Case {
            n: 300,
            e,
            duration: if e > 0.9 { 1.5 } else { 0.6 },
            ..BASE
        });
    }
}

#[test]
fn rolling_friction_extremes() {
    for mu_r in [0.0, 1.0] {
        // Without rolling resistance the spheres of the bottom layer roll on the flat floor
        // until collisions have taken their energy: a longer run.
        settle(&Case {
            n: 300,
            mu_r,
            duration: if mu_r == 0.0 { 1.5 } else { 0.6 },
            ..BASE
        });
    }
}

#[test]
fn size_ratios() {
    for ratio in [3.0, 10.0] {
        settle(&Case {
            n: 300,
            ratio,
            ..BASE
        });
    }
}

#[test]
fn step_above_critical_is_refused_and_a_forced_one_is_caught() {
    let c = Case { n: 100, ..BASE };
    let probe = pile_scene(&c, Some(1e-7), false);
    let crit = heapseg::model::plan::critical_steps(&probe)
        .unwrap()
        .critical();
    let too_big = pile_scene(&c, Some(1.2 * crit), false);
    match Sim::<D3>::new(&too_big) {
        Err(Error::Input(m)) => {
            println!("refused: {m}");
            assert!(m.contains("above the critical step"), "{m}");
            assert!(m.contains("force_time_step"), "{m}");
        }
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("a step of 1.2 × critical was accepted"),
    }
    let forced = pile_scene(&c, Some(8.0 * crit), true);
    let dir = tempfile::tempdir().unwrap();
    let mut o = RunOptions::new(dir.path());
    o.vtk = false;
    match heapseg::engines::native::run(&forced, &o) {
        Err(Error::Run(m)) => {
            println!("caught: {m}");
            assert!(m.contains("particle"), "{m}");
            assert!(dir.path().join("last_good.csv").exists());
            let f = heapseg::frame::Frame::read_csv(dir.path().join("last_good.csv")).unwrap();
            assert_eq!(f.len(), 100);
        }
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("8 × critical ran through"),
    }
}

/// A coarse sphere resting on a fine one on the floor, so soft (E = 5 kPa) that the
/// static Hertz overlap under the coarse sphere's weight is about 45 % of the fine radius:
/// the run must stop at the overlap limit and blame the stiffness, not the time step (at
/// 0.05 of the critical step the overlap grows by about 0.5 % of the radius a step). The
/// same pile at 8 × the critical step is blamed on the step.
#[test]
fn a_squeezed_soft_contact_is_blamed_on_the_stiffness_not_the_step() {
    let (dc, df) = (0.002, 0.002 / 3.0);
    let squeeze = |step: &str| {
        SceneToml::new("squeeze", 3, [0.0; 3], [0.02, 0.02, 0.02])
            .material("soft", 2500.0, 5e3, 0.25)
            .pair("soft", "soft", 0.5, 0.5, "")
            .species("c", dc, "soft")
            .species("f", df, "soft")
            .open_box([0.0; 3], [0.02, 0.02, 0.02], "soft")
            .raw(&format!(
                "[[particles]]\nspecies = \"f\"\nposition = [0.01, 0.01, {:e}]\n",
                0.5 * df
            ))
            .raw(&format!(
                "[[particles]]\nspecies = \"c\"\nposition = [0.01, 0.01, {:e}]\n",
                df + 0.5 * dc
            ))
            .raw(&format!("[run]\n{step}\nduration = 2.0\n"))
            .load()
    };
    let stop = |scene: &Scene| -> String {
        let dir = tempfile::tempdir().unwrap();
        let mut o = RunOptions::new(dir.path());
        o.vtk = false;
        match heapseg::engines::native::run(scene, &o) {
            Err(Error::Run(m)) => {
                assert!(dir.path().join("last_good.csv").exists(), "{m}");
                m
            }
            Err(e) => panic!("wrong error {e}"),
            Ok(_) => panic!("the squeezed pile ran through"),
        }
    };
    let m = stop(&squeeze("time_step_fraction = 0.05"));
    println!("slow squeeze: {m}");
    assert!(m.contains("overlap"), "{m}");
    assert!(m.contains("the time step resolves it"), "{m}");
    assert!(m.contains("\"soft\" E = 5e3 Pa"), "{m}");
    assert!(m.contains("a shorter time step would not"), "{m}");
    assert!(!m.contains("reduce the time step"), "{m}");

    // A stiff coarse sphere on a floor of E = 300 Pa: about 39 % of its radius under its
    // own weight, a wall contact this time.
    let floor = SceneToml::new("soft-floor", 3, [0.0; 3], [0.02, 0.02, 0.02])
        .material("stiff", 2500.0, 1e7, 0.25)
        .material("jelly", 2500.0, 300.0, 0.25)
        .pair("stiff", "stiff", 0.5, 0.5, "")
        .pair("stiff", "jelly", 0.5, 0.5, "")
        .species("c", dc, "stiff")
        .plane("floor", [0.0; 3], [0.0, 0.0, 1.0], "jelly")
        .raw(&format!(
            "[[particles]]\nspecies = \"c\"\nposition = [0.01, 0.01, {:e}]\n",
            0.5 * dc
        ))
        .raw("[run]\ntime_step_fraction = 0.05\nduration = 2.0\n")
        .load();
    let m = stop(&floor);
    println!("soft floor: {m}");
    assert!(m.contains("overlaps wall \"floor\""), "{m}");
    assert!(m.contains("the time step resolves it"), "{m}");
    assert!(m.contains("\"jelly\" E = 3e2 Pa"), "{m}");
    assert!(!m.contains("reduce the time step"), "{m}");

    let probe = squeeze("time_step = 1e-7");
    let crit = heapseg::model::plan::critical_steps(&probe)
        .unwrap()
        .critical();
    let m = stop(&squeeze(&format!(
        "time_step = {:e}\nforce_time_step = true",
        8.0 * crit
    )));
    println!("8 × critical: {m}");
    assert!(m.contains("above the critical one"), "{m}");
    assert!(!m.contains("resolves it"), "{m}");
}
