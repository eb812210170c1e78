//! Live YADE 2023.02a contact tests (single contacts, each a ~1 s YADE run).
//!
//! Physics: heapseg's Hertz spring with the EDEM dashpot is mapped onto YADE's
//! `Law2_ScGeom_MindlinPhys_Mindlin` through `betan = √(5/6)|β|` (see
//! `src/engines/yade/script.rs`). A head-on impact at v₀ then rebounds with the ratio
//! e_eff(β) that the universal Hertz–dashpot equation gives
//! ([`heapseg::model::hertz::effective_restitution`]): ≈ 0.55 for e = 0.5 in the
//! `edem` mode, exactly e in the `effective` mode. YADE's own `en` input (Thornton's fit)
//! also returns e. A wall contact must have heapseg's stiffness although YADE takes
//! R* = R/2 (`utils.wall`) or 2R/3 (facets): the undamped peak overlap must equal the Hertz
//! value (15 m v²/(16 E* √R))^{2/5} with R* = R. Tolerance: 1 % on ratios and overlaps.
//!
//! Skips (printing why) only when `yade` is absent and `CI` is unset.

use heapseg::engines::RunOptions;
use heapseg::engines::yade::{self, ScriptOptions};
use heapseg::model::hertz::{
    beta_edem, effective_restitution, effective_youngs, hertz_max_overlap,
};
use heapseg::scene::{Scene, load_str};

const R: f64 = 0.001;
const V: f64 = 0.5;
const E: f64 = 1e7;
const NU: f64 = 0.25;
const RHO: f64 = 2500.0;

fn yade_or_skip(test: &str) -> bool {
    if yade::available() {
        return true;
    }
    if std::env::var_os("CI").is_some() {
        panic!("{test}: `yade` is not installed, but CI is set: the YADE tests must run in CI");
    }
    eprintln!("{test}: SKIPPED: `yade` not found on PATH (and CI is unset)");
    false
}

/// A sphere (or two) and optionally a wall, no gravity.
fn scene(e: f64, mode: &str, wall: &str, particles: &str, duration: f64, out: f64) -> Scene {
    let text = format!(
        r#"
name = "yade-contact"
dimension = 3
gravity = [0.0, 0.0, 0.0]
[domain]
min = [-0.01, -0.01, -0.002]
max = [0.01, 0.01, 0.02]
[[materials]]
name = "glass"
density = {RHO}
youngs_modulus = {E}
poisson_ratio = {NU}
[[pairs]]
materials = ["glass", "glass"]
restitution = {e}
restitution_mode = "{mode}"
friction = 0.0
[[species]]
name = "s"
diameter = {d}
material = "glass"
{wall}
{particles}
[run]
time_step_fraction = 0.02
duration = {duration}
output_interval = {out}
"#,
        d = 2.0 * R
    );
    load_str(&text, "yade-contact test scene", &[]).expect("test scene is valid")
}

const PLANE: &str = r#"
[[walls]]
kind = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "glass"
"#;

const RECT: &str = r#"
[[walls]]
kind = "rectangle"
corner = [-0.005, -0.005, 0.0]
edge_a = [0.01, 0.0, 0.0]
edge_b = [0.0, 0.01, 0.0]
material = "glass"
"#;

fn falling() -> String {
    format!(
        "[[particles]]\nspecies = \"s\"\nposition = [0.0003, -0.0002, {}]\nvelocity = [0.0, 0.0, -{V}]\n",
        R + 2e-6
    )
}

fn head_on() -> String {
    format!(
        "[[particles]]\nspecies = \"s\"\nposition = [{x}, 0.0, 0.01]\nvelocity = [{V}, 0.0, 0.0]\n\
         [[particles]]\nspecies = \"s\"\nposition = [{y}, 0.0, 0.01]\nvelocity = [-{V}, 0.0, 0.0]\n",
        x = -(R + 1e-6),
        y = R + 1e-6
    )
}

fn run(scene: &Scene, sopts: ScriptOptions, tag: &str) -> heapseg::engines::RunResult {
    let dir = tempfile::Builder::new()
        .prefix(&format!("yade-{tag}-"))
        .tempdir()
        .expect("tempdir");
    let mut opts = RunOptions::new(dir.path());
    opts.vtk = false;
    let t = std::time::Instant::now();
    let r = yade::run_with(scene, &opts, &sopts).unwrap_or_else(|e| panic!("{tag}: {e}"));
    eprintln!("{tag}: {:.2} s wall", t.elapsed().as_secs_f64());
    r
}

/// Rebound ratio of the falling sphere.
fn rebound(e: f64, mode: &str, wall: &str, sopts: ScriptOptions, tag: &str) -> f64 {
    let s = scene(e, mode, wall, &falling(), 4e-4, 0.0);
    let r = run(&s, sopts, tag);
    assert_eq!(r.final_frame.len(), 1);
    let p = r.final_frame.particles[0];
    assert!(p.velocity[2] > 0.0, "{tag}: did not rebound: {p:?}");
    assert!(
        p.position[2] > R,
        "{tag}: still in contact at the end: {p:?}"
    );
    p.velocity[2] / V
}

#[test]
fn sphere_drop_on_plane_rebounds_with_e_in_effective_mode() {
    if !yade_or_skip("sphere_drop_effective") {
        return;
    }
    for e in [0.5, 0.8] {
        let ratio = rebound(
            e,
            "effective",
            PLANE,
            ScriptOptions::default(),
            "drop-effective",
        );
        eprintln!("effective mode, e = {e}: rebound ratio {ratio:.5}");
        assert!(
            (ratio - e).abs() < 0.01 * e,
            "e = {e}: rebound ratio {ratio}"
        );
    }
}

#[test]
fn sphere_drop_on_plane_in_edem_mode_matches_the_edem_force_law() {
    if !yade_or_skip("sphere_drop_edem") {
        return;
    }
    let e = 0.5;
    let want = effective_restitution(beta_edem(e));
    let ratio = rebound(e, "edem", PLANE, ScriptOptions::default(), "drop-edem");
    eprintln!("edem mode, e = {e}: rebound ratio {ratio:.5}, EDEM force law gives {want:.5}");
    assert!(
        (ratio - want).abs() < 0.01 * want,
        "rebound {ratio}, EDEM law {want}"
    );
    // and it is not e: the mapping goes through betan, not YADE's en rule
    assert!((ratio - e).abs() > 0.03, "{ratio}");
}

#[test]
fn yade_en_rule_returns_e() {
    if !yade_or_skip("yade_en_rule") {
        return;
    }
    let e = 0.5;
    let sopts = ScriptOptions {
        damping_via_en: true,
        ..Default::default()
    };
    let ratio = rebound(e, "effective", PLANE, sopts, "drop-en");
    eprintln!("YADE en = {e}: rebound ratio {ratio:.5}");
    assert!((ratio - e).abs() < 0.01 * e, "rebound {ratio}");
}

#[test]
fn facet_wall_rebounds_with_e() {
    if !yade_or_skip("facet_wall") {
        return;
    }
    let e = 0.5;
    let ratio = rebound(e, "effective", RECT, ScriptOptions::default(), "drop-facet");
    eprintln!("facet (rectangle), effective e = {e}: rebound ratio {ratio:.5}");
    assert!((ratio - e).abs() < 0.01 * e, "rebound {ratio}");
}

#[test]
fn head_on_collision_rebounds_with_e_and_conserves_momentum() {
    if !yade_or_skip("head_on") {
        return;
    }
    let e = 0.5;
    let s = scene(e, "effective", "", &head_on(), 4e-4, 0.0);
    let r = run(&s, ScriptOptions::default(), "head-on");
    let f = &r.final_frame;
    assert_eq!(f.len(), 2);
    let (a, b) = (f.particles[0], f.particles[1]);
    let rel = (b.velocity[0] - a.velocity[0]) / (2.0 * V);
    eprintln!(
        "head-on, effective e = {e}: rebound ratio {rel:.5}, v = {} {}",
        a.velocity[0], b.velocity[0]
    );
    assert!((rel - e).abs() < 0.01 * e, "rebound {rel}");
    assert!((a.velocity[0] + b.velocity[0]).abs() < 1e-9, "momentum");
    assert!(a.velocity[0] < 0.0 && b.velocity[0] > 0.0);
}

/// Peak overlap of an undamped impact on a wall, from frames written every step.
fn peak_overlap(wall: &str, tag: &str) -> f64 {
    let s0 = scene(1.0, "edem", wall, &falling(), 2.5e-4, 0.0);
    let dt = s0.time_step().unwrap();
    let s = scene(1.0, "edem", wall, &falling(), 2.5e-4, dt);
    let dir = tempfile::Builder::new()
        .prefix(&format!("yade-{tag}-"))
        .tempdir()
        .expect("tempdir");
    let mut opts = RunOptions::new(dir.path());
    opts.vtk = false;
    yade::run(&s, &opts).unwrap_or_else(|e| panic!("{tag}: {e}"));
    let mut zmin = f64::INFINITY;
    for ent in std::fs::read_dir(dir.path().join("yade/post"))
        .unwrap()
        .flatten()
    {
        let p = ent.path();
        if p.file_name()
            .unwrap()
            .to_str()
            .unwrap()
            .starts_with("frame_")
        {
            let f = yade::read_frame(&p).unwrap();
            zmin = zmin.min(f.particles[0].position[2]);
        }
    }
    R - zmin
}

#[test]
fn wall_and_facet_stiffness_match_hertz_with_r_star_equal_r() {
    if !yade_or_skip("wall_stiffness") {
        return;
    }
    let m = RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let es = effective_youngs(E, NU, E, NU);
    let want = hertz_max_overlap(m, R, es, V);
    // what an uncompensated wall would give (R* = R/2 at utils.wall)
    let naive = hertz_max_overlap(m, R / 2.0, es, V);
    for (wall, tag) in [(PLANE, "overlap-wall"), (RECT, "overlap-facet")] {
        let got = peak_overlap(wall, tag);
        eprintln!(
            "{tag}: peak overlap {got:.6e} m, Hertz with R* = R {want:.6e} m (R/2 would be {naive:.6e})"
        );
        assert!((got - want).abs() < 0.01 * want, "{tag}: {got} vs {want}");
    }
}

/// One glass sphere (E, NU, RHO, radius R) resting on a plane z = 0 at the Hertz overlap
/// of its weight (g = 9.81), started with `velocity` and `omega`; `body` holds the pairs,
/// the walls and any further materials.
fn sphere_on_plane(
    name: &str,
    max_x: f64,
    body: &str,
    velocity: [f64; 3],
    omega: [f64; 3],
    duration: f64,
    output_interval: f64,
) -> heapseg::scene::Scene {
    let g = 9.81;
    let m = RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let kn = 4.0 / 3.0 * effective_youngs(E, NU, E, NU) * R.sqrt();
    let delta = (m * g / kn).powf(2.0 / 3.0);
    let text = format!(
        r#"
name = "{name}"
dimension = 3
gravity = [0.0, 0.0, -{g}]
[domain]
min = [-0.01, -0.01, -0.002]
max = [{max_x}, 0.01, 0.02]
[[materials]]
name = "glass"
density = {RHO}
youngs_modulus = {E}
poisson_ratio = {NU}
{body}
[[species]]
name = "s"
diameter = {d}
material = "glass"
[[particles]]
species = "s"
position = [0.0, 0.0, {z}]
velocity = {velocity:?}
omega = {omega:?}
[run]
time_step_fraction = 0.1
duration = {duration}
output_interval = {output_interval}
"#,
        d = 2.0 * R,
        z = R - delta,
    );
    load_str(&text, name, &[]).unwrap()
}

/// Rolling resistance at a wall: a sphere rolling on a plane with the `epsd` moment at its
/// cap μr R* |Fn| (R* = R at a wall, |Fn| = m g) decelerates at a = μr g / (1 + 2/5) =
/// (5/7) μr g while it rolls without slipping. This checks the per-contact fix-up
/// (`maxBendPl = μr R*`): YADE's own eta·(R_a + R_b)/2 with R_a = R_b = R would need a
/// different eta at walls than between equal spheres.
#[test]
fn rolling_sphere_on_plane_decelerates_at_five_sevenths_mu_r_g() {
    if !yade_or_skip("rolling_on_plane") {
        return;
    }
    let (mu_r, g) = (0.1, 9.81);
    let v0 = 0.1;
    let body = format!(
        r#"
[[pairs]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5
rolling_friction = {mu_r}
rolling_model = "epsd"
{PLANE}"#
    );
    let scene = sphere_on_plane(
        "yade-rolling",
        0.03,
        &body,
        [v0, 0.0, 0.0],
        [0.0, v0 / R, 0.0],
        0.06,
        0.01,
    );
    let dir = tempfile::tempdir().unwrap();
    let mut opts = RunOptions::new(dir.path());
    opts.vtk = false;
    yade::run(&scene, &opts).unwrap_or_else(|e| panic!("{e}"));
    let mut v: Vec<(f64, f64, f64)> = Vec::new();
    for k in 1..=6 {
        let f = yade::read_frame(dir.path().join(format!("yade/post/frame_{k:05}.txt"))).unwrap();
        let p = f.particles[0];
        v.push((f.time, p.velocity[0], p.omega.unwrap()[1] * R));
    }
    // rolling without slip throughout
    for &(t, vx, wr) in &v {
        assert!(
            (vx - wr).abs() < 1e-3 * v0,
            "slipping at t = {t}: v = {vx}, ωR = {wr}"
        );
    }
    let a = -(v[4].1 - v[0].1) / (v[4].0 - v[0].0);
    let want = 5.0 / 7.0 * mu_r * g;
    eprintln!(
        "rolling on a plane, mu_r = {mu_r}: deceleration {a:.5} m/s², (5/7) mu_r g = {want:.5}"
    );
    assert!((a - want).abs() < 0.01 * want, "{a} vs {want}");
}

/// Planar scenes: YADE has no planar mode, the script blocks y translation and x/z
/// rotation (`blockedDOFs = 'yXZ'`). An oblique impact on a tilted plane (whose normal has
/// a y component, so its contact force pushes out of the plane) must keep the sphere in
/// y = plane_y with ω along y only.
#[test]
fn planar_scene_keeps_spheres_in_the_plane() {
    if !yade_or_skip("planar") {
        return;
    }
    let text = format!(
        r#"
name = "yade-planar"
dimension = 2
plane_y = 0.001
gravity = [0.0, 0.0, -9.81]
[domain]
min = [-0.01, -0.01, -0.002]
max = [0.01, 0.01, 0.02]
[[materials]]
name = "glass"
density = {RHO}
youngs_modulus = {E}
poisson_ratio = {NU}
[[pairs]]
materials = ["glass", "glass"]
restitution = 0.5
restitution_mode = "effective"
friction = 0.5
[[species]]
name = "s"
diameter = {d}
material = "glass"
[[walls]]
kind = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.2, 0.3, 1.0]
material = "glass"
[[particles]]
species = "s"
position = [0.0, 0.001, 0.003]
velocity = [0.2, 0.0, -0.5]
[run]
time_step_fraction = 0.05
duration = 0.006
output_interval = 0.0
"#,
        d = 2.0 * R
    );
    let scene = match load_str(&text, "planar", &[]) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    let r = run(&scene, ScriptOptions::default(), "planar");
    let p = r.final_frame.particles[0];
    eprintln!("planar: {p:?}");
    assert_eq!(p.position[1], 0.001);
    assert_eq!(p.velocity[1], 0.0);
    let w = p.omega.unwrap();
    assert_eq!((w[0], w[2]), (0.0, 0.0));
    assert!(p.velocity[2] > 0.0 || p.position[2] > R, "{p:?}");
}

/// Rolling cap and stiffness per contact for unequal spheres (a binary mixture): YADE's
/// single Ip2 functor would give every pair maxBendPl = eta·(R_a + R_b)/2; the script's
/// fix-up must give each contact heapseg's μr R* (R* = R_a R_b/(R_a + R_b)) and
/// k_r = 8 G* √(R* δ_ref) R*², δ_ref = 10⁻³ R* without gravity. Read back from YADE's
/// own `MindlinPhys` after a few steps.
#[test]
fn rolling_parameters_per_contact_for_unequal_spheres() {
    if !yade_or_skip("rolling_unequal") {
        return;
    }
    let (r1, r2, mu_r) = (R, R / 3.0, 0.2);
    let gap = -1e-7;
    let text = format!(
        r#"
name = "yade-rolling-pairs"
dimension = 3
gravity = [0.0, 0.0, 0.0]
[domain]
min = [-0.01, -0.01, -0.01]
max = [0.01, 0.01, 0.01]
[[materials]]
name = "glass"
density = {RHO}
youngs_modulus = {E}
poisson_ratio = {NU}
[[pairs]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5
rolling_friction = {mu_r}
rolling_model = "epsd"
[[species]]
name = "coarse"
diameter = {d1}
material = "glass"
[[species]]
name = "fine"
diameter = {d2}
material = "glass"
[[particles]]
species = "coarse"
position = [0.0, 0.0, 0.0]
velocity = [0.01, 0.0, 0.0]
[[particles]]
species = "fine"
position = [{x12}, 0.0, 0.0]
velocity = [-0.01, 0.0, 0.0]
[[particles]]
species = "fine"
position = [0.005, 0.0, 0.0]
velocity = [0.01, 0.0, 0.0]
[[particles]]
species = "fine"
position = [{x22}, 0.0, 0.0]
velocity = [-0.01, 0.0, 0.0]
[[particles]]
species = "coarse"
position = [-0.005, 0.0, 0.0]
velocity = [0.01, 0.0, 0.0]
[[particles]]
species = "coarse"
position = [{x11}, 0.0, 0.0]
velocity = [-0.01, 0.0, 0.0]
[run]
time_step = 1e-7
duration = 2e-5
"#,
        d1 = 2.0 * r1,
        d2 = 2.0 * r2,
        x12 = r1 + r2 - gap,
        x22 = 0.005 + 2.0 * r2 - gap,
        x11 = -0.005 + 2.0 * r1 - gap,
    );
    let scene = load_str(&text, "rolling pairs", &[]).unwrap();
    let mut s = yade::generate(&scene, &ScriptOptions::default()).unwrap();
    s.text.push_str(
        "for I in O.interactions:\n    print('probe %d %d %.17g %.17g' % (I.id1, I.id2, I.phys.maxBendPl, I.phys.kr), flush=True)\n",
    );
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("yade");
    yade::run::prepare(&s, &work).unwrap();
    let out = yade::command(&work, None)
        .run(&mut |_| {})
        .unwrap_or_else(|e| panic!("{e}"))
        .output;
    let rad = [r1, r2, r2, r2, r1, r1];
    let gs = heapseg::model::hertz::effective_shear(
        E / (2.0 * (1.0 + NU)),
        NU,
        E / (2.0 * (1.0 + NU)),
        NU,
    );
    let mut seen = 0;
    for l in out.lines().filter_map(|l| l.strip_prefix("probe ")) {
        let f: Vec<&str> = l.split_whitespace().collect();
        let (a, b): (usize, usize) = (f[0].parse().unwrap(), f[1].parse().unwrap());
        let (cap, kr): (f64, f64) = (f[2].parse().unwrap(), f[3].parse().unwrap());
        let rs = rad[a] * rad[b] / (rad[a] + rad[b]);
        let want_cap = mu_r * rs;
        let want_kr = 8.0 * gs * (rs * 1e-3 * rs).sqrt() * rs * rs;
        let yade_default = 0.0; // the Ip2's eta and krot in a polydisperse script
        eprintln!(
            "pair {a}-{b}: maxBendPl {cap:.6e} (want {want_cap:.6e}; Ip2 default {yade_default}), kr {kr:.6e} (want {want_kr:.6e})"
        );
        assert!((cap - want_cap).abs() < 1e-12 * want_cap);
        assert!((kr - want_kr).abs() < 1e-9 * want_kr);
        seen += 1;
    }
    assert_eq!(seen, 3, "{out}");
}

/// A contact whose pair has no rolling resistance carries no moment. The sphere spins
/// (ω = 50 rad/s about y) at rest on a frictionless plane of a material whose pair with
/// glass has μr = 0, while glass/glass has μr = 0.5 (so YADE's single Ip2 functor makes
/// every new contact with a rolling stiffness and the runner has to undo it). Nothing
/// can then change ω: no tangential force, no rolling torque. Before the runner reset
/// the moment stored in the contact's first step (with `maxBendPl = 0` YADE applies no
/// cap and with `kr = 0` it never changes), that moment braked this spin by about 200
/// rad/s per 0.1 s; with the reset alone the first steps' moment still took 0.09 rad/s
/// (the runner skipped iteration 0, and the law had applied the moment before the
/// runner saw the contact), so the runner now starts at iteration 0 and takes back the
/// moment of the step in which it sets the contact up.
#[test]
fn a_contact_without_rolling_friction_keeps_no_moment() {
    if !yade_or_skip("no_rolling_moment") {
        return;
    }
    let w0 = 50.0;
    let body = r#"
[[materials]]
name = "mirror"
density = 2500.0
youngs_modulus = 1e7
poisson_ratio = 0.25
[[pairs]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5
rolling_friction = 0.5
rolling_model = "epsd"
[[pairs]]
materials = ["glass", "mirror"]
restitution = 0.5
friction = 0.0
rolling_friction = 0.0
[[walls]]
kind = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "mirror"
"#;
    let scene = sphere_on_plane(
        "yade-no-rolling-moment",
        0.01,
        body,
        [0.0; 3],
        [0.0, w0, 0.0],
        0.05,
        0.05,
    );
    let r = run(&scene, ScriptOptions::default(), "no-rolling-moment");
    let p = r.final_frame.particles[0];
    let w = p.omega.unwrap();
    eprintln!("spin on a mu_r = 0 plane after 0.05 s: omega = {w:?} (started at {w0} about y)");
    assert!((w[1] - w0).abs() < 1e-6 * w0, "the spin changed: {w:?}");
    assert!(w[0].abs() < 1e-6 * w0 && w[2].abs() < 1e-6 * w0, "{w:?}");
}
