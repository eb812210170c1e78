//! Hertz normal force with the EDEM viscous damping (report Eqs. 14–24); the formulas
//! behind its coefficients (E*, β, the restitution modes, Eq. 18's R*) are shared by every
//! engine and live in [`crate::model::hertz`], derived once per pair in
//! [`crate::model::pairs`]. The force itself, F_n = max(k_n δ^{3/2} − g_n δ^{1/4} v_n, 0)
//! (elastic part, then the dashpot; never attractive), is computed by
//! [`super::batch::law`].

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
}
