//! Rolling resistance: each model's deceleration, the CDT limiter, the epsd spring.
//!
//! Physics: a sphere rolling without slip on a plane (friction μ = 0.5) under a rolling
//! torque of constant size τ decelerates at a = τ L / (I + m L²) (L = R − δ: centre to
//! contact point), with τ = μr F_n L for `cdt` (Eq. 35, own ω, arm L) and τ = μr F_n R*
//! (R* = R at a wall) for `cdt-relative` and for `epsd` once its spring has saturated; F_n
//! = m g. Once stopped, it must stay at rest: explicit CDT would flip ω by ±Δt τ/I every
//! step; the limiter caps the torque at what stops the rotation in one step, so the
//! residual ω must be far below that flip amplitude. A sphere at rest stays exactly at
//! rest. Under a small load, with μ = 0 (no tangential spring), an `epsd` contact is a
//! torsional spring of k_r = k_t R² (k_t = 8 G* √(R δ)): a spinning sphere oscillates with
//! ω(t) = ω₀ cos(√(k_r/I) t).
//!
//! The CDT switches (issue 14): each of `rolling_arm`, `rolling_load`, `rolling_omega`
//! set alone gives the same deceleration with the arm it names (r-star: R; contact: L); the
//! load and the ω family do not change it here (steady rolling: F_n = m g, elastic or
//! total; at a wall ω_j = 0, so relative ω is own ω). `cdt-explicit` (no limiter) rolls
//! down the same way and, stopped, keeps flipping its half-step ω by ±Δt τ/I, so its
//! end-of-step ω stays at a non-zero value within ±Δt τ/(2I).

mod common;
use common::*;
use heapseg::dem::Sim;
use heapseg::math::D3;

const DIA: f64 = 0.002;
const G: f64 = 9.81;

fn setup(model: &'static str, mu: f64, mu_r: f64, v0: f64, w0: f64, dt: f64) -> Sim<D3> {
    setup_with(model, &[], mu, mu_r, v0, w0, dt)
}

/// `setup` with CDT switches (`rolling_arm` etc.) set on the pair.
fn setup_with(
    model: &'static str,
    switches: &[(&str, &str)],
    mu: f64,
    mu_r: f64,
    v0: f64,
    w0: f64,
    dt: f64,
) -> Sim<D3> {
    let r = 0.5 * DIA;
    let m = mass(&SOFT, DIA);
    let kn = 4.0 / 3.0 * e_star(&SOFT) * r.sqrt();
    let delta0 = (m * G / kn).powf(2.0 / 3.0);
    let pair = PairSpec {
        e: 0.5,
        mode: "edem",
        mu,
        mu_r,
        model,
    };
    let sc = scene(
        3,
        &SOFT,
        &pair,
        &[("a", DIA)],
        &[plane([0.0; 3], [0.0, 0.0, 1.0])],
        &[particle(
            "a",
            [0.0, 0.0, r - delta0],
            [v0, 0.0, 0.0],
            [0.0, w0, 0.0],
        )],
        [0.0, 0.0, -G],
        dt,
        1.0,
        "",
    );
    let sets: Vec<String> = switches
        .iter()
        .map(|(k, v)| format!("pairs.m/m.{k}=\"{v}\""))
        .collect();
    let sc = heapseg::scene::load_str(
        &sc.to_toml(),
        "switched",
        &heapseg::scene::parse_overrides(&sets).unwrap(),
    )
    .unwrap();
    Sim::<D3>::new(&sc).unwrap()
}

/// The rolling sphere of the deceleration tests: radius, mass, arm L = R − δ at rest,
/// inertia, μr, initial speed and time step.
struct Rolling {
    r: f64,
    m: f64,
    l: f64,
    inertia: f64,
    mu_r: f64,
    v0: f64,
    dt: f64,
}

fn rolling_case() -> Rolling {
    let r = 0.5 * DIA;
    let m = mass(&SOFT, DIA);
    let kn = 4.0 / 3.0 * e_star(&SOFT) * r.sqrt();
    Rolling {
        r,
        m,
        l: r - (m * G / kn).powf(2.0 / 3.0),
        inertia: 0.4 * m * r * r,
        mu_r: 0.1,
        v0: 0.1,
        dt: 1e-6,
    }
}

#[test]
fn rolling_deceleration_per_model_and_rest_after_stopping() {
    let Rolling {
        r,
        m,
        l,
        inertia,
        mu_r,
        v0,
        dt,
    } = rolling_case();
    for model in ["cdt", "cdt-relative", "epsd"] {
        let mut sim = setup(model, 0.5, mu_r, v0, v0 / l, dt);
        sim.run_until(0.02).unwrap();
        let (t1, v1) = (sim.time(), sim.frame().particles[0].velocity[0]);
        sim.run_until(0.08).unwrap();
        let (t2, v2) = (sim.time(), sim.frame().particles[0].velocity[0]);
        let a = (v2 - v1) / (t2 - t1);
        let arm = if model == "cdt" { l } else { r };
        let tau = mu_r * m * G * arm;
        let expect = -tau * l / (inertia + m * l * l);
        println!(
            "{model}: a = {a:.6} m/s² (expected {expect:.6}; -5/7 μr g = {:.6})",
            -5.0 / 7.0 * mu_r * G
        );
        assert!((a / expect - 1.0).abs() < 0.005, "{model}: {a} vs {expect}");
        // It stops at v0/|a| ≈ 0.14 s; from 0.3 s on it must stay at rest.
        sim.run_until(0.3).unwrap();
        let flip = dt * tau / inertia;
        let mut w_max: f64 = 0.0;
        let mut v_max: f64 = 0.0;
        while sim.time() < 0.35 {
            sim.step().unwrap();
            let p = sim.frame().particles[0];
            w_max = w_max.max(p.omega.unwrap()[1].abs());
            v_max = v_max.max(p.velocity[0].abs());
        }
        println!(
            "{model}: at rest: max |ω| = {w_max:.3e} rad/s (explicit CDT flip amplitude {flip:.3e}), max |v| = {v_max:.3e} m/s"
        );
        assert!(
            w_max < 0.01 * flip,
            "{model}: ω jitters: {w_max} (flip {flip})"
        );
        assert!(v_max < 1e-5 * v0, "{model}: v = {v_max}");
    }
}

#[test]
fn sphere_at_rest_stays_at_rest() {
    for model in ["cdt", "cdt-relative", "epsd"] {
        let mut sim = setup(model, 0.5, 0.3, 0.0, 0.0, 1e-6);
        sim.run_until(0.05).unwrap();
        let p = sim.frame().particles[0];
        assert_eq!(p.omega.unwrap(), [0.0; 3], "{model}");
        assert_eq!(p.velocity[0], 0.0, "{model}");
        assert_eq!(p.velocity[1], 0.0, "{model}");
        assert!(p.velocity[2].abs() < 1e-9, "{model}: {}", p.velocity[2]);
    }
}

#[test]
fn epsd_is_a_rolling_spring_under_small_load() {
    let r = 0.5 * DIA;
    let m = mass(&SOFT, DIA);
    let kn = 4.0 / 3.0 * e_star(&SOFT) * r.sqrt();
    let delta0 = (m * G / kn).powf(2.0 / 3.0);
    let g = SOFT.youngs / (2.0 * (1.0 + SOFT.poisson));
    let g_star = 1.0 / (2.0 * (2.0 - SOFT.poisson) / g);
    let kt = 8.0 * g_star * (r * delta0).sqrt();
    let kr = kt * r * r;
    let inertia = 0.4 * m * r * r;
    let omega = (kr / inertia).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega;
    let w0 = 0.5;
    // The cap μr F_n R must not be reached: k_r θ_max = w0 √(k_r I) < μr m g R.
    assert!(w0 * (kr * inertia).sqrt() < 0.5 * m * G * r);
    let dt = period / 4000.0;
    let mut sim = setup("epsd", 0.0, 1.0, 0.0, w0, dt);
    let mut crossings = Vec::new();
    let mut prev = (sim.time(), w0);
    let mut w_abs_max: f64 = 0.0;
    while crossings.len() < 21 {
        sim.step().unwrap();
        let w = sim.frame().particles[0].omega.unwrap()[1];
        w_abs_max = w_abs_max.max(w.abs());
        if (w > 0.0) != (prev.1 > 0.0) {
            let s = prev.1 / (prev.1 - w);
            crossings.push(prev.0 + s * (sim.time() - prev.0));
        }
        prev = (sim.time(), w);
        assert!(sim.time() < 30.0 * period, "no oscillation");
    }
    let measured = (crossings[20] - crossings[0]) / 10.0;
    println!(
        "epsd: k_r = {kr:.4e} N m, period {measured:.6e} s (expected {period:.6e} s), max |ω| {w_abs_max:.4}"
    );
    assert!(
        (measured / period - 1.0).abs() < 0.005,
        "{measured} vs {period}"
    );
    // Elastic: no loss of amplitude.
    assert!((w_abs_max / w0 - 1.0).abs() < 0.01);
}

/// CDT switches of one case: (pair key, value).
type Switches = &'static [(&'static str, &'static str)];

#[test]
fn cdt_switches_and_explicit_type_a_decelerate_with_their_arm() {
    let Rolling {
        r,
        m,
        l,
        inertia,
        mu_r,
        v0,
        dt,
    } = rolling_case();
    let cases: [(&'static str, Switches, f64); 9] = [
        ("cdt", &[("rolling_arm", "r-star")], r),
        ("cdt", &[("rolling_load", "elastic")], l),
        ("cdt", &[("rolling_omega", "relative")], l),
        ("cdt-relative", &[("rolling_arm", "contact")], l),
        ("cdt-relative", &[("rolling_load", "total")], r),
        ("cdt-relative", &[("rolling_omega", "own")], r),
        ("cdt-explicit", &[], l),
        ("cdt-explicit", &[("rolling_arm", "r-star")], r),
        ("cdt-explicit", &[("rolling_load", "elastic")], l),
    ];
    for (model, sw, arm) in cases {
        let mut sim = setup_with(model, sw, 0.5, mu_r, v0, v0 / l, dt);
        sim.run_until(0.02).unwrap();
        let (t1, v1) = (sim.time(), sim.frame().particles[0].velocity[0]);
        sim.run_until(0.08).unwrap();
        let (t2, v2) = (sim.time(), sim.frame().particles[0].velocity[0]);
        let a = (v2 - v1) / (t2 - t1);
        let tau = mu_r * m * G * arm;
        let expect = -tau * l / (inertia + m * l * l);
        println!("{model} {sw:?}: a = {a:.6} m/s² (expected {expect:.6})");
        assert!(
            (a / expect - 1.0).abs() < 0.005,
            "{model} {sw:?}: {a} vs {expect}"
        );
        sim.run_until(0.3).unwrap();
        let flip = dt * tau / inertia;
        let (mut w_max, mut w_prev, mut flips, mut steps) = (0.0f64, 0.0f64, 0usize, 0usize);
        while sim.time() < 0.35 {
            sim.step().unwrap();
            let w = sim.frame().particles[0].omega.unwrap()[1];
            w_max = w_max.max(w.abs());
            if w * w_prev < 0.0 {
                flips += 1;
            }
            (w_prev, steps) = (w, steps + 1);
        }
        println!(
            "{model} {sw:?}: after stopping max |ω| = {w_max:.3e} (flip {flip:.3e}), {flips} sign changes in {steps} steps"
        );
        if model == "cdt-explicit" {
            // No limiter: the half-step ω the torque sees alternates about zero by ±Δt τ/I
            // every step; the end-of-step ω (the frame's) is the midpoint of the two, so it
            // sits at a fixed non-zero value inside ±Δt τ/(2I) and never comes to rest.
            assert!(
                w_max > 0.0 && w_max < 0.6 * flip,
                "{model} {sw:?}: {w_max} (flip {flip}), {flips} sign changes"
            );
        } else {
            assert!(w_max < 0.01 * flip, "{model} {sw:?}: ω jitters: {w_max}");
        }
    }
}

/// The `epsd` cap is μr |F_n| R* with the *total* normal force (elastic + dashpot, as
/// LIGGGHTS `epsd2` and YADE cap it); `rolling_load = "elastic"` caps with k_n δ^{3/2}.
/// One contact of the sphere on the floor, evaluated alone: approaching at 0.05 m/s the
/// dashpot adds to the load, so the two caps differ, and a relative spin of 5000 rad/s
/// saturates the spring within the step (k_r ω Δt ≈ 3.6e-6 N·m, 6× the larger cap). μ = 0, so the torque on the
/// sphere is the rolling torque alone.
#[test]
fn epsd_cap_takes_the_total_normal_force_unless_switched() {
    use heapseg::dem::contact::{ContactKin, evaluate, history::ContactState};
    use heapseg::math::V3 as Vector3;
    let dt = 1e-6;
    let mu_r = 0.3;
    let r = 0.5 * DIA;
    for (switches, elastic) in [(&[][..], false), (&[("rolling_load", "elastic")][..], true)] {
        let sim = setup_with("epsd", switches, 0.0, mu_r, 0.0, 0.0, dt);
        let p = sim.wall_params(0, 0);
        assert_eq!(p.rolling_load_elastic, elastic);
        let delta = 2e-6;
        let n = Vector3::new(0.0, 0.0, 1.0);
        let kin = ContactKin::<D3> {
            n,
            delta,
            li: r - delta,
            lj: 0.0,
            v_mid: Vector3::new(0.0, 0.0, -0.05),
            v_pred: Vector3::new(0.0, 0.0, -0.05),
            w_rel_mid: Vector3::new(0.0, 5000.0, 0.0),
            roll_share: 1.0,
        };
        let mut state = ContactState::<D3>::default();
        let mut roll = Vector3::zeros();
        let out = evaluate(p, &kin, &mut state, &mut roll, dt);
        let f_total = out.f.dot(&n);
        let f_elastic = p.normal.kn * delta.powf(1.5);
        assert!(
            f_total > 1.2 * f_elastic,
            "the dashpot must load the contact: {f_total} vs {f_elastic}"
        );
        let load = if elastic { f_elastic } else { f_total };
        let cap = mu_r * load * p.r_star;
        let t = out.ti.norm();
        println!(
            "elastic = {elastic}: |τ| = {t:.6e}, cap {cap:.6e} (F_tot {f_total:.4e}, F_el {f_elastic:.4e})"
        );
        assert!((t / cap - 1.0).abs() < 1e-12, "{t} vs {cap}");
        assert!(out.ti[1] < 0.0, "the torque opposes the spin: {:?}", out.ti);
    }
}

/// `rolling_stiffness = "reference"` (YADE's Mindlin `kr`, set once per contact) fixes the
/// `epsd` spring at k_r = 8 G* √(R* δ_ref) R*², δ_ref the Hertz overlap under the lighter
/// body's weight, whatever the overlap; the default grows with √δ (LIGGGHTS `epsd2`).
/// Checked on the fine–coarse pair of segregation case 1 (the lighter body is the fine
/// sphere) and a coarse sphere at the steel floor, with δ_ref computed here from the
/// formula heapseg's YADE script uses, and the first-step torque of a fresh contact
/// −k_r ω Δt at two overlaps 100× apart.
#[test]
fn epsd_reference_stiffness_is_yades_fixed_kr() {
    use heapseg::dem::contact::add_epsd;
    use heapseg::dem::contact::batch::LawOut;
    use heapseg::dem::contact::{ContactOut, ContactParams};
    use heapseg::math::{Dim, Vector};
    let load = |stiffness: Option<&str>| {
        let mut sets = vec![
            "pairs.glass/glass.rolling_model=\"epsd\"".to_string(),
            "pairs.glass/steel.rolling_model=\"epsd\"".to_string(),
        ];
        if let Some(s) = stiffness {
            sets.push(format!("pairs.glass/glass.rolling_stiffness=\"{s}\""));
            sets.push(format!("pairs.glass/steel.rolling_stiffness=\"{s}\""));
        }
        let sc = heapseg::scene::load_any(
            "segregation-slot-case1-ci",
            &heapseg::scene::parse_overrides(&sets).unwrap(),
        )
        .unwrap();
        (Sim::<D3>::new(&sc).unwrap(), sc)
    };
    let (reference, sc) = load(Some("reference"));
    let (overlap, _) = load(None);
    let (glass, steel) = (sc.material("glass").unwrap(), sc.material("steel").unwrap());
    let shear = |m: &heapseg::scene::Material| m.youngs() / (2.0 * (1.0 + m.poisson_ratio));
    let e_star = |a: &heapseg::scene::Material, b: &heapseg::scene::Material| {
        1.0 / ((1.0 - a.poisson_ratio.powi(2)) / a.youngs()
            + (1.0 - b.poisson_ratio.powi(2)) / b.youngs())
    };
    let g_star = |a: &heapseg::scene::Material, b: &heapseg::scene::Material| {
        1.0 / ((2.0 - a.poisson_ratio) / shear(a) + (2.0 - b.poisson_ratio) / shear(b))
    };
    let mass = |d: f64| glass.density * std::f64::consts::PI / 6.0 * d.powi(3);
    let (rc, rf) = (0.001, 0.001 / 3.0);
    // YADE script: kn = 4/3 E* sqrt(R*), d = (m g / kn)^(2/3), kr = 8 G* sqrt(R* d) R*^2
    let kr_yade = |rs: f64, m: f64, es: f64, gs: f64| {
        let d = (m * G / (4.0 / 3.0 * es * rs.sqrt())).powf(2.0 / 3.0);
        8.0 * gs * (rs * d).sqrt() * rs * rs
    };
    let first_torque = |p: &ContactParams, delta: f64| {
        let w = 0.01;
        let o = LawOut {
            fn_el: 1.0,
            fn_tot: 1.0,
            sq: delta.sqrt(),
            ft: [0.0; 3],
            disp: [0.0; 3],
        };
        let mut roll = <D3 as Dim>::A::zero();
        let mut out = ContactOut::<D3>::default();
        let n = <D3 as Dim>::from_comps([0.0, 0.0, 1.0]);
        let w_rel = <D3 as Dim>::ang_from_comps([w, 0.0, 0.0]);
        add_epsd::<D3>(p, n, w_rel, &o, true, &mut roll, 1e-6, &mut out);
        // −k_r ω Δt on i, below the cap μr F_n R* (1 N here)
        -<D3 as Dim>::ang_to3(out.ti)[0] / (w * 1e-6)
    };
    let cases = [
        // (what, native params reference / overlap, R*, lighter mass, E*, G*)
        (
            "fine-coarse",
            reference.contact_params(1, 0),
            overlap.contact_params(1, 0),
            rc * rf / (rc + rf),
            mass(2.0 * rf),
            e_star(glass, glass),
            g_star(glass, glass),
        ),
        (
            "coarse-floor",
            reference.wall_params(0, 0),
            overlap.wall_params(0, 0),
            rc,
            mass(2.0 * rc),
            e_star(glass, steel),
            g_star(glass, steel),
        ),
    ];
    for (what, pr, po, rs, m, es, gs) in cases {
        assert!(
            (pr.r_star / rs - 1.0).abs() < 1e-12,
            "{what}: R* {}",
            pr.r_star
        );
        let want = kr_yade(rs, m, es, gs);
        let d_ref = (m * G / (4.0 / 3.0 * es * rs.sqrt())).powf(2.0 / 3.0);
        for delta in [d_ref, 100.0 * d_ref] {
            let got = first_torque(pr, delta);
            println!("{what}: delta {delta:.3e}: k_r {got:.6e} (YADE {want:.6e})");
            assert!((got / want - 1.0).abs() < 1e-9, "{what}: {got} vs {want}");
            let grown = first_torque(po, delta);
            let expect = want * (delta / d_ref).sqrt();
            assert!(
                (grown / expect - 1.0).abs() < 1e-9,
                "{what}, overlap stiffness at {delta}: {grown} vs {expect}"
            );
        }
    }
}
