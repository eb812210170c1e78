//! Hertz normal force with the EDEM viscous damping (report Eqs. 14–24); the formulas
//! behind its coefficients (E*, β, the restitution modes, Eq. 18's R*) are shared by every
//! engine and live in [`crate::model::hertz`], derived once per pair in
//! [`crate::model::pairs`].

/// Hertz spring and damping coefficients of a contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalLaw {
    /// k_n = 4/3 E* √R* (N/m^{3/2}).
    pub kn: f64,
    /// g_n with γ_n = g_n δ^{1/4} (Eq. 20 with Eq. 23).
    pub gn: f64,
}

impl NormalLaw {
    pub fn new(e_star: f64, r_star: f64, m_star: f64, beta: f64) -> Self {
        let sq_r = r_star.sqrt();
        Self {
            kn: 4.0 / 3.0 * e_star * sq_r,
            gn: -2.0 * (5.0f64 / 6.0).sqrt() * beta * (2.0 * e_star * sq_r * m_star).sqrt(),
        }
    }

    /// (elastic part k_n δ^{3/2}, total normal force ≥ 0) for overlap `delta` > 0,
    /// `sqrt_delta` = √δ, `quarter_delta` = δ^{1/4}, and normal relative velocity `vn`
    /// (negative when approaching).
    #[inline(always)]
    pub fn force(&self, delta: f64, sqrt_delta: f64, quarter_delta: f64, vn: f64) -> (f64, f64) {
        let el = self.kn * delta * sqrt_delta;
        let damp = self.gn * quarter_delta * vn;
        (el, (el - damp).max(0.0))
    }
}
