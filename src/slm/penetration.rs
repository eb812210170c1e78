//! Penetration rate of the fines through the framing coarse particles, Eqs. 61–76.
//!
//! Two implementations of the same physics, so that each checks the other:
//! [`q_from_openings`] follows the derivation step by step (number of openings Eq. 61/63,
//! equivalent opening diameter Eq. 64, framing voidage from the mixing ratio Eq. 70),
//! and [`q_eq76`] is the report's closed form Eq. 76 in A, B, p and K.
//!
//! Report notes (decisions):
//! - Eq. 61 prints the number of openings as δ(1 − ε_f)/(π d_f²) while the text under it
//!   and Eq. 63 use (1 − ε_f)/(π d_f²/6); Eq. 76's factor 6/π confirms the latter.
//! - Eq. 75's last form prints `sqrt(K/(F_V(1−M_i))) − 1` with the −1 outside the root;
//!   the line before it and Eq. 76 have it inside, which is what the algebra gives.
//! - Eq. 76 needs ε only through K = F_V/(1 − ε) (Eq. 74). We take ε as the voidage of
//!   the fed mixture, ε = ε_rs, so the same ε feeds the inlet velocity (Eq. 72/88).
//! - When the bracket B·sqrt(…) − d_s/d_f is ≤ 0 the fines are larger than the
//!   equivalent openings and cannot percolate: Q = 0 (Eq. 62 is only meant for
//!   D_e > d_s; a fractional power of a negative number is undefined).

use serde::{Deserialize, Serialize};

/// Constants of the penetration-rate correlation, Eq. 76.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Correlation {
    /// A = α δ (m^(3−p)/s).
    pub a: f64,
    /// B = sqrt(2(1−β)/(3δ)).
    pub b: f64,
    /// Exponent p of Eq. 62.
    pub p: f64,
    /// d_s / d_f.
    pub size_ratio: f64,
    /// d_f, diameter of the framing (coarse) particles, m.
    pub coarse_diameter: f64,
}

/// Eq. 76: Q = (6 d_f^(p−2)/π)(A/K)(1 − M_i) F_V [B sqrt(K/(F_V(1 − M_i)) − 1) − d_s/d_f]^p.
pub fn q_eq76(c: &Correlation, mi: f64, feed_rate: f64, k: f64) -> f64 {
    let arg = k / (feed_rate * (1.0 - mi)) - 1.0;
    if arg <= 0.0 {
        return 0.0;
    }
    let bracket = c.b * arg.sqrt() - c.size_ratio;
    if bracket <= 0.0 {
        return 0.0;
    }
    6.0 * c.coarse_diameter.powf(c.p - 2.0) / std::f64::consts::PI * c.a / k
        * (1.0 - mi)
        * feed_rate
        * bracket.powf(c.p)
}

/// Micro-parameters of Eqs. 61–65 (before they are lumped into A and B).
#[derive(Debug, Clone, Copy)]
pub struct Openings {
    /// α of Eq. 62 (m^(3−p)/s).
    pub alpha: f64,
    /// δ, effective openings per framing particle.
    pub delta: f64,
    /// β, ineffective fraction of the void area.
    pub beta: f64,
    /// p of Eq. 62.
    pub p: f64,
    /// d_f, m.
    pub coarse_diameter: f64,
    /// d_s, m.
    pub fine_diameter: f64,
}

impl Openings {
    /// The lumped constants of Eq. 66: A = α δ, B = sqrt(2(1 − β)/(3δ)).
    pub fn lumped(&self) -> Correlation {
        Correlation {
            a: self.alpha * self.delta,
            b: (2.0 * (1.0 - self.beta) / (3.0 * self.delta)).sqrt(),
            p: self.p,
            size_ratio: self.fine_diameter / self.coarse_diameter,
            coarse_diameter: self.coarse_diameter,
        }
    }
}

/// Eqs. 63, 64 and 70 evaluated step by step: ε_f = (1 − ε) M_i + ε, D_e from Eq. 64,
/// Q = δ (1 − ε_f)/(π d_f²/6) α (D_e − d_s)^p; zero when D_e ≤ d_s.
pub fn q_from_openings(o: &Openings, mi: f64, eps: f64) -> f64 {
    let eps_f = (1.0 - eps) * mi + eps;
    let de = o.coarse_diameter
        * (2.0 / 3.0 * (1.0 - o.beta) / o.delta).sqrt()
        * (eps_f / (1.0 - eps_f)).sqrt();
    let gap = de - o.fine_diameter;
    if gap <= 0.0 {
        return 0.0;
    }
    let openings =
        o.delta * (1.0 - eps_f) / (std::f64::consts::PI * o.coarse_diameter.powi(2) / 6.0);
    openings * o.alpha * gap.powf(o.p)
}
