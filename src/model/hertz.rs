//! The Hertz–dashpot formulas every engine shares (report Eqs. 14–24): effective
//! moduli (Eq. 19, Mindlin's G*), the EDEM damping ratio β (Eq. 22) and its correction
//! for the Hertz spring, the head-on impact scales used by the critical steps. The
//! native contact law ([`crate::dem::contact::normal`]), the LIGGGHTS and YADE
//! generators and the pair table ([`super::pairs`]) all call these; none has its own.
//!
//! # The normal law (Eqs. 14–24)
//!
//! - Spring (Eqs. 14, 17): F_n^S = k_n δ^{3/2}, k_n = 4/3 E* √R*.
//! - Eq. 18 is missing from the report: R* = R_i R_j / (R_i + R_j); at a wall (a sphere of
//!   infinite radius) R* = R_i. E* by Eq. 19; m* by Eq. 21 (m* = m_i at a wall).
//! - Dashpot (Eqs. 20, 22, 23): F_n^D = −2 √(5/6) β √(S_n m*) v_n with
//!   β = ln e / √(ln² e + π²) ≤ 0 and S_n = 2 E* √(R* δ). With the δ^{1/4} this is
//!   γ_n = g_n δ^{1/4}, g_n = −2 √(5/6) β √(2 E* √R* m*).
//! - The total normal force is clamped at zero: never attractive. A pair then separates
//!   when the dashpot would pull, before the overlap reaches zero.
//!
//! # Restitution modes
//! With the Hertz spring, the dashpot above does not return the input e (it is exact only
//! for a linear spring). Scaling δ = X x, t = T τ with X/T = v₀ and T² = m*/(k_n X^{1/2})
//! turns the head-on two-body equation into the universal
//!
//!   x'' = −max(0, x^{3/2} + c x^{1/4} x'),  x(0) = 0, x'(0) = 1,   c = √5 |β|,
//!
//! so the rebound ratio e_eff = −x'(τ_end) depends on β alone — not on the speed, the
//! masses or the moduli. [`restitution_of_damping`] integrates it (classical RK4,
//! Δτ = 2·10⁻⁵, the end of contact interpolated linearly; error below 10⁻⁵).
//! `restitution_mode = "effective"` inverts it by bisection ([`damping_for_restitution`])
//! so that a head-on impact rebounds with exactly the e the user typed; the corrected
//! β then drives both the normal and the tangential dashpot (Eq. 36), which keeps their
//! EDEM ratio.

use crate::scene::RestitutionMode;

/// β of Eq. 22 (≤ 0; 0 for e = 1).
pub fn beta_edem(e: f64) -> f64 {
    if e >= 1.0 {
        return 0.0;
    }
    let l = e.ln();
    l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt()
}

/// The dimensionless damping c = √5 |β| of the universal impact equation.
pub fn dimensionless_damping(beta: f64) -> f64 {
    5f64.sqrt() * beta.abs()
}

/// Rebound ratio of the universal Hertz–dashpot impact with dimensionless damping `c`
/// (see the module docs). Returns (e_eff, contact duration in units of T).
pub fn restitution_of_damping(c: f64) -> (f64, f64) {
    let h = 2e-5;
    let acc = |x: f64, v: f64| -> f64 {
        let xp = x.max(0.0);
        let f = xp * xp.sqrt() + c * xp.sqrt().sqrt() * v;
        -f.max(0.0)
    };
    let (mut x, mut v, mut t) = (0.0f64, 1.0f64, 0.0f64);
    loop {
        let k1x = v;
        let k1v = acc(x, v);
        let k2x = v + 0.5 * h * k1v;
        let k2v = acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v);
        let k3x = v + 0.5 * h * k2v;
        let k3v = acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v);
        let k4x = v + h * k3v;
        let k4v = acc(x + h * k3x, v + h * k3v);
        let xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        let vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if xn <= 0.0 && t > 0.0 {
            // Linear interpolation of the crossing; the velocity is smooth there.
            let s = x / (x - xn);
            return (-(v + s * (vn - v)), t + s * h);
        }
        if vn >= 0.0 && xn < 1e-12 && t > 10.0 {
            // Fully overdamped: the pair sticks (e = 0).
            return (0.0, t);
        }
        x = xn;
        v = vn;
        t += h;
        if t > 1e4 {
            return (0.0, t);
        }
    }
}

/// The dimensionless damping c for which a head-on impact rebounds with `e`
/// (bisection on c; e_eff(c) decreases monotonically).
pub fn damping_for_restitution(e: f64) -> f64 {
    if e >= 1.0 {
        return 0.0;
    }
    // Bracket: e_eff(0) = 1; grow the upper bound until e_eff < e.
    let mut hi = 1.0;
    while restitution_of_damping(hi).0 > e && hi < 1e3 {
        hi *= 2.0;
    }
    let mut lo = 0.0;
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if restitution_of_damping(mid).0 > e {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-7 * hi.max(1e-3) {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The β a pair's dashpots use: Eq. 22 (`edem`), or corrected so that a head-on impact
/// rebounds with `e` (`effective`).
pub fn beta_for(e: f64, mode: RestitutionMode) -> f64 {
    match mode {
        RestitutionMode::Edem => beta_edem(e),
        RestitutionMode::Effective => -damping_for_restitution(e) / 5f64.sqrt(),
    }
}

/// Effective restitution e_eff of a given β (the number users get in `edem` mode).
pub fn effective_restitution(beta: f64) -> f64 {
    restitution_of_damping(dimensionless_damping(beta)).0
}

/// E* of Eq. 19.
pub fn effective_youngs(e1: f64, nu1: f64, e2: f64, nu2: f64) -> f64 {
    1.0 / ((1.0 - nu1 * nu1) / e1 + (1.0 - nu2 * nu2) / e2)
}

/// G* = 1 / ((2 − ν_i)/G_i + (2 − ν_j)/G_j) (Mindlin).
pub fn effective_shear(g1: f64, nu1: f64, g2: f64, nu2: f64) -> f64 {
    1.0 / ((2.0 - nu1) / g1 + (2.0 - nu2) / g2)
}

/// Head-on Hertz contact duration for e → 1: 2.87 (m*² / (R* E*² v))^{1/5}.
pub fn hertz_time(m_star: f64, r_star: f64, e_star: f64, v: f64) -> f64 {
    2.87 * (m_star * m_star / (r_star * e_star * e_star * v)).powf(0.2)
}

/// Largest Hertz overlap of a head-on impact at speed `v` (no damping):
/// δ_max = (15 m* v² / (16 E* √R*))^{2/5}.
pub fn hertz_max_overlap(m_star: f64, r_star: f64, e_star: f64, v: f64) -> f64 {
    (15.0 * m_star * v * v / (16.0 * e_star * r_star.sqrt())).powf(0.4)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undamped_impact_is_elastic_and_inversion_round_trips() {
        let (e, tc) = restitution_of_damping(0.0);
        assert!((e - 1.0).abs() < 1e-6, "{e}");
        // τ_c = 2 (5/4)^{2/5} ∫₀¹ (1 − u^{5/2})^{-1/2} du = (4/5)(5/4)^{2/5} B(2/5, 1/2)
        // = 3.218065 in these units (closed form via the Beta function).
        assert!((tc - 3.218065).abs() < 1e-5, "{tc}");
        for e in [0.1, 0.5, 0.9] {
            let c = damping_for_restitution(e);
            let back = restitution_of_damping(c).0;
            assert!((back - e).abs() < 1e-5, "{e} {back}");
        }
    }
}
