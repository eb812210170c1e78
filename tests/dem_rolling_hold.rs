//! Rolling models at rest on an incline (issue 14, "Rolling models: static behaviour
//! tested"): a 2 mm sphere (μ = 0.5, μr = 0.3) released at rest on a slope with
//! tan θ = 0.8 μr = 0.24, for 1 s of simulated time, 3D and planar, at Δt = 0.2, 0.1 and
//! 0.05 of the Rayleigh time. The figures are in `docs/measured/rolling-hold/README.md`.
//!
//! # The scene
//! [`common::incline_hold`]: a horizontal floor z = 0 and gravity g tilted by θ from the
//! floor normal (g = 9.81 (sin θ, 0, −cos θ)). That is the same physics as a tilted plane
//! under vertical gravity: the equations of motion are invariant under a rigid rotation of
//! the whole system, and the contact laws only see the normal, the overlap and relative
//! velocities, none of which depend on the frame. Tilting gravity instead of the plane
//! keeps the wall an axis-aligned `zplane` primitive in the LIGGGHTS deck (a tilted plane
//! would become an STL mesh, a different contact code path) and makes "down the slope"
//! the x axis, so the rolled distance is Δx and the rolling rate ω_y.
//!
//! # The static solution
//! With F_n = m g cos θ (the sphere starts at the equilibrium overlap δ₀ = (F_n/k_n)^{2/3},
//! k_n = (4/3) E* √R, so there is no normal transient) and L = R − δ₀ the centre's
//! distance to the contact point, the floor must carry F_t = m g sin θ along the slope. A
//! sphere held against rolling needs a rolling torque F_t L, available while F_t L ≤ T
//! (T = μr F_n L for `cdt`, μr F_n R for `cdt-relative` and `epsd`), i.e. tan θ ≤ μr (× R/L
//! for the last two): a hold at tan θ = 0.8 μr, rolling at 1.2 μr. At a hold the
//! tangential spring (k_t = 8 G* √(R δ₀)) stretches by F_t/k_t, so the centre moves by
//! x = F_t/k_t + L φ, φ the rotation angle (not R φ alone).
//!
//! # The step load, and the restitution of the hold runs
//! The load comes on as a step (the springs start unstretched), and the tangential
//! spring overshoots. With the Mindlin dashpot (Eq. 36, m* = m at a wall) the contact is
//! an oscillator of damping ratio ζ = √(5/6) |β|, β = ln e / √(ln² e + π²) (Eq. 22), and
//! the peak of its force (spring + dashpot, [`step_peak`]) is 1.58 F_t at e = 0.5, i.e.
//! 0.38 F_n > μr F_n: `cdt` turns by 6.6e-5 rad in the first milliseconds and then holds.
//! The `cdt` hold runs therefore use e = 0.05 (ζ = 0.63, peak 1.236 F_t = 0.297 F_n <
//! μr F_n, asserted), where the limiter must hold from the first step on. (LIGGGHTS
//! requires e > 0.05, so the LIGGGHTS comparison runs at e = 0.5, where both codes show
//! the same transient.)
//!
//! - `cdt` (own ω, set-valued limiter): φ = 0 up to rounding, x = F_t/k_t.
//! - `epsd` (rolling spring k_r = k_t R², R* = R at a wall, capped at μr F_n R): the
//!   spring has no dashpot of its own, so the step swings it to about twice F_t L, past
//!   the cap (1.25 F_t L at 0.8 μr): it slips plastically in the first milliseconds and
//!   then holds at a constant angle above the elastic one — asserted at 0.8 μr (holds,
//!   φ > φ_el, no motion over the last half second). The elastic angle itself is asserted
//!   on a gentle slope, tan θ = 0.3 μr, where twice the tangential peak stays below the
//!   cap: φ = F_t L/k_r and x = F_t/k_t + L φ ≈ 2 F_t/k_t — the tangential spring's
//!   stretch is as large as R φ, because k_r = k_t R².
//! - `cdt-relative` (LIGGGHTS' rule, |τ| = min(T, I|ω_r|/Δt) against ω_r) has no static
//!   state: the cap only stops the rotation within the step, and the other torque
//!   τ_o = F_t L (the tangential force's) adds τ_o Δt/I to the half-step ω after every
//!   step (velocity Verlet: ω_{n+3/2} = ω_{n+½} + Δt (τ_o + τ_r)/I with τ_r =
//!   −I ω_{n+½}/Δt). Once the sphere creeps at constant speed the floor carries exactly
//!   F_t = m g sin θ, so the steady creep is ω = τ_o Δt/I = m g sin θ L Δt/I =
//!   (5/2) g sin θ Δt L/R², linear in Δt: 0.098 rad/s (98 μm/s, 0.05 diameters per second)
//!   at 0.2 of the Rayleigh time. The test asserts that rate at the three Δt (the
//!   documented behaviour). It does not depend on e (only the transient does); the creep
//!   runs use e = 0.5, the scene `tests/liggghts_live.rs` runs on LIGGGHTS 3.8, whose
//!   `rolling_friction cdt` creeps too, at 0.91–0.95 of this rate — so the model keeps
//!   LIGGGHTS' rule and gets no hold (decision of issue 14).
//! - Control: at tan θ = 1.2 μr every model must roll, accelerating at
//!   a = (m g sin θ L − T) L/(I + m L²) with T at its limit (within 0.5 %, as in
//!   `tests/dem_rolling.rs`) — the same code on a steeper slope, so the hold assertions
//!   can fail.
//!
//! Every run is 1 s of simulated time (0.3 s for the control) of one sphere: under a
//! second of wall time each.

mod common;
use common::*;
use heapseg::dem::Sim;
use heapseg::math::{D2, D3, Dim};

const DIA: f64 = 0.002;
const G: f64 = 9.81;
const MU_R: f64 = 0.3;
/// Restitution of the hold runs (module docs: the step load stays within `cdt`'s limit).
const E_HOLD: f64 = 0.05;
/// Restitution of the creep runs: the scene LIGGGHTS runs (it requires e > 0.05).
const E_CREEP: f64 = 0.5;
/// Time steps as fractions of the Rayleigh time, 2× apart (0.2 is the project's default).
const FRACTIONS: [f64; 3] = [0.2, 0.1, 0.05];

/// The analytic quantities of the scene at slope tan θ.
struct Statics {
    m: f64,
    r: f64,
    l: f64,
    inertia: f64,
    f_n: f64,
    f_t: f64,
    k_t: f64,
}

fn statics(tan_theta: f64) -> Statics {
    let r = 0.5 * DIA;
    let m = mass(&SOFT, DIA);
    let (s, c) = tan_theta.atan().sin_cos();
    let kn = 4.0 / 3.0 * e_star(&SOFT) * r.sqrt();
    let f_n = m * G * c;
    let delta0 = (f_n / kn).powf(2.0 / 3.0);
    let g = SOFT.youngs / (2.0 * (1.0 + SOFT.poisson));
    let g_star = 1.0 / (2.0 * (2.0 - SOFT.poisson) / g);
    Statics {
        m,
        r,
        l: r - delta0,
        inertia: 0.4 * m * r * r,
        f_n,
        f_t: m * G * s,
        k_t: 8.0 * g_star * (r * delta0).sqrt(),
    }
}

/// What a 1 s run on the incline gives.
#[derive(Debug, Clone, Copy)]
struct Hold {
    dt: f64,
    /// Δx (down the slope) at the end, m.
    x_end: f64,
    /// Range of Δx over the last half of the run, m.
    x_min_late: f64,
    x_max_late: f64,
    /// Rotation angle φ = Σ ω_y Δt at the end, rad.
    angle: f64,
    /// Mean ω_y over the last half (angle turned / time), rad/s.
    w_mean_late: f64,
    /// Largest |ω_y| over the whole run, rad/s.
    w_max: f64,
}

fn hold<D: Dim>(model: &str, e: f64, tan_theta: f64, fraction: f64, duration: f64) -> Hold {
    let sc = incline_hold(D::DIM as u8, model, e, tan_theta, fraction, duration, 0.0).load();
    let mut sim = Sim::<D>::new(&sc).unwrap();
    let dt = sim.dt();
    assert_eq!(sc.species.len(), 1);
    let x0 = sim.frame().particles[0].position[0];
    let half = 0.5 * duration;
    let (mut angle, mut angle_half) = (0.0, f64::NAN);
    let (mut x_min, mut x_max, mut w_max) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    while sim.time() < duration - 0.5 * dt {
        sim.step().unwrap();
        let p = sim.frame().particles[0];
        let w = p.omega.unwrap()[1];
        angle += w * dt;
        w_max = w_max.max(w.abs());
        if sim.time() >= half {
            if angle_half.is_nan() {
                angle_half = angle;
            }
            let x = p.position[0] - x0;
            x_min = x_min.min(x);
            x_max = x_max.max(x);
        }
    }
    let p = sim.frame().particles[0];
    Hold {
        dt,
        x_end: p.position[0] - x0,
        x_min_late: x_min,
        x_max_late: x_max,
        angle,
        w_mean_late: (angle - angle_half) / (sim.time() - half),
        w_max,
    }
}

/// The peak of the tangential force (spring + dashpot) over F_t when the load F_t comes on
/// as a step on the translational contact oscillator m ẍ + c ẋ + k_t x = F_t with the
/// Mindlin dashpot's damping ratio ζ = √(5/6) |β| (β of Eq. 22 for restitution `e`):
/// integrated in units m = k_t = F_t = 1 (the ratio depends on ζ only).
fn step_peak(e: f64) -> f64 {
    let le = e.ln();
    let beta = le / (le * le + std::f64::consts::PI.powi(2)).sqrt();
    let zeta = (5.0f64 / 6.0).sqrt() * beta.abs();
    let (mut x, mut v, mut peak, h) = (0.0f64, 0.0f64, 0.0f64, 1e-4);
    for _ in 0..200_000 {
        v += (1.0 - 2.0 * zeta * v - x) * h;
        x += v * h;
        peak = peak.max(x + 2.0 * zeta * v);
    }
    peak
}

fn holds<D: Dim>() {
    let tan = 0.8 * MU_R;
    let s = statics(tan);
    // The premise of e = 0.05: the step load's peak stays below the rolling limit of
    // `cdt` (and e = 0.5 would not).
    let peak = step_peak(E_HOLD) * s.f_t / s.f_n;
    let peak_05 = step_peak(0.5) * s.f_t / s.f_n;
    println!(
        "step load peak F_t/F_n: {peak:.4} at e = {E_HOLD}, {peak_05:.4} at e = 0.5 (μr = {MU_R})"
    );
    assert!(peak < MU_R && peak_05 > MU_R);
    let x_t = s.f_t / s.k_t;
    let k_r = s.k_t * s.r * s.r;
    for fr in FRACTIONS {
        // cdt: no rotation at all, the centre moves by the tangential spring's stretch.
        let h = hold::<D>("cdt", E_HOLD, tan, fr, 1.0);
        println!(
            "dim {} cdt, Δt = {:.3e} s: x = {:.6e} m (F_t/k_t = {x_t:.6e}), φ = {:.2e} rad, max |ω| = {:.2e} rad/s",
            D::DIM,
            h.dt,
            h.x_end,
            h.angle,
            h.w_max
        );
        // The limiter leaves ω at rounding level (ε Δt |τ_o|/I ≈ 1e-17 rad/s at most); R φ
        // must stay far below 1e-9 m (the relative-ω creep rolls 1e-4 m).
        assert!(h.w_max < 1e-12, "cdt turns: max |ω| = {}", h.w_max);
        assert!(
            h.angle.abs() * s.r < 1e-15,
            "cdt rolled {} m",
            h.angle * s.r
        );
        assert!((h.x_end / x_t - 1.0).abs() < 1e-3, "{} vs {x_t}", h.x_end);
        assert!(h.x_max_late - h.x_min_late < 1e-6 * x_t, "{h:?}");
        // epsd at 0.8 μr: it holds, but the rolling spring k_r has no dashpot of its own, so
        // the step load swings it to about twice F_t L, past its cap μr F_n R ≈ 1.25 F_t L:
        // it slips plastically in the first milliseconds, then holds at φ_el + the slip.
        let h = hold::<D>("epsd", E_HOLD, tan, fr, 1.0);
        let phi = s.f_t * s.l / k_r;
        println!(
            "dim {} epsd, Δt = {:.3e} s: φ = {:.6e} rad (elastic F_t L/k_r = {phi:.6e}, slip {:.3e}), x = {:.6e} m, late range {:.1e} m",
            D::DIM,
            h.dt,
            h.angle,
            h.angle - phi,
            h.x_end,
            h.x_max_late - h.x_min_late
        );
        assert!(
            h.angle > phi,
            "the elastic angle is a lower bound: {}",
            h.angle
        );
        // bounded: a slip of a few elastic angles, R φ ≪ the creep's 1e-4 m
        assert!(h.angle * s.r < 1e-6, "{}", h.angle);
        assert!(h.x_max_late - h.x_min_late < 1e-6 * h.x_end, "{h:?}");
        assert!(h.w_mean_late.abs() < 1e-12, "{h:?}");
    }
    // epsd on a gentle slope, tan θ = 0.3 μr: a swing to twice the drive's peak (the
    // step response of the undamped rolling spring) stays below the cap, the response is
    // elastic throughout (a slip would show as φ ≠ φ_el below), and the
    // sphere settles at the elastic angle φ = F_t L/k_r, with its centre displaced by
    // x = F_t/k_t + L φ — the tangential spring's stretch F_t/k_t is as large as R φ,
    // because k_r = k_t R².
    let tan = 0.3 * MU_R;
    let s = statics(tan);
    assert!(2.0 * step_peak(E_HOLD) * s.f_t * s.l < MU_R * s.f_n * s.r);
    // k_t (and so k_r) depend on the overlap, which depends on cos θ
    let phi = s.f_t * s.l / (s.k_t * s.r * s.r);
    let x = s.f_t / s.k_t + s.l * phi;
    for fr in FRACTIONS {
        let h = hold::<D>("epsd", E_HOLD, tan, fr, 1.0);
        println!(
            "dim {} epsd at tan θ = 0.3 μr, Δt = {:.3e} s: φ = {:.6e} rad (F_t L/k_r = {phi:.6e}), x = {:.6e} m (F_t/k_t + L φ = {x:.6e}), late range {:.1e} m",
            D::DIM,
            h.dt,
            h.angle,
            h.x_end,
            h.x_max_late - h.x_min_late
        );
        // φ is Σ ω Δt with the full-step ω, which differs from the half-step ω of the
        // update by O(Δt²) terms of the transient: 1e-3 is loose for that, tight for the
        // physics (a slip would be tens of %).
        assert!((h.angle / phi - 1.0).abs() < 1e-3, "{} vs {phi}", h.angle);
        assert!((h.x_end / x - 1.0).abs() < 1e-3, "{} vs {x}", h.x_end);
        assert!(h.x_max_late - h.x_min_late < 1e-6 * x, "{h:?}");
    }
}

#[test]
fn cdt_and_epsd_hold_on_the_incline_3d() {
    holds::<D3>();
}

#[test]
fn cdt_and_epsd_hold_on_the_incline_planar() {
    holds::<D2>();
}

fn creeps<D: Dim>() {
    let tan = 0.8 * MU_R;
    let s = statics(tan);
    let tau_o = s.f_t * s.l;
    let mut prev: Option<f64> = None;
    for fr in FRACTIONS {
        let h = hold::<D>("cdt-relative", E_CREEP, tan, fr, 1.0);
        let w = tau_o * h.dt / s.inertia;
        let late_rate = (h.x_max_late - h.x_min_late) / 0.5;
        println!(
            "dim {} cdt-relative, Δt = {:.3e} s ({fr} T_R): rolled {:.4e} m in 1 s, steady ω = {:.6e} rad/s (τ_o Δt/I = {w:.6e}), late rate {late_rate:.4e} m/s (ω L = {:.4e})",
            D::DIM,
            h.dt,
            h.x_end,
            h.w_mean_late,
            w * s.l
        );
        assert!(
            (h.w_mean_late / w - 1.0).abs() < 1e-3,
            "{} vs {w}",
            h.w_mean_late
        );
        // The creep moves the centre at ω L (rolling without slip, the tangential
        // spring at constant stretch).
        assert!((late_rate / (w * s.l) - 1.0).abs() < 1e-3, "{late_rate}");
        // Its transient is short: nearly all of the 1 s is creep (0.14 % more at e = 0.5).
        assert!((h.x_end / (w * s.l) - 1.0).abs() < 0.01, "{}", h.x_end);
        if let Some(p) = prev {
            assert!((p / h.w_mean_late / 2.0 - 1.0).abs() < 1e-3, "Δt scaling");
        }
        prev = Some(h.w_mean_late);
    }
}

#[test]
fn cdt_relative_creeps_linearly_in_dt_3d() {
    creeps::<D3>();
}

#[test]
fn cdt_relative_creeps_linearly_in_dt_planar() {
    creeps::<D2>();
}

/// Acceleration down the slope between t = 0.1 s and 0.3 s.
fn rolling_acceleration<D: Dim>(model: &str, tan_theta: f64) -> f64 {
    let sc = incline_hold(D::DIM as u8, model, E_HOLD, tan_theta, 0.2, 0.3, 0.0).load();
    let mut sim = Sim::<D>::new(&sc).unwrap();
    sim.run_until(0.1).unwrap();
    let (t1, v1) = (sim.time(), sim.frame().particles[0].velocity[0]);
    sim.run_until(0.3).unwrap();
    let (t2, v2) = (sim.time(), sim.frame().particles[0].velocity[0]);
    (v2 - v1) / (t2 - t1)
}

fn control<D: Dim>() {
    let tan = 1.2 * MU_R;
    let s = statics(tan);
    for model in ["cdt", "epsd", "cdt-relative"] {
        let arm = if model == "cdt" { s.l } else { s.r };
        let t = MU_R * s.f_n * arm;
        let expect = (s.f_t * s.l - t) * s.l / (s.inertia + s.m * s.l * s.l);
        let a = rolling_acceleration::<D>(model, tan);
        println!(
            "dim {} {model} at tan θ = 1.2 μr: a = {a:.5} m/s² (expected {expect:.5})",
            D::DIM
        );
        assert!((a / expect - 1.0).abs() < 0.005, "{model}: {a} vs {expect}");
    }
}

#[test]
fn every_model_rolls_on_the_steeper_control_incline_3d() {
    control::<D3>();
}

#[test]
fn every_model_rolls_on_the_steeper_control_incline_planar() {
    control::<D2>();
}

/// ω_y after every step of [`squeezed_sphere`] with μ = 0.5 (3 ms; 175 steps at Δt = 0.2 T_R).
fn squeezed<D: Dim>(model: &str, fraction: f64) -> Vec<f64> {
    omega_y_per_step::<D>(&squeezed_sphere(D::DIM as u8, model, MU_R, fraction, 0.5).load())
}

/// The largest |ω| after the first step, and over the last millisecond.
fn spin_after(w: &[f64]) -> (f64, f64) {
    let max = w[1..].iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let late = w[w.len() * 2 / 3..]
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    (max, late)
}

/// Numerical stability of the rolling limiters on a particle with several contacts
/// (issue 14; `docs/measured/rolling-multicontact/README.md`). A model must take energy
/// out of the spin: |ω| never above where the first step left it, and the spin gone
/// (< 1e-6 rad/s) over the last millisecond.
///
/// - `cdt`, the set-valued per-particle limiter, at Δt = 0.2 T_R: 0 from the second step.
/// - `epsd`, a spring up to its cap, at 0.2 T_R: 2.4e-12 rad/s.
/// - `cdt-relative` at 0.1 T_R. Each contact may use 1/max(n_i, n_j) of the cap
///   I*|ω_r|/Δt (n: the particles' contacts after the last pass). Until 2026-12-25 each
///   contact took the whole cap; four caps together then reversed the spin about
///   threefold per step: at 0.2 T_R up to a cycle 0, +96.8, +96.8, 0, −96.8, … rad/s
///   that never decayed, and at 0.1 T_R a transient of 12.5 rad/s before it decayed (so
///   this assertion fails on the old cap). The counts are 0 on the first step (nothing touched before),
///   so that step alone takes whole caps.
/// - `cdt-relative` at 0.2 T_R still grows (asserted above 1 rad/s at 3 ms, so that a
///   better limiter shows up here). The shared caps together make a dead-beat damper
///   (I|ω|/Δt); an explicit damper of that strength leaves the leapfrog stable only for
///   ω₀Δt < √2 instead of 2, and this sphere's fastest rotational mode (four contacts at
///   2 % overlap, 200 times its weight each) lies above √2 at 0.2 T_R, below it at 0.1.
fn squeeze_stability<D: Dim>() {
    for (model, fraction) in [("cdt", 0.2), ("epsd", 0.2), ("cdt-relative", 0.1)] {
        let w = squeezed::<D>(model, fraction);
        let first = w[0].abs().max(1.0);
        let (max, late) = spin_after(&w);
        println!(
            "dim {} {model} at {fraction} T_R: ω after step 1 {:+.3e}, max |ω| after it {max:.3e}, over the last ms {late:.3e} rad/s",
            D::DIM,
            w[0]
        );
        if model != "cdt-relative" {
            assert!(
                first <= 1.0 + 1e-12,
                "{model}: the spin grew to {} rad/s",
                w[0]
            );
        }
        assert!(
            max <= first + 1e-12,
            "{model}: the spin grew to {max} rad/s"
        );
        assert!(late < 1e-6, "{model}: still {late} rad/s after 2 ms");
    }
    let w = squeezed::<D>("cdt-relative", 0.2);
    let (max, late) = spin_after(&w);
    println!(
        "dim {} cdt-relative at 0.2 T_R: max |ω| {max:.3e}, over the last ms {late:.3e} rad/s",
        D::DIM
    );
    assert!(
        late > 1.0,
        "cdt-relative at 0.2 T_R: {late} rad/s: the documented fast-mode growth is gone — update the docs and this test"
    );
}

#[test]
fn a_squeezed_sphere_stops_spinning_with_every_rolling_model_3d() {
    squeeze_stability::<D3>();
}

#[test]
fn a_squeezed_sphere_stops_spinning_with_every_rolling_model_planar() {
    squeeze_stability::<D2>();
}

/// The shared `cdt-relative` cap on its own (issue 14): the squeezed sphere without sliding
/// friction (μ = 0, so no tangential springs), where the four walls' rolling torques are
/// the only torques. Each wall's torque reaches its cap here (T Δt / I = 24.6 rad/s per
/// wall against a spin of 1 rad/s), so the four shared caps together are exactly the
/// torque that stops the spin within a step: ω_y must be exactly 0 from the second step on.
/// The first step (contact counts still 0, whole caps) may overshoot, but not beyond the
/// initial spin in size. With whole caps, as before 2026-12-25, the spin went +1, −3, +9,
/// then −22.3 rad/s for good.
fn shared_cap_stops_dead<D: Dim>() {
    let sc = squeezed_sphere(D::DIM as u8, "cdt-relative", MU_R, 0.2, 0.0).load();
    let w = omega_y_per_step::<D>(&sc);
    println!("dim {}: ω_y after steps 1-4 {:?}", D::DIM, &w[..4]);
    assert!(w[0].abs() <= 1.0, "first step: {}", w[0]);
    assert!(
        w[1..].iter().all(|&x| x == 0.0),
        "not stopped: {:?}",
        &w[..8]
    );
}

#[test]
fn four_shared_caps_stop_a_frictionless_squeezed_spin_in_one_step_3d() {
    shared_cap_stops_dead::<D3>();
}

#[test]
fn four_shared_caps_stop_a_frictionless_squeezed_spin_in_one_step_planar() {
    shared_cap_stops_dead::<D2>();
}
