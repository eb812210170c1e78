//! Mindlin tangential spring with history, dashpot and Coulomb limit (report Eqs. 27–34,
//! 36).
//!
//! - Spring (Eqs. 28, 29): F_t^S = −k_t δ_t with k_t = 8 G* √(R* δ_n) and
//!   G* = 1/((2 − ν_i)/G_i + (2 − ν_j)/G_j). The spring multiplies the *current* k_t by
//!   the stored displacement (the total-displacement form).
//! - History (Eqs. 30–32): at the first step of a contact δ_t = V_t min(δ_n / |V_n|, Δt)
//!   (only the part of the step since touching counts). **Eq. 31 is garbled** in the
//!   report (δ_t(t+Δt) = δ_t(t+Δt) + V_t Δt); the intended form, used here, is
//!   δ_t(t+Δt) = δ_t(t) + V_t Δt, with V_t the tangential contact velocity of Eq. 32 at
//!   the half step (the velocity that moved the particles over the step, so the
//!   displacement is second-order accurate).
//! - The stored displacement is kept in the tangent plane as the contact rotates: each
//!   step it is projected onto the plane normal to the current n and rescaled to its
//!   previous length.
//! - Dashpot (Eq. 36): F_t^D = −2 √(5/6) β √(S_t m*) V_t with S_t = k_t, i.e.
//!   γ_t = g_t δ^{1/4}, g_t = −2 √(5/6) β √(8 G* √R* m*); V_t with the predicted
//!   end-of-step velocities (as the normal dashpot).
//! - Coulomb (Eqs. 33, 34): if |F_t| > μ |F_n| (F_n the total, clamped normal force),
//!   F_t = μ |F_n| F_t/|F_t| and the history is rescaled so that the spring alone carries
//!   that force, δ_t = −F_t / k_t.
//!
//! With μ = 0 none of this runs: no history is stored, and there is no tangential force.
//!
//! The law is computed by [`super::batch::law`] (on components, one statement for the
//! scalar and the batched paths).

/// Mindlin coefficients of a contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentialLaw {
    /// 8 G* √R*: k_t = kt √δ.
    pub kt: f64,
    /// g_t with γ_t = g_t δ^{1/4}.
    pub gt: f64,
    /// Coulomb coefficient μ.
    pub mu: f64,
}

impl TangentialLaw {
    pub fn new(g_star: f64, r_star: f64, m_star: f64, beta: f64, mu: f64) -> Self {
        let kt = 8.0 * g_star * r_star.sqrt();
        Self {
            kt,
            gt: -2.0 * (5.0f64 / 6.0).sqrt() * beta * (kt * m_star).sqrt(),
            mu,
        }
    }
}
