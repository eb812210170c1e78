//! The semi-discrete screening layer model: state layout, right-hand side, Jacobian
//! action and mass matrix of the method-of-lines DAE.
//!
//! # Equations
//!
//! Four sub-layers with bulk thicknesses h_r (remained, coarse), h_rs (segregating,
//! the feed mixture at M_i), h_s (separated fines, moving at R v_r) and h_sp (packed
//! fines, static). In flux form, with a(x) the flow area per unit thickness
//! (see [`super::grid`]: a = w in 2D, a = 2π x cos φ in 3D):
//!
//! ```text
//! ∂h_r/∂t  = −(1/a) ∂(a h_r v_r)/∂x    + q (1 − M_i)/(M_i (1 − ε_r))     Eq. 77 / 84
//! ∂h_rs/∂t = −(1/a) ∂(a h_rs v_r)/∂x   − q /(M_i (1 − ε_rs))             Eq. 78 / 85
//! ∂h_s/∂t  = −(1/a) ∂(a h_s R v_r)/∂x  + (q − p)/(1 − ε_s)               Eq. 79 / 86
//! ∂h_sp/∂t =                             p /(1 − ε_sp)                    Eq. 80 / 87
//! ∂[a (h_t − (1 − R) h_s) v_r]/∂x = a S,                                 Eq. 60 / 89
//! S = q/M_i [(1 − M_i)/(1 − ε_r) − 1/(1 − ε_rs)] + (q − p)/(1 − ε_s)
//! ```
//!
//! with q = Q cos φ · σ(h_rs/h_t) and p = P cos φ · σ(h_s/h_t) (switching, below).
//! Boundary conditions Eq. 81 at x = x_0: h_rs = h_t, h_r = h_s = h_sp = 0, and the
//! inlet velocity from the feed, Eq. 72 (2D: F_V = v h_t w (1 − ε_rs)) or Eq. 88 (3D:
//! F_V = 2π x_0 cos φ v h_t (1 − ε_rs)). Initial conditions Eq. 82: every sub-layer empty.
//! Mixing ratio along the heap line Eq. 83 (with ε_sp for the packed sub-layer, below).
//!
//! # Decisions on the report's typos and gaps
//!
//! - **Eq. 80 vs Eq. 50/87 (ε_s vs ε_sp).** Eq. 50 and Eq. 87 divide the packing source
//!   by (1 − ε_sp), Eq. 80 by (1 − ε_s). The packed sub-layer has its own voidage, so we
//!   use ε_sp (parameter `voidage_packed`, defaulting to ε_s: Tables 4–7 give no ε_sp and
//!   Eq. 83 weights h_sp with (1 − ε_s), so with the default both readings coincide).
//!   Eq. 83 then weights h_sp with (1 − ε_sp). This is the only choice under which the
//!   solids volume of fines is conserved for ε_sp ≠ ε_s: the separated layer loses
//!   p solids volume per area and time, the packed one must gain p; the conservation
//!   test runs with ε_sp ≠ ε_s to pin this.
//! - **Eq. 49/79 (ε_s).** Both print (Q − P) cos φ/(1 − ε_s) for the separated layer,
//!   which is consistent; the velocity equation's last term uses the same ε_s.
//! - **Eq. 57 typo.** The second term reads ∂(h_r v_rs)/∂x; it is ∂(h_rs v_rs)/∂x (Eq. 58).
//! - **Eq. 89 (3D velocity).** Printed without the "+" between the two source terms and
//!   with 1/(1 − ε_s) where Eq. 85 has 1/(1 − ε_rs). Summing Eqs. 84–86 with
//!   h_r + h_rs + h_s = h_t constant (exactly as Eqs. 56–60 do in 2D) gives
//!   ∂[(h_t − (1 − R) h_s) v_r x]/∂x = x {Q cos φ/M_i [(1 − M_i)/(1 − ε_r) −
//!   1/(1 − ε_rs)] plus (Q − P) cos φ/(1 − ε_s)}: the sign is "+" and the voidage is
//!   ε_rs, as used here.
//!   The conservation test (3D, ε_rs ≠ ε_s) pins it: with ε_s in place of ε_rs the total
//!   flowing thickness would drift off h_t.
//! - **Eq. 82 vs Eq. 51.** Eq. 82 starts from an empty heap line while Eq. 51 assumes
//!   h_r + h_rs + h_s = h_t. We track all four thicknesses (h_r is *not* eliminated as
//!   h_t − h_rs − h_s) and close the velocity with Eq. 60/89. Then the deficit
//!   δ = h_r + h_rs + h_s − h_t obeys ∂δ/∂t = −(1/a) ∂(a δ v_r)/∂x exactly (also
//!   discretely): behind the advancing front δ = 0 (Eq. 51 holds), ahead of it all
//!   layers are empty (Eq. 82 holds), and the front moves with v_r.
//! - **3D inner radius.** Eq. 88 is singular at x = 0; the heap line starts at the
//!   edge of the feed, x_0 = D/(2 cos φ) with D the feeder opening (Tables 5 and 7).
//! - **Angle for the 2D tables.** Tables 4 and 6 give no angle of repose; the presets
//!   use φ = 30°, the value of Tables 5 and 7.
//!
//! # Exhaustion (switching function)
//!
//! Where the segregating layer has no fines left (h_rs → 0) screening must stop, and
//! where the separated layer is empty (h_s → 0) nothing can pack. Both rates are
//! multiplied by σ(η) = η / sqrt(η² + η_e²), η the thickness in units of h_t and η_e the
//! `exhaustion_thickness` (default 10⁻³). σ is smooth (the BDF needs a smooth right-hand
//! side: no `max`, no branch), σ(0) = 0, σ ≈ 1 once η ≫ η_e, and it is odd, so near zero
//! the sink is *linear*, dh/dt ≈ −k h/η_e: h = 0 is an attracting fixed point that an
//! implicit step cannot cross, and a round-off undershoot is pushed back rather than
//! driven further down. The same σ multiplies every term in which a rate appears (all
//! sub-layers and the velocity equation), so fines and coarse stay exactly conserved.
//! Ahead of the advancing front h_rs = 0, so the same switch keeps the empty heap line
//! empty. The price is a stiff decay rate k/η_e; BDF handles it.
//!
//! # Discretisation
//!
//! Finite volumes, first-order upwind by default (v_r > 0 everywhere, so the upwind side is
//! always the cell upstream; there is no data-dependent branch). The velocity enters
//! through the bulk flow at each face, G_{i+½} = a (h_t − (1 − R) h_s,i) v_{i+½}, as an
//! algebraic unknown: Eq. 60/89 becomes the local constraint
//! G_{i+½} − G_{i−½} = A_i S_i. Each layer's flow through the face is then
//! G h_k,i/(h_t − (1 − R) h_s,i) (times R for the separated layer), which sums to G when
//! Eq. 51 holds. This keeps the Jacobian block-bidiagonal (an ODE formulation with v_r
//! from a running quadrature would couple every cell to all upstream cells) and makes
//! the system an index-1 DAE for the BDF with a singular mass matrix. Two more
//! differential unknowns integrate the solids outflow of fines and coarse at x = L, so
//! the conservation balance is exact to the Newton tolerance rather than to a
//! quadrature of the outflow.
//!
//! **TVD scheme** (`numerics.scheme = "tvd"`, `--scheme tvd`): the same finite volumes
//! with a MUSCL reconstruction at each face from the upstream cell, u_f = u_i + s_i/2,
//! s_i the van Leer slope of the backward and forward differences (harmonic mean,
//! 0 at an extremum: face values stay between neighbours, so no new extrema and
//! thicknesses stay ≥ 0), of η_r, η_rs, η_s and τ = η_r + η_rs + η_s, then scaled to sum
//! to τ_f (see [`Model::face_state`]). Cell 0 uses the inlet as its upstream
//! neighbour, the last cell is first order. The stencil couples cell i to i − 2 … i + 1,
//! so its Newton matrix is banded, not block bidiagonal: [`super::linear::BandedLu`]
//! solves it when the BDF integrates it. By default the TVD scheme runs on the SSP
//! integrator instead ([`super::explicit`]: explicit SSP-RK3 fluxes at a Courant number
//! of 0.4, local sources split off and solved implicitly), because the BDF of order ≥ 2
//! does not keep TVD fronts monotone: it undershot ahead of them (down to −1.6e-5 h_t
//! at atol = 1e-2 rtol), needed atol = 1e-6 rtol, and took 5× the steps of upwind.
//! Measured (`heapseg slm bench`, README): at equal cells TVD is 2.3–7× more accurate
//! than upwind on coarse grids; on Table 6 it reaches a profile error of 6.8e-4 at 240
//! cells (upwind: 6.4e-3), in 0.14 s with the SSP integrator against 0.82 s with the
//! BDF. Its L1 error still falls only about first order on fine grids (Table 7 3D:
//! 8.9e-3, 4.9e-3, 3.0e-3 at 120, 240, 480 cells), as for any scheme on a profile with
//! a jump: the error sits in the few cells of the separated layer's front. Upwind stays
//! the default ([`super::params::DEFAULT_SCHEME`]).
//!
//! # Scaling
//!
//! Unknowns are η = h/h_t, g = G/G_in with G_in = F_V/(1 − ε_rs) the bulk feed, and the
//! outflow Φ in seconds of feed (solids outflow / F_V); `atol` applies to these.

use super::grid::Grid;
use super::params::{Scheme, SlmParams};

/// Unknowns per cell: η_r, η_rs, η_s, η_sp, g_{i+½}.
pub const PER_CELL: usize = 5;

/// Switching function σ(η) = η / sqrt(η² + e²).
#[inline]
pub fn switch(eta: f64, e: f64) -> f64 {
    eta / (eta * eta + e * e).sqrt()
}

/// dσ/dη = e² / (η² + e²)^{3/2}.
#[inline]
pub fn switch_derivative(eta: f64, e: f64) -> f64 {
    let s = eta * eta + e * e;
    e * e / (s * s.sqrt())
}

/// The semi-discrete model: grid, constants, and the DAE's functions.
#[derive(Debug, Clone)]
pub struct Model {
    pub params: SlmParams,
    pub grid: Grid,
    /// h_t, m.
    pub ht: f64,
    /// G_in = F_V/(1 − ε_rs), m³/s bulk.
    pub gin: f64,
    /// Q used (m/s), after Eq. 76 if a correlation was given.
    pub q: f64,
    /// c_i = G_in/(h_t A_i), 1/s.
    c: Vec<f64>,
    r: f64,
    mi: f64,
    e: f64,
    /// Source coefficients in η per second.
    k_r: f64,
    k_rs: f64,
    k_s: f64,
    k_ps: f64,
    k_sp: f64,
    /// Solid fractions.
    s_r: f64,
    s_rs: f64,
    s_s: f64,
    s_sp: f64,
    /// Flux discretisation.
    scheme: Scheme,
}

/// van Leer's limited slope of a cell from its backward and forward differences
/// `a`, `b`: the harmonic mean 2ab/(a + b) where they have the same sign, 0 at an
/// extremum. It lies between 0 and 2 min(|a|, |b|), so the face value u + s/2 lies
/// between the cell's value and its downstream neighbour's (no new extrema, TVD).
#[inline]
pub fn van_leer(a: f64, b: f64) -> f64 {
    if a * b > 0.0 {
        2.0 * a * b / (a + b)
    } else {
        0.0
    }
}

/// Partial derivatives (∂s/∂a, ∂s/∂b) of [`van_leer`].
#[inline]
pub fn van_leer_derivative(a: f64, b: f64) -> (f64, f64) {
    if a * b > 0.0 {
        let d = (a + b) * (a + b);
        (2.0 * b * b / d, 2.0 * a * a / d)
    } else {
        (0.0, 0.0)
    }
}

/// Inlet values (Eq. 81) of the reconstructed variables τ = η_r + η_rs + η_s, η_r,
/// η_rs, η_s.
const INLET: [f64; 4] = [1.0, 0.0, 1.0, 0.0];

/// The reconstructed variables (τ, η_r, η_rs, η_s) of cell `i`.
#[inline]
fn recon_vars(y: &[f64], i: usize) -> [f64; 4] {
    let b = PER_CELL * i;
    [y[b] + y[b + 1] + y[b + 2], y[b], y[b + 1], y[b + 2]]
}

/// Fluxes per cell: φ_r, φ_rs, φ_s (flow per unit G).
#[inline]
fn phis(r: f64, er: f64, ers: f64, es: f64) -> (f64, f64, f64, f64) {
    let d = 1.0 - (1.0 - r) * es;
    (er / d, ers / d, r * es / d, d)
}

/// η(h) of dη/dt = a − k σ(η) = a − k w(η) η, w = 1/√(η² + η_e²), for η(0) = `eta0`
/// ≥ 0 and a = `inflow`/h ≥ 0 (see [`Model::local_sources`]; screening has no inflow):
/// the exponential midpoint rule η(h) = η0 E(x) + a h Φ1(x), x = k h w(η_m), with
/// E(x) = 1/(1 + x + x²/2) in place of e^−x and Φ1(x) = (1 − E(x))/x =
/// (1 + x/2)/(1 + x + x²/2) in place of (1 − e^−x)/x (each to the order a second-order
/// step needs), η_m the same rule over h/2 from w(η0). E and Φ1 lie in (0, 1], so η
/// stays ≥ 0 whatever the step (L-stable: E → 0 as x → ∞), and without inflow it stays
/// below η0; where η ≪ η_e (w constant) it is the Padé form of the exact linear decay.
#[inline]
fn source_step(eta0: f64, inflow: f64, k: f64, h: f64, e: f64) -> f64 {
    let a = inflow / h;
    let w = |eta: f64| 1.0 / (eta * eta + e * e).sqrt();
    let step = |x: f64, hh: f64| {
        let den = 1.0 / (1.0 + x * (1.0 + 0.5 * x));
        eta0 * den + a * hh * (1.0 + 0.5 * x) * den
    };
    let mid = step(0.5 * k * h * w(eta0), 0.5 * h);
    step(k * h * w(mid), h)
}

impl Model {
    /// Build the model for validated parameters on `cells` cells.
    pub fn new(params: &SlmParams, cells: usize) -> Self {
        let p = params;
        let grid = Grid::new(p, cells);
        let ht = p.layer_thickness;
        let gin = p.feed_rate / (1.0 - p.voidage_segregating);
        let q = p.penetration_rate();
        let qc = q * p.cos_phi();
        let pc = p.packing_rate * p.cos_phi();
        let mi = p.mixing_ratio;
        let c = grid.cell_area.iter().map(|a| gin / (ht * a)).collect();
        Self {
            params: p.clone(),
            ht,
            gin,
            q,
            c,
            r: p.velocity_ratio,
            mi,
            e: p.numerics.exhaustion_thickness,
            k_r: qc * (1.0 - mi) / (mi * (1.0 - p.voidage_remained) * ht),
            k_rs: qc / (mi * (1.0 - p.voidage_segregating) * ht),
            k_s: qc / ((1.0 - p.voidage_separated) * ht),
            k_ps: pc / ((1.0 - p.voidage_separated) * ht),
            k_sp: pc / ((1.0 - p.voidage_packed) * ht),
            s_r: 1.0 - p.voidage_remained,
            s_rs: 1.0 - p.voidage_segregating,
            s_s: 1.0 - p.voidage_separated,
            s_sp: 1.0 - p.voidage_packed,
            scheme: p.numerics.scheme,
            grid,
        }
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.grid.len()
    }

    /// Total number of unknowns (5 per cell + 2 outflow integrals).
    pub fn n_unknowns(&self) -> usize {
        PER_CELL * self.cells() + 2
    }

    /// Index of the outflow integral of fines (coarse is the next one).
    pub fn outflow_index(&self) -> usize {
        PER_CELL * self.cells()
    }

    /// Consistent initial state (Eq. 82: empty heap line; then S = 0, so G = G_in).
    pub fn initial_state(&self, y: &mut [f64]) {
        y.fill(0.0);
        for i in 0..self.cells() {
            y[PER_CELL * i + 4] = 1.0;
        }
    }

    /// Mass matrix diagonal: 1 for differential unknowns, 0 for the face flows.
    pub fn mass_diagonal(&self, i: usize) -> f64 {
        if i < self.outflow_index() && i % PER_CELL == 4 {
            0.0
        } else {
            1.0
        }
    }

    /// The flux discretisation of this model.
    pub fn scheme(&self) -> Scheme {
        self.scheme
    }

    /// (η_r, η_rs, η_s) at face i+½ seen from upstream (cell i): the cell values for
    /// the upwind scheme. For TVD, the MUSCL reconstruction u_i + s_i/2 with van Leer's
    /// slope s_i of each of η_r, η_rs, η_s (each stays within its neighbours, so stays
    /// ≥ 0) and of τ = η_r + η_rs + η_s; the three are then scaled by
    /// (τ_f Σ + η_e²)/(Σ² + η_e²), Σ = Σ_k η_k,f, so that behind the front (Σ ≈ 1) they sum
    /// to τ_f to within η_e² = 1e-6: the deficit δ = τ − 1 of Eq. 51 is itself
    /// reconstructed (advected by the TVD scheme) and stays 0 wherever it is 0. The
    /// η_e² keeps the factor near 1 where everything is empty (ahead of the front,
    /// where round-off of ±10⁻¹⁰ would otherwise make τ_f/Σ arbitrary).
    /// Cell 0 takes the inlet (Eq. 81) as its upstream neighbour at Δx/2; the last
    /// cell is first order (no downstream neighbour at the outflow).
    #[inline]
    pub fn face_state(&self, y: &[f64], i: usize) -> (f64, f64, f64) {
        let b = PER_CELL * i;
        let n = self.cells();
        if self.scheme == Scheme::Upwind || i + 1 == n {
            return (y[b], y[b + 1], y[b + 2]);
        }
        let u = recon_vars(y, i);
        let d = recon_vars(y, i + 1);
        let up = if i == 0 {
            None
        } else {
            Some(recon_vars(y, i - 1))
        };
        let mut f = [0.0; 4];
        for k in 0..4 {
            let a = match up {
                None => 2.0 * (u[k] - INLET[k]),
                Some(w) => u[k] - w[k],
            };
            f[k] = u[k] + 0.5 * van_leer(a, d[k] - u[k]);
        }
        let sum = f[1] + f[2] + f[3];
        let e2 = self.e * self.e;
        let scale = (f[0] * sum + e2) / (sum * sum + e2);
        (f[1] * scale, f[2] * scale, f[3] * scale)
    }

    /// Directional derivative of [`Model::face_state`] along `v`.
    #[inline]
    fn face_state_derivative(&self, y: &[f64], v: &[f64], i: usize) -> (f64, f64, f64) {
        let b = PER_CELL * i;
        let n = self.cells();
        if self.scheme == Scheme::Upwind || i + 1 == n {
            return (v[b], v[b + 1], v[b + 2]);
        }
        let (u, du) = (recon_vars(y, i), recon_vars(v, i));
        let (d, dd) = (recon_vars(y, i + 1), recon_vars(v, i + 1));
        let mut f = [0.0; 4];
        let mut df = [0.0; 4];
        for k in 0..4 {
            let (a, da) = if i == 0 {
                (2.0 * (u[k] - INLET[k]), 2.0 * du[k])
            } else {
                let (w, dw) = (recon_vars(y, i - 1), recon_vars(v, i - 1));
                (u[k] - w[k], du[k] - dw[k])
            };
            let bb = d[k] - u[k];
            f[k] = u[k] + 0.5 * van_leer(a, bb);
            let (sa, sb) = van_leer_derivative(a, bb);
            df[k] = du[k] + 0.5 * (sa * da + sb * (dd[k] - du[k]));
        }
        let sum = f[1] + f[2] + f[3];
        let dsum = df[1] + df[2] + df[3];
        let e2 = self.e * self.e;
        let (num, den) = (f[0] * sum + e2, sum * sum + e2);
        let scale = num / den;
        let dscale = (df[0] * sum + f[0] * dsum) / den - num * 2.0 * sum * dsum / (den * den);
        (
            df[1] * scale + f[1] * dscale,
            df[2] * scale + f[2] * dscale,
            df[3] * scale + f[3] * dscale,
        )
    }

    /// Right-hand side F(y) of M y' = F(y).
    pub fn rhs(&self, y: &[f64], f: &mut [f64]) {
        let n = self.cells();
        let (r, e) = (self.r, self.e);
        // upstream face: inlet, Eq. 81
        let (mut g_up, mut fr_up, mut frs_up, mut fs_up) = (1.0, 0.0, 1.0, 0.0);
        for i in 0..n {
            let b = PER_CELL * i;
            let (ers, es, g) = (y[b + 1], y[b + 2], y[b + 4]);
            let (fer, fers, fes) = self.face_state(y, i);
            let (pr, prs, ps, _) = phis(r, fer, fers, fes);
            let (fr, frs, fs) = (g * pr, g * prs, g * ps);
            let sq = switch(ers, e);
            let sp = switch(es, e);
            let ci = self.c[i];
            f[b] = -ci * (fr - fr_up) + self.k_r * sq;
            f[b + 1] = -ci * (frs - frs_up) - self.k_rs * sq;
            f[b + 2] = -ci * (fs - fs_up) + self.k_s * sq - self.k_ps * sp;
            f[b + 3] = self.k_sp * sp;
            let s = (self.k_r - self.k_rs + self.k_s) * sq - self.k_ps * sp;
            f[b + 4] = g - g_up - s / ci;
            (g_up, fr_up, frs_up, fs_up) = (g, fr, frs, fs);
        }
        self.outflow_rows(fr_up, frs_up, fs_up, f);
    }

    /// The two outflow rows of `f` (solids outflow of fines, then coarse, in seconds of
    /// feed per second) from the flows `fr`, `frs`, `fs` of the remained, segregating and
    /// separated sub-layers through the last face; linear in them, so the Jacobian rows
    /// are the same map of their derivatives.
    #[inline]
    fn outflow_rows(&self, fr: f64, frs: f64, fs: f64, f: &mut [f64]) {
        let o = self.outflow_index();
        let inv = 1.0 - self.params.voidage_segregating;
        f[o] = (frs * self.s_rs * self.mi + fs * self.s_s) / inv;
        f[o + 1] = (fr * self.s_r + frs * self.s_rs * (1.0 - self.mi)) / inv;
    }

    /// The face flows g_{i+½} of the state `y` from their constraint (Eq. 60/89:
    /// g_{i+½} = g_{i−½} + A_i S_i / G_in, g_{−½} = 1 at the inlet), written into `y`:
    /// the algebraic part of the DAE solved exactly (it is explicit in the thicknesses).
    pub fn solve_face_flows(&self, y: &mut [f64]) {
        let mut g = 1.0;
        for i in 0..self.cells() {
            g += self.source_flow(y, i);
            y[PER_CELL * i + 4] = g;
        }
    }

    /// g_{i+½} − g_{i−½} = A_i S_i / G_in of cell `i` (the velocity constraint).
    #[inline]
    fn source_flow(&self, y: &[f64], i: usize) -> f64 {
        let b = PER_CELL * i;
        let sq = switch(y[b + 1], self.e);
        let sp = switch(y[b + 2], self.e);
        ((self.k_r - self.k_rs + self.k_s) * sq - self.k_ps * sp) / self.c[i]
    }

    /// The transport part of the right-hand side (the fluxes alone, no sources) of the
    /// differential unknowns and the two outflow integrals, with the face flows that
    /// the thicknesses of `y` imply (computed on the way, as
    /// [`Model::solve_face_flows`] does; the face-flow slots of `y` are not read); the
    /// face-flow rows of `f` are 0. The step limit is [`Model::courant_rate`].
    pub fn transport(&self, y: &[f64], f: &mut [f64]) {
        let n = self.cells();
        let r = self.r;
        let (mut fr_up, mut frs_up, mut fs_up) = (0.0, 1.0, 0.0);
        let mut g = 1.0;
        for i in 0..n {
            let b = PER_CELL * i;
            g += self.source_flow(y, i);
            let (fer, fers, fes) = self.face_state(y, i);
            let (pr, prs, ps, _) = phis(r, fer, fers, fes);
            let (fr, frs, fs) = (g * pr, g * prs, g * ps);
            let ci = self.c[i];
            f[b] = -ci * (fr - fr_up);
            f[b + 1] = -ci * (frs - frs_up);
            f[b + 2] = -ci * (fs - fs_up);
            f[b + 3] = 0.0;
            f[b + 4] = 0.0;
            (fr_up, frs_up, fs_up) = (fr, frs, fs);
        }
        self.outflow_rows(fr_up, frs_up, fs_up, f);
    }

    /// The largest Courant number per unit time of the fluxes of [`Model::transport`],
    /// max_i c_i g_{i+½} max(1, R)/d_{i+½} (1/s): the speed of the fastest sub-layer (v_r,
    /// or R v_r when R > 1) over the cell length, so that a step h moves it h × that
    /// many cells. It is bounded without reconstructing the faces: each face's
    /// d = 1 − (1 − R) η_s taken at the smaller
    /// of its two cells' values (the slower face, for R < 1 and R > 1), with the face flows of
    /// `y`. A limited face value of η_s lies between its two cells' values, so this
    /// bounds the rate up to the scaling of [`Model::face_state`] (1 + O(η_e²) behind
    /// the front). The face flows are computed from the thicknesses, as in
    /// [`Model::transport`].
    pub fn courant_rate(&self, y: &[f64]) -> f64 {
        let n = self.cells();
        let r = self.r;
        let speed = r.max(1.0);
        let d_of = |i: usize| 1.0 - (1.0 - r) * y[PER_CELL * i + 2];
        let mut rate = 0.0f64;
        let mut g = 1.0;
        for i in 0..n {
            g += self.source_flow(y, i);
            let di = d_of(i);
            let d = if i + 1 < n { di.min(d_of(i + 1)) } else { di };
            rate = rate.max(speed * self.c[i] * g.abs() / d.max(r.min(1.0)));
        }
        rate
    }

    /// The local sources (screening and packing, Eqs. 77–80 / 84–87 without their
    /// fluxes) of every cell over a time `h`, in place, conserving fines and coarse
    /// exactly and keeping every thickness ≥ 0:
    ///
    /// - screening, dη_rs/dt = −k_rs σ(η_rs), by a second-order exponential midpoint
    ///   rule that keeps η_rs in (0, η_rs(0)] whatever the step ([`source_step`]). The
    ///   screened amount Δ_q = (η_rs(0) − η_rs(h))/k_rs then feeds the remained and
    ///   separated layers (+k_r Δ_q, +k_s Δ_q), exactly as the rates do;
    /// - packing, dη_s/dt = k_s Δ_q/h − k_ps σ(η_s) (the screening inflow at its mean
    ///   rate over the step, which keeps the step second order), by the same kind of
    ///   exponential midpoint rule with that inflow; the packed layer gains what the
    ///   separated one lost to packing, times k_sp/k_ps.
    pub fn local_sources(&self, y: &mut [f64], h: f64) {
        let e = self.e;
        for i in 0..self.cells() {
            let b = PER_CELL * i;
            let mut dq = 0.0;
            if self.k_rs > 0.0 && y[b + 1] != 0.0 {
                let old = y[b + 1];
                let new = source_step(old.abs(), 0.0, self.k_rs, h, e).copysign(old);
                dq = (old - new) / self.k_rs;
                y[b + 1] = new;
                y[b] += self.k_r * dq;
            }
            let inflow = self.k_s * dq;
            if self.k_ps > 0.0 {
                let old = y[b + 2];
                let new = source_step(old, inflow, self.k_ps, h, e);
                let dp = (old + inflow - new) / self.k_ps;
                y[b + 2] = new;
                y[b + 3] += self.k_sp * dp;
            } else {
                y[b + 2] += inflow;
            }
        }
    }

    /// Jacobian action J(y) v (exact, including the limiter's derivative).
    pub fn jac_mul(&self, y: &[f64], v: &[f64], out: &mut [f64]) {
        let n = self.cells();
        let (r, e) = (self.r, self.e);
        let (mut dfr_up, mut dfrs_up, mut dfs_up, mut dg_up) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let b = PER_CELL * i;
            let (ers, es, g) = (y[b + 1], y[b + 2], y[b + 4]);
            let (vrs, vs, vg) = (v[b + 1], v[b + 2], v[b + 4]);
            let (er_f, ers_f, es_f) = self.face_state(y, i);
            let (vr_f, vrs_f, vs_f) = self.face_state_derivative(y, v, i);
            let (pr, prs, ps, d) = phis(r, er_f, ers_f, es_f);
            let d2 = d * d;
            let dpr = vr_f / d + er_f * (1.0 - r) * vs_f / d2;
            let dprs = vrs_f / d + ers_f * (1.0 - r) * vs_f / d2;
            let dps = r * vs_f / d2;
            let dfr = vg * pr + g * dpr;
            let dfrs = vg * prs + g * dprs;
            let dfs = vg * ps + g * dps;
            let dsq = switch_derivative(ers, e) * vrs;
            let dsp = switch_derivative(es, e) * vs;
            let ci = self.c[i];
            out[b] = -ci * (dfr - dfr_up) + self.k_r * dsq;
            out[b + 1] = -ci * (dfrs - dfrs_up) - self.k_rs * dsq;
            out[b + 2] = -ci * (dfs - dfs_up) + self.k_s * dsq - self.k_ps * dsp;
            out[b + 3] = self.k_sp * dsp;
            let ds = (self.k_r - self.k_rs + self.k_s) * dsq - self.k_ps * dsp;
            out[b + 4] = vg - dg_up - ds / ci;
            (dfr_up, dfrs_up, dfs_up, dg_up) = (dfr, dfrs, dfs, vg);
        }
        self.outflow_rows(dfr_up, dfrs_up, dfs_up, out);
    }

    /// Structural non-zeros (row, column) of the Jacobian of [`Model::rhs`], sorted
    /// and unique: the upwind stencil (own cell and the cell upstream), the local
    /// sources, the face-flow constraint, and the two outflow rows.
    pub fn jacobian_pattern(&self) -> Vec<(usize, usize)> {
        let n = self.cells();
        let mut nz = Vec::with_capacity(16 * n + 8);
        for i in 0..n {
            let b = PER_CELL * i;
            let own: [(usize, &[usize]); 5] = [
                (b, &[b, b + 1, b + 2, b + 4]),
                (b + 1, &[b + 1, b + 2, b + 4]),
                (b + 2, &[b + 1, b + 2, b + 4]),
                (b + 3, &[b + 2]),
                (b + 4, &[b + 1, b + 2, b + 4]),
            ];
            for (row, cols) in own {
                for &c in cols {
                    nz.push((row, c));
                }
            }
            if i > 0 {
                let u = b - PER_CELL;
                for (row, cols) in [
                    (b, [u, u + 2, u + 4].as_slice()),
                    (b + 1, &[u + 1, u + 2, u + 4]),
                    (b + 2, &[u + 2, u + 4]),
                    (b + 4, &[u + 4]),
                ] {
                    for &c in cols {
                        nz.push((row, c));
                    }
                }
            }
        }
        if self.scheme == Scheme::Tvd {
            // face i+½ reads cells i − 1, i, i + 1; cell i's balance reads faces i ± ½:
            // the thickness rows of cell i see (η_r, η_rs, η_s) of cells i − 2 … i + 1
            for i in 0..n {
                let b = PER_CELL * i;
                for j in i.saturating_sub(2)..(i + 2).min(n) {
                    for row in b..b + 3 {
                        for k in 0..3 {
                            nz.push((row, PER_CELL * j + k));
                        }
                    }
                }
            }
        }
        let o = self.outflow_index();
        let l = PER_CELL * (n - 1);
        for c in [l + 1, l + 2, l + 4] {
            nz.push((o, c));
        }
        for c in [l, l + 1, l + 2, l + 4] {
            nz.push((o + 1, c));
        }
        nz.sort_unstable_by_key(|&(r, c)| (c, r));
        nz.dedup();
        nz
    }

    /// Per-cell physical fields of a state vector.
    pub fn fields(&self, t: f64, y: &[f64]) -> Fields {
        let n = self.cells();
        let ht = self.ht;
        let mut f = Fields {
            t,
            x: self.grid.centres.clone(),
            h_r: Vec::with_capacity(n),
            h_rs: Vec::with_capacity(n),
            h_s: Vec::with_capacity(n),
            h_sp: Vec::with_capacity(n),
            v_r: Vec::with_capacity(n),
            v_face: Vec::with_capacity(n),
            flow_face: Vec::with_capacity(n),
            flow_rs_face: Vec::with_capacity(n),
            fines: Vec::with_capacity(n),
            solids: Vec::with_capacity(n),
            mixing_ratio: Vec::with_capacity(n),
            outflow_fines: self.params.feed_rate * y[self.outflow_index()],
            outflow_coarse: self.params.feed_rate * y[self.outflow_index() + 1],
        };
        let r = self.r;
        let mut v_up = self.params.inlet_velocity();
        for i in 0..n {
            let b = PER_CELL * i;
            let (er, ers, es, esp, g) = (y[b], y[b + 1], y[b + 2], y[b + 3], y[b + 4]);
            // the face's own (reconstructed) state carries the flow through it
            let (fer, fers, fes) = self.face_state(y, i);
            let (_, prs, _, d) = phis(r, fer, fers, fes);
            let v_face = g * self.gin / (self.grid.face_area[i + 1] * ht * d);
            f.v_face.push(v_face);
            f.flow_face.push(g * self.gin);
            f.flow_rs_face.push(g * self.gin * prs);
            f.h_r.push(er * ht);
            f.h_rs.push(ers * ht);
            f.h_s.push(es * ht);
            f.h_sp.push(esp * ht);
            f.v_r.push(0.5 * (v_up + v_face));
            v_up = v_face;
            // Eq. 83 (solids volume per unit area), with ε_sp for the packed layer.
            let fines = ht * (ers * self.s_rs * self.mi + es * self.s_s + esp * self.s_sp);
            let solids = ht * (er * self.s_r + ers * self.s_rs + es * self.s_s + esp * self.s_sp);
            f.fines.push(fines);
            f.solids.push(solids);
            f.mixing_ratio.push(if solids > EMPTY * ht {
                Some((fines / solids).clamp(0.0, 1.0))
            } else {
                None
            });
        }
        f
    }
}

/// Solids thickness (fraction of h_t) below which a column counts as empty and its
/// mixing ratio is undefined (the front has not reached it yet).
pub const EMPTY: f64 = 1e-6;

/// Physical fields at one time, SI units.
#[derive(Debug, Clone)]
pub struct Fields {
    pub t: f64,
    pub x: Vec<f64>,
    pub h_r: Vec<f64>,
    pub h_rs: Vec<f64>,
    pub h_s: Vec<f64>,
    pub h_sp: Vec<f64>,
    /// v_r at the cell centre (mean of the two faces), m/s.
    pub v_r: Vec<f64>,
    /// v_r at the downstream face x_{i+½} of each cell, m/s.
    pub v_face: Vec<f64>,
    /// Bulk volume flow of the flowing layer through face x_{i+½}, G = a (h_t −
    /// (1 − R) h_s) v_r, m³/s.
    pub flow_face: Vec<f64>,
    /// Bulk volume flow of the segregating sub-layer through face x_{i+½},
    /// a h_rs v_r, m³/s.
    pub flow_rs_face: Vec<f64>,
    /// Solids volume of fines per unit area in the column (flowing + packed), m.
    pub fines: Vec<f64>,
    /// Solids volume per unit area in the column, m.
    pub solids: Vec<f64>,
    /// Eq. 83; `None` where the column is still empty.
    pub mixing_ratio: Vec<Option<f64>>,
    /// Solids volume of fines that left the heap end so far, m³.
    pub outflow_fines: f64,
    /// Solids volume of coarse that left the heap end so far, m³.
    pub outflow_coarse: f64,
}
