//! Rolling resistance: three small models, chosen per pair of materials. None of this
//! runs for a pair with μr = 0 ([`crate::scene::Pair::effective_rolling`]).
//!
//! - [`RollingModel::Cdt`] — the report's Eq. 35 (EDEM's standard model):
//!   τ_i = −μr |F_n| L_i ω̂_i with the particle's *own* angular velocity and L_i the distance
//!   from its centre to the contact point; F_n is the total normal force. The pair pass only
//!   produces the magnitudes μr |F_n| L_i and μr |F_n| L_j; the direction −ω̂ and the limiter
//!   are applied per particle when the torques are gathered ([`cdt_torque`]).
//! - [`RollingModel::CdtRelative`] — as LIGGGHTS 3.8 `rolling_friction cdt` computes it:
//!   τ_i = −μr k_n δ^{3/2} R* ω̂_r with ω_r = ω_i − ω_j, the torsion (normal) part removed
//!   afterwards, τ_j = −τ_i. At a wall ω_j = 0 and R* = R_i.
//! - [`RollingModel::Epsd`] — an elastic–plastic spring (LIGGGHTS `epsd2`, YADE Mindlin
//!   `includeMoment`): the torque is incremented by −k_r Δθ_r with Δθ_r the rolling part of
//!   (ω_i − ω_j) Δt (half-step ω), k_r = k_t R*² (k_t = 8 G* √(R* δ) as in Eq. 29, even when
//!   μ = 0), kept in the tangent plane, and capped at μr |F_n| R* with F_n the total normal
//!   force (elastic + dashpot, clamped ≥ 0); no rolling dashpot.
//!
//!   *Decision (2026-12-18): the cap's load is the total normal force.* The report has no
//!   epsd (it is a model of the codes, after Ai et al. 2011, whose cap is μr R* f_n with
//!   the contact's normal force), and the two codes heapseg compares with both use the
//!   total: LIGGGHTS 3.8 `rolling_model_epsd2.h` caps at `fabs(sidata.Fn)*reff*rmu` with
//!   `Fn` = k_n δ − γ_n v_n clamped at 0 by `limitForce on` (`normal_model_hertz.h`), and
//!   YADE's Mindlin law caps `momentBend` with the normal force after its viscous part.
//!   Until then heapseg capped with the elastic part k_n δ^{3/2} only, a model difference
//!   in the one rolling model the built-in verification set uses because all three codes
//!   implement it. `rolling_load = "elastic"` keeps the old cap (native only: the decks
//!   refuse it).
//!
//! - [`RollingModel::CdtExplicit`] — Eq. 35 as a plain explicit force law (issue 14,
//!   experiment 6): τ_i = −(Σ μr |F_n| L_i) ω̂_i with the half-step own ω, no limiter
//!   ([`cdt_explicit_torque`]); per contact the direction is the same ω̂_i, so the sum
//!   over contacts is taken first, as for `cdt`.
//!
//! The pair keys `rolling_arm` (`contact` = L_i | `r-star` = R*), `rolling_load` (`total`
//! | `elastic` part of F_n) and `rolling_omega` (`own` | `relative`) switch one
//! ingredient of the CDT models at a time (issue 14, experiment 5); unset, each is the
//! model's own choice. `epsd` reads `rolling_load` too (the load of its cap). The ω family carries its limiter with it: own ω is the
//! per-particle set-valued limiter of `cdt` (one direction per particle), relative ω the
//! per-contact cap of `cdt-relative` (one direction per contact, torsion part removed,
//! reaction −τ on j, scaled by L_j/L_i with the contact arm).
//!
//! # The CDT limiter
//! Explicit CDT applies a torque of fixed size against ω̂. On a particle that has (nearly)
//! stopped rotating, a torque of full size reverses ω within one step, and ω then flips
//! sign every step: a resting sphere jitters forever. Rolling friction, like Coulomb
//! friction, can at most *stop* a rotation, and while the other torques are within its
//! reach it holds the particle still. So:
//!
//! - `cdt` is applied per particle as a set-valued (implicit) friction torque. With τ_o the
//!   particle's other torques and ω_{n+½} its half-step angular velocity, the torque that
//!   would leave it at rest after the step is τ* = −(I ω_{n+½}/Δt + τ_o). If |τ*| ≤ T =
//!   Σ μr |F_n| L_i (summed over its contacts) the CDT torque is τ* (static rolling
//!   friction: the particle stops rotating); otherwise it is T τ*/|τ*|, which for a rolling
//!   particle (I|ω|/Δt ≫ |τ_o|) is Eq. 35's −T ω̂. A particle at rest with no other torque
//!   gets none, so a sphere at rest stays at rest.
//! - `cdt-relative`: per contact, |τ| is capped at s I* |ω_r| / Δt with the reduced inertia
//!   I* = I_i I_j / (I_i + I_j) (I_i at a wall), the half-step ω_r, and the contact's share
//!   s = 1 / max(n_i, n_j, 1), where n is a particle's number of contacts (pairs and walls,
//!   of any model) that touched after the last force pass.
//!
//!   *Decision (2026-12-25, issue 14): the cap is shared among a particle's contacts.*
//!   Neither the report (Eq. 35 has no limiter) nor LIGGGHTS (no cap at all) settles it.
//!   With a whole cap per contact, the caps of a particle's contacts add up: on a particle
//!   whose neighbours barely turn (a wall, or coarse neighbours of a fine one: I* ≈ I),
//!   n capped contacts change ω by about (1 − n_eff)ω per step, n_eff = Σ (1 − (ω̂·n_c)²),
//!   so the spin flipped sign every step and grew once n_eff > 2. Fines deep in settled
//!   heaps spun at 2 rad/s (CI-scale case 3) to 10 rad/s (report-scale case 3) on average,
//!   against 0.16 with `cdt`. With the share, each contact changes ω_i by at most
//!   |ω_r|/n_i within the step, so the particle's contacts together at most stop the
//!   relative rotation. From the rolling torques alone, for fixed neighbours |ω| cannot
//!   grow (the sum of the n torques is at most I|ω|/Δt long, and each has a non-negative
//!   component along ω̂), and in a bed of free particles the capped step map has its
//!   eigenvalues in [−1, 1] (Gershgorin: each row's weights Σ s I*/I_i ≤ 1). The force
//!   pass counts the contacts (integers, the same for any thread count); after a rebuild,
//!   an insertion or a resume they are recounted from the pair list's contact states, so
//!   a resumed run repeats. They lag by one step: a contact
//!   that touches for the first time is not counted yet (on a scene's first step every
//!   count is 0, so that step takes whole caps). The price: the model holds nothing
//!   statically (the incline creep of `tests/dem_rolling_hold.rs`, ω = τ_o Δt / I), and a
//!   particle held by n contacts now creeps at about that single-contact rate where the
//!   whole caps gave τ_o Δt / (n I). Measured in the CI-scale case-3 heap, the deep fines'
//!   mean |ω| went from 2.19 to 0.167 rad/s (`cdt`: 0.16; LIGGGHTS: 0.45).
//!
//!   *What remains:* the shared caps together are a dead-beat rotational damper
//!   (I|ω|/Δt). An explicit damper of that strength leaves the leapfrog stable only for
//!   ω₀Δt < √2 instead of 2, ω₀ the fastest rotational mode of the tangential springs. A
//!   sphere squeezed by four walls at 2 % overlap (200 times its weight each) has that
//!   mode above √2 at Δt = 0.2 T_R: its spin still grows there, while it decays at 0.1 T_R
//!   as LIGGGHTS' does (`tests/dem_rolling_hold.rs`, `tests/liggghts_live.rs`). Halving the
//!   share (a softer damper, stable to ω₀Δt < √3) doubled the deep fines' mean spin in the
//!   CI-scale heap and still let the squeezed sphere grow, so it was not taken. The cure
//!   would be set-valued like `cdt`'s (the other torques inside the limiter), which needs
//!   the particle sums before the contact torques. See
//!   `docs/measured/rolling-multicontact/README.md`.
//!
//! A plain cap |τ| ≤ I|ω|/Δt for `cdt` (tried first) is not enough in a pile: once capped it
//! acts as a dead-beat rotational damper that, combined with the stiff tangential springs,
//! halves the Verlet stability range of the rotational modes, and piles at 0.9 of the
//! critical step kept a Coulomb-bounded jitter (mean speed ~1 cm/s, `tests/dem_extremes.rs`).
//! The `epsd` spring needs no limiter: it is elastic up to its cap.

pub use crate::scene::RollingModel;

use crate::math::{Dim, Vector};

/// Per-particle CDT torque (the set-valued limiter of the module docs): `t_sum` = Σ μr |F_n|
/// L_i over the particle's contacts, `w_mid` the half-step angular velocity, `t_other` the
/// particle's other torques.
#[inline]
pub fn cdt_torque<D: Dim>(t_sum: f64, w_mid: D::A, t_other: D::A, inertia: f64, dt: f64) -> D::A {
    let need = -(w_mid * (inertia / dt) + t_other);
    let m = need.norm();
    if m <= t_sum || m == 0.0 {
        need
    } else {
        need * (t_sum / m)
    }
}

/// `cdt-explicit` torque: −`t_sum` ω̂ with `w_mid` the half-step own angular velocity;
/// none when ω = 0.
#[inline]
pub fn cdt_explicit_torque<D: Dim>(t_sum: f64, w_mid: D::A) -> D::A {
    let w = w_mid.norm();
    if w == 0.0 {
        D::A::zero()
    } else {
        w_mid * (-t_sum / w)
    }
}

/// `cdt-relative` torque on i (on j it is the negative): −μr F_el R* ω̂_r with the
/// torsion part removed, capped at I* |ω_r| / Δt; `w_rel` is the half-step ω_i − ω_j.
#[inline(always)]
pub fn cdt_relative_torque<D: Dim>(
    mu_r: f64,
    fn_elastic: f64,
    r_star: f64,
    w_rel: D::A,
    n: D::V,
    i_star: f64,
    dt: f64,
) -> D::A {
    let w = w_rel.norm();
    let t = (mu_r * fn_elastic * r_star).min(i_star * w / dt);
    let tau = D::ang_tangential(w_rel * (-t / w), n);
    // a select, not an early return: the batched pair loop runs this on SIMD lanes
    if w == 0.0 { D::A::zero() } else { tau }
}

/// `epsd` torque on i (on j it is the negative). `hist` is the stored torque, updated in
/// place; `w_rel_mid` the half-step relative angular velocity; `kt_sqrt` = 8 G* √R* so that
/// k_r = kt_sqrt √δ R*²; `load` the normal force of the cap μr load R*; `new_contact`
/// resets the spring.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn epsd_torque<D: Dim>(
    hist: &mut D::A,
    new_contact: bool,
    mu_r: f64,
    load: f64,
    r_star: f64,
    kt_sqrt: f64,
    sqrt_delta: f64,
    w_rel_mid: D::A,
    n: D::V,
    dt: f64,
) -> D::A {
    let kr = kt_sqrt * sqrt_delta * r_star * r_star;
    let old = if new_contact {
        D::A::zero()
    } else {
        // Keep the stored torque in the tangent plane, with its length.
        let o2 = hist.norm_sq();
        let mut h = D::ang_tangential(*hist, n);
        let h2 = h.norm_sq();
        if h2 > 0.0 && h2 != o2 {
            h = h * (o2 / h2).sqrt();
        }
        h
    };
    let mut m = old - D::ang_tangential(w_rel_mid, n) * (kr * dt);
    let cap = mu_r * load * r_star;
    let m2 = m.norm_sq();
    if m2 > cap * cap && m2 > 0.0 {
        m = m * (cap / m2.sqrt());
    }
    *hist = m;
    m
}
