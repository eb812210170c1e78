//! The normal and tangential laws written on components ([`law`]), and a batch of up to
//! [`LANES`] touching sphere–sphere pairs that runs their whole contact, kinematics to
//! torques, lane by lane ([`PairBatch`]).
//!
//! [`law`] is the only statement of Eqs. 14–34 and 36 in the engine: the scalar path
//! ([`super::evaluate`], walls and tests) calls it on one contact, the pair loop on a batch.
//! The pair loop of a step is split in three: the neighbour list is walked and the
//! touching pairs' particle data gathered into the batch; the batch computes (the
//! kinematics of [`super::ContactKin`], [`law`], [`super::torques`]); the forces are summed
//! in pair order (so the sums are those of a pair-by-pair loop) and the contact states
//! stored. In the batch the contacts are independent, the loop body is straight-line
//! (every branch a select) and its arrays are component-major, so the compiler runs it on
//! SIMD lanes: on x86-64 with AVX2 (detected at run time) four contacts at a time,
//! otherwise two (SSE2). The `epsd` spring, which keeps a state per contact, is added
//! when the forces are summed.
//!
//! Both paths perform the same IEEE operations in the same order on every lane (no fused
//! multiply–add: Rust never contracts `a * b + c`), so a contact's force is the same to
//! the last bit whichever path, instruction set or batch position computes it
//! (`batch_matches_the_scalar_law_bit_for_bit`).
//!
//! The one change from the laws as first written: the normal force clamp
//! max(F_el + F_damp, 0) is a select on `x > 0`, so that a total force of exactly −0
//! becomes +0 on every instruction set (`f64::max` leaves the sign of a zero
//! unspecified).

use super::{ContactKin, ContactOut, ContactParams, RollCoef, law_in, torques};
use crate::scene::RollingModel;

/// [`PairBatch::run`]'s code for a batch whose pairs do not share one rolling model.
const MIXED: u8 = u8::MAX;

/// A rolling model as a constant (const generics take no enums).
const fn mode_code(m: RollingModel) -> u8 {
    match m {
        RollingModel::None => 0,
        RollingModel::Cdt => 1,
        RollingModel::CdtExplicit => 2,
        RollingModel::CdtRelative => 3,
        RollingModel::Epsd => 4,
    }
}

#[inline(always)]
const fn model_of(c: u8) -> RollingModel {
    match c {
        1 => RollingModel::Cdt,
        2 => RollingModel::CdtExplicit,
        3 => RollingModel::CdtRelative,
        4 => RollingModel::Epsd,
        _ => RollingModel::None,
    }
}
use crate::math::{Dim, Vector};

/// Contacts per batch: large enough that the chains of a batch overlap, small enough
/// that a batch (about 40 arrays of `LANES` doubles) stays in L1.
pub const LANES: usize = 32;

/// The coefficients of one contact's laws (from [`super::ContactParams`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Coef {
    /// k_n = 4/3 E* √R*.
    pub kn: f64,
    /// g_n with γ_n = g_n δ^{1/4}.
    pub gn: f64,
    /// 8 G* √R* (k_t = kt √δ); 0 with μ = 0.
    pub kt: f64,
    /// g_t with γ_t = g_t δ^{1/4}; 0 with μ = 0.
    pub gt: f64,
    /// Coulomb μ; 0 without tangential force.
    pub mu: f64,
}

/// The key of a lane whose coefficients were written by [`PairBatch::push`].
const NO_KEY: u32 = u32::MAX;

/// One contact's input, vectors as components (the first `dim` are used).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LawIn {
    /// Unit normal from j to i.
    pub n: [f64; 3],
    /// Contact-point relative velocity at the half step (drives the history).
    pub v_mid: [f64; 3],
    /// The same with the predicted end-of-step velocities (drives the dashpots).
    pub v_pred: [f64; 3],
    /// Stored tangential displacement (ignored when `fresh`).
    pub disp: [f64; 3],
    /// Overlap δ > 0.
    pub delta: f64,
    /// First step of the contact (Eq. 30).
    pub fresh: bool,
}

/// One contact's output.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LawOut {
    /// Elastic normal force k_n δ^{3/2}.
    pub fn_el: f64,
    /// Total normal force, ≥ 0.
    pub fn_tot: f64,
    /// √δ (the `epsd` spring uses it).
    pub sq: f64,
    /// Tangential force on i (zero with μ = 0).
    pub ft: [f64; 3],
    /// The updated tangential displacement (meaningless with μ = 0: not stored).
    pub disp: [f64; 3],
}

#[inline(always)]
fn dot(a: &[f64; 3], b: &[f64; 3], dim: usize) -> f64 {
    // left to right, as `Vector::dot`
    let mut s = a[0] * b[0];
    for c in 1..dim {
        s += a[c] * b[c];
    }
    s
}

/// Hertz normal force with the EDEM dashpot (Eqs. 14–24) and the Mindlin tangential
/// spring, dashpot and Coulomb limit (Eqs. 27–34, 36) of one contact, on components;
/// see [`super::normal`] and [`super::tangential`] for the physics and the decisions.
/// Every branch is a select, so that a loop of these runs on SIMD lanes.
#[inline(always)]
pub fn law(c: &Coef, x: &LawIn, dim: usize, dt: f64) -> LawOut {
    let delta = x.delta;
    let sq = delta.sqrt();
    let qd = sq.sqrt();
    let n = &x.n;
    let vn_pred = dot(&x.v_pred, n, dim);
    let fn_el = c.kn * delta * sq;
    let total = fn_el - c.gn * qd * vn_pred;
    let fn_tot = if total > 0.0 { total } else { 0.0 };

    let vn_mid = dot(&x.v_mid, n, dim);
    let mut vt_mid = [0.0; 3];
    let mut vt_pred = [0.0; 3];
    for k in 0..dim {
        vt_mid[k] = x.v_mid[k] - n[k] * vn_mid;
        vt_pred[k] = x.v_pred[k] - n[k] * vn_pred;
    }
    // Eq. 30 on a fresh contact: only the part of the step since first touch.
    let vn = vn_mid.abs();
    let frac = if vn > 0.0 { (delta / vn).min(dt) } else { dt };
    // Eq. 31 otherwise, the stored displacement turned into the tangent plane first.
    let old = dot(&x.disp, &x.disp, dim);
    let along = dot(&x.disp, n, dim);
    let mut d = [0.0; 3];
    for k in 0..dim {
        d[k] = x.disp[k] - n[k] * along;
    }
    let new = dot(&d, &d, dim);
    let rescale = new > 0.0 && new != old;
    let s = (old / new).sqrt();
    let mut disp = [0.0; 3];
    for k in 0..dim {
        let kept = if rescale { d[k] * s } else { d[k] };
        disp[k] = if x.fresh {
            vt_mid[k] * frac
        } else {
            kept + vt_mid[k] * dt
        };
    }
    let kt = c.kt * sq;
    let g = c.gt * qd;
    let mut ft = [0.0; 3];
    for k in 0..dim {
        ft[k] = -(disp[k] * kt) - vt_pred[k] * g;
    }
    // Coulomb (Eqs. 33, 34): scale to the limit, the spring alone carrying it.
    let limit = c.mu * fn_tot;
    let f2 = dot(&ft, &ft, dim);
    let slide = f2 > limit * limit;
    let scale = limit / f2.sqrt();
    let inv_k = 1.0 / kt;
    for k in 0..dim {
        let f = if slide && f2 > 0.0 {
            ft[k] * scale
        } else {
            ft[k]
        };
        ft[k] = f;
        let held = if kt > 0.0 { -(f * inv_k) } else { 0.0 };
        disp[k] = if slide { held } else { disp[k] };
    }
    LawOut {
        fn_el,
        fn_tot,
        sq,
        ft,
        disp,
    }
}

/// Up to [`LANES`] touching sphere–sphere pairs, component-major: what the neighbour
/// walk gathered, then (after [`PairBatch::run`]) their forces and torques.
#[derive(Debug, Clone)]
pub struct PairBatch<D: Dim> {
    /// Pairs pushed since the last [`PairBatch::clear`].
    pub len: usize,
    // in
    d: [[f64; LANES]; 3],
    dist2: [f64; LANES],
    ri: [f64; LANES],
    rj: [f64; LANES],
    dv: [[f64; LANES]; 3],
    dvp: [[f64; LANES]; 3],
    wi: [[f64; LANES]; 3],
    wj: [[f64; LANES]; 3],
    wpi: [[f64; LANES]; 3],
    wpj: [[f64; LANES]; 3],
    /// In: the stored displacement; out: the updated one.
    disp: [[f64; LANES]; 3],
    fresh: [bool; LANES],
    /// [`PairIn::share`].
    share: [f64; LANES],
    // the pair's coefficients
    kn: [f64; LANES],
    gn: [f64; LANES],
    kt: [f64; LANES],
    gt: [f64; LANES],
    mu: [f64; LANES],
    mu_r: [f64; LANES],
    r_star: [f64; LANES],
    i_star: [f64; LANES],
    arm_rstar: [bool; LANES],
    load_elastic: [bool; LANES],
    /// The pair's rolling model, as [`mode_code`] (read only by a batch of mixed models).
    mode: [u8; LANES],
    /// The key of the coefficients a lane holds ([`PairBatch::push_keyed`]; [`NO_KEY`]
    /// after [`PairBatch::push`]).
    key: [u32; LANES],
    // out
    n: [[f64; LANES]; 3],
    w_rel: [[f64; LANES]; 3],
    /// δ / min(R_i, R_j), for the overlap check.
    overlap: [f64; LANES],
    fn_el: [f64; LANES],
    fn_tot: [f64; LANES],
    sq: [f64; LANES],
    f: [[f64; LANES]; 3],
    ti: [[f64; LANES]; 3],
    tj: [[f64; LANES]; 3],
    cdt_i: [f64; LANES],
    cdt_j: [f64; LANES],
    _d: std::marker::PhantomData<D>,
}

impl<D: Dim> Default for PairBatch<D> {
    fn default() -> Self {
        let z = [0.0; LANES];
        Self {
            len: 0,
            // lanes past `len` compute on two harmless overlapping spheres (never read)
            d: [[1e-3; LANES], z, z],
            dist2: [1e-6; LANES],
            ri: [1e-3; LANES],
            rj: [1e-3; LANES],
            dv: [z; 3],
            dvp: [z; 3],
            wi: [z; 3],
            wj: [z; 3],
            wpi: [z; 3],
            wpj: [z; 3],
            disp: [z; 3],
            fresh: [false; LANES],
            share: [1.0; LANES],
            kn: z,
            gn: z,
            kt: z,
            gt: z,
            mu: z,
            mu_r: z,
            r_star: z,
            i_star: z,
            arm_rstar: [false; LANES],
            load_elastic: [false; LANES],
            mode: [0; LANES],
            key: [NO_KEY; LANES],
            n: [z; 3],
            w_rel: [z; 3],
            overlap: z,
            fn_el: z,
            fn_tot: z,
            sq: z,
            f: [z; 3],
            ti: [z; 3],
            tj: [z; 3],
            cdt_i: z,
            cdt_j: z,
            _d: std::marker::PhantomData,
        }
    }
}

#[inline(always)]
fn put(a: &mut [[f64; LANES]; 3], k: usize, c: [f64; 3]) {
    a[0][k] = c[0];
    a[1][k] = c[1];
    a[2][k] = c[2];
}

#[inline(always)]
fn get(a: &[[f64; LANES]; 3], k: usize) -> [f64; 3] {
    [a[0][k], a[1][k], a[2][k]]
}

/// What the neighbour walk gathers for one touching pair (i, j).
#[derive(Debug, Clone, Copy)]
pub struct PairIn<D: Dim> {
    /// x_i − x_j and its square.
    pub d: D::V,
    pub dist2: f64,
    pub ri: f64,
    pub rj: f64,
    /// v_i − v_j at the half step, and with the predicted velocities.
    pub dv: D::V,
    pub dvp: D::V,
    /// ω_i, ω_j at the half step, and predicted.
    pub wi: D::A,
    pub wj: D::A,
    pub wpi: D::A,
    pub wpj: D::A,
    /// Stored tangential displacement (zero when `fresh`).
    pub disp: D::V,
    pub fresh: bool,
    /// The contact's share of the `cdt-relative` cap ([`ContactKin::roll_share`]).
    pub share: f64,
}

impl<D: Dim> PairBatch<D> {
    pub fn is_full(&self) -> bool {
        self.len == LANES
    }
    pub fn clear(&mut self) {
        self.len = 0;
    }
    /// Append a pair of contact parameters `p` (the batch must not be full).
    #[inline(always)]
    pub fn push(&mut self, p: &ContactParams, x: &PairIn<D>) {
        self.push_at(NO_KEY, p, x);
    }

    /// [`PairBatch::push`] of a pair whose parameters `p` are identified by `key`: the
    /// caller promises that a key always comes with the same `p` (the force pass keys by
    /// the pair-table entry). A lane that already holds `key`'s coefficients from an
    /// earlier batch is not written again — in a scene of one species every lane keeps
    /// them from the first batch on. Same values, so the same bits.
    #[inline(always)]
    pub fn push_keyed(&mut self, key: u32, p: &ContactParams, x: &PairIn<D>) {
        debug_assert_ne!(key, NO_KEY);
        self.push_at(key, p, x);
    }

    #[inline(always)]
    fn push_at(&mut self, key: u32, p: &ContactParams, x: &PairIn<D>) {
        let k = self.len;
        put(&mut self.d, k, D::to_comps(&x.d));
        self.dist2[k] = x.dist2;
        self.ri[k] = x.ri;
        self.rj[k] = x.rj;
        put(&mut self.dv, k, D::to_comps(&x.dv));
        put(&mut self.dvp, k, D::to_comps(&x.dvp));
        put(&mut self.wi, k, D::ang_to_comps(&x.wi));
        put(&mut self.wj, k, D::ang_to_comps(&x.wj));
        put(&mut self.wpi, k, D::ang_to_comps(&x.wpi));
        put(&mut self.wpj, k, D::ang_to_comps(&x.wpj));
        put(&mut self.disp, k, D::to_comps(&x.disp));
        self.fresh[k] = x.fresh;
        self.share[k] = x.share;
        if key == NO_KEY || self.key[k] != key {
            self.key[k] = key;
            self.kn[k] = p.coef.kn;
            self.gn[k] = p.coef.gn;
            self.kt[k] = p.coef.kt;
            self.gt[k] = p.coef.gt;
            self.mu[k] = p.coef.mu;
            self.mu_r[k] = p.roll.mu_r;
            self.r_star[k] = p.roll.r_star;
            self.i_star[k] = p.roll.i_star;
            self.arm_rstar[k] = p.roll.arm_rstar;
            self.load_elastic[k] = p.roll.load_elastic;
            self.mode[k] = mode_code(p.rolling);
        }
        self.len = k + 1;
    }

    /// Compute every lane (the lanes past `len` too: a fixed trip count): kinematics,
    /// [`law`], [`super::torques`]. `model` is the rolling model of every pair in the
    /// batch, `None` when the scene mixes models (each lane then reads its own, and the
    /// loop runs one lane at a time); `need_mid` whether a rolling model reads ω_i − ω_j.
    pub fn run(&mut self, model: Option<RollingModel>, need_mid: bool, dt: f64) {
        match model.map(mode_code) {
            Some(0) => self.run_in::<0>(need_mid, dt),
            Some(1) => self.run_in::<1>(need_mid, dt),
            Some(2) => self.run_in::<2>(need_mid, dt),
            Some(3) => self.run_in::<3>(need_mid, dt),
            Some(4) => self.run_in::<4>(need_mid, dt),
            _ => self.lanes::<MIXED>(need_mid, dt),
        }
    }

    fn run_in<const M: u8>(&mut self, need_mid: bool, dt: f64) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { self.run_avx2::<M>(need_mid, dt) };
            return;
        }
        self.lanes::<M>(need_mid, dt);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2<const M: u8>(&mut self, need_mid: bool, dt: f64) {
        self.lanes::<M>(need_mid, dt);
    }

    #[inline(always)]
    fn lanes<const M: u8>(&mut self, need_mid: bool, dt: f64) {
        for k in 0..LANES {
            let d = D::from_comps(get(&self.d, k));
            let (ri, rj) = (self.ri[k], self.rj[k]);
            let dist = self.dist2[k].sqrt();
            let delta = (ri + rj) - dist;
            let n = d * (1.0 / dist);
            let (li, lj) = (ri - 0.5 * delta, rj - 0.5 * delta);
            let wi = D::ang_from_comps(get(&self.wi, k));
            let wj = D::ang_from_comps(get(&self.wj, k));
            let arm = wi * li + wj * lj;
            let arm_p = D::ang_from_comps(get(&self.wpi, k)) * li
                + D::ang_from_comps(get(&self.wpj, k)) * lj;
            let kin = ContactKin::<D> {
                n,
                delta,
                li,
                lj,
                v_mid: D::from_comps(get(&self.dv, k)) - D::cross_av(arm, n),
                v_pred: D::from_comps(get(&self.dvp, k)) - D::cross_av(arm_p, n),
                w_rel_mid: if need_mid { wi - wj } else { D::A::zero() },
                roll_share: self.share[k],
            };
            let coef = Coef {
                kn: self.kn[k],
                gn: self.gn[k],
                kt: self.kt[k],
                gt: self.gt[k],
                mu: self.mu[k],
            };
            let roll = RollCoef {
                mu_r: self.mu_r[k],
                r_star: self.r_star[k],
                i_star: self.i_star[k],
                arm_rstar: self.arm_rstar[k],
                load_elastic: self.load_elastic[k],
            };
            let model = model_of(if M == MIXED { self.mode[k] } else { M });
            let disp = D::from_comps(get(&self.disp, k));
            let o = law(&coef, &law_in(&kin, &disp, self.fresh[k]), D::DIM, dt);
            let out = torques(model, &roll, &kin, &o, dt);
            put(&mut self.n, k, D::to_comps(&n));
            put(&mut self.w_rel, k, D::ang_to_comps(&kin.w_rel_mid));
            self.overlap[k] = delta / ri.min(rj);
            self.fn_el[k] = o.fn_el;
            self.fn_tot[k] = o.fn_tot;
            self.sq[k] = o.sq;
            put(&mut self.disp, k, o.disp);
            put(&mut self.f, k, D::to_comps(&out.f));
            put(&mut self.ti, k, D::ang_to_comps(&out.ti));
            put(&mut self.tj, k, D::ang_to_comps(&out.tj));
            self.cdt_i[k] = out.cdt_i;
            self.cdt_j[k] = out.cdt_j;
        }
    }

    /// Lane `k < len` after [`PairBatch::run`]: its force and torques (without `epsd`).
    #[inline(always)]
    pub fn out(&self, k: usize) -> ContactOut<D> {
        ContactOut {
            f: D::from_comps(get(&self.f, k)),
            ti: D::ang_from_comps(get(&self.ti, k)),
            tj: D::ang_from_comps(get(&self.tj, k)),
            cdt_i: self.cdt_i[k],
            cdt_j: self.cdt_j[k],
        }
    }
    /// Lane `k`'s law output (the updated displacement in `disp`).
    #[inline(always)]
    pub fn law_out(&self, k: usize) -> LawOut {
        LawOut {
            fn_el: self.fn_el[k],
            fn_tot: self.fn_tot[k],
            sq: self.sq[k],
            ft: [0.0; 3],
            disp: get(&self.disp, k),
        }
    }
    /// Lane `k`'s overlap δ / min(R_i, R_j), normal and ω_i − ω_j (for the overlap check
    /// and `epsd`).
    #[inline(always)]
    pub fn overlap(&self, k: usize) -> f64 {
        self.overlap[k]
    }
    #[inline(always)]
    pub fn normal(&self, k: usize) -> D::V {
        D::from_comps(get(&self.n, k))
    }
    #[inline(always)]
    pub fn w_rel(&self, k: usize) -> D::A {
        D::ang_from_comps(get(&self.w_rel, k))
    }
}
