//! Contact laws, in LIGGGHTS-like slots: normal ([`normal`], Hertz + EDEM dashpot),
//! tangential ([`tangential`], Mindlin + Coulomb), rolling ([`rolling`], three models),
//! and the typed per-contact state ([`history`]).
//!
//! Contact *parameters* ([`ContactParams`], one per pair of species and per (species,
//! wall)) are kept apart from per-contact *state* ([`history::ContactState`]).
//!
//! # Kinematics (both sphere–sphere and sphere–wall)
//! n is the unit normal from j to i, δ the overlap (Eq. 16), L_i, L_j the distances of
//! the centres from the contact point: L = R − δ/2 between spheres (the middle of the
//! overlap), L_i = R_i − δ (the wall surface) at a wall. The contact-point velocity of i
//! relative to j (Eq. 25, written for n from j to i) is
//!
//!   V = v_i − v_j − (L_i ω_i + L_j ω_j) × n,
//!
//! V_n = (V·n) n (Eq. 24) and V_t = V − V_n (Eq. 32). The force on i is F_n n + F_t and
//! −(F_n n + F_t) on j (Eq. 37); the torques (Eq. 38) are −L_i n × F_t on i and
//! −L_j n × F_t on j, plus rolling resistance.

pub mod batch;
pub mod history;
pub mod normal;
pub mod rolling;
pub mod tangential;

use crate::math::{Dim, Vector};
use crate::model::{MaterialPair, PairParams};
use crate::scene::{RollingArm, RollingLoad, RollingModel, RollingOmega, RollingStiffness};
use batch::{Coef, LawIn, LawOut};
use history::ContactState;
use normal::NormalLaw;
use tangential::TangentialLaw;

/// The coefficients of the rolling resistance [`torques`] reads (copies of
/// [`ContactParams`] fields, so that a batch can gather them per lane).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RollCoef {
    pub mu_r: f64,
    pub r_star: f64,
    pub i_star: f64,
    /// [`ContactParams::cdt_arm_rstar`].
    pub arm_rstar: bool,
    /// [`ContactParams::rolling_load_elastic`].
    pub load_elastic: bool,
}

/// Everything a contact law needs that depends only on the two bodies' species/materials.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactParams {
    /// R* (Eq. 18: R_i R_j / (R_i + R_j); R_i at a wall).
    pub r_star: f64,
    /// m* (Eq. 21; m_i at a wall).
    pub m_star: f64,
    /// Reduced moment of inertia (I_i at a wall), for the `cdt-relative` limiter.
    pub i_star: f64,
    /// E* (Eq. 19).
    pub e_star: f64,
    /// G* (Mindlin).
    pub g_star: f64,
    pub normal: NormalLaw,
    /// `None` when μ = 0: no tangential force and no history.
    pub tangential: Option<TangentialLaw>,
    /// 8 G* √R* (k_t = kt_sqrt √δ; `epsd` uses k_r = k_t R*²).
    pub kt_sqrt: f64,
    /// The law that runs (none when μr = 0): the pair's model, except that
    /// `rolling_omega` picks the ω family — own ω runs the per-particle `cdt` law, relative
    /// ω the per-contact `cdt-relative` law — whatever the model's name
    /// ([`crate::scene::CdtSwitches`]).
    pub rolling: RollingModel,
    /// CDT switches: the arm is R* (else L_i, L_j); the model's own choice unless the
    /// pair sets it.
    pub cdt_arm_rstar: bool,
    /// The CDT torque and the `epsd` cap take the elastic part of F_n (else the total):
    /// `rolling_load`, else the model's own choice (`epsd`: total).
    pub rolling_load_elastic: bool,
    /// √δ of the `epsd` spring's stiffness when it is fixed (`rolling_stiffness =
    /// "reference"`: √δ_ref of the pair); `None`: the contact's current √δ.
    pub epsd_sq_ref: Option<f64>,
    pub mu_r: f64,
    /// Input restitution and the β the dashpots use.
    pub restitution: f64,
    pub beta: f64,
    /// The coefficients [`batch::law`] takes (k_t, g_t, μ zero without tangential force).
    pub coef: Coef,
    /// The coefficients [`torques`] takes.
    pub roll: RollCoef,
}

impl ContactParams {
    /// The native contact laws of one entry of the pair table (`p`, the bodies' R*, m*,
    /// I*) and its material pair (`m`, E*, G*, μ, μr, e, β).
    pub fn from_pair(p: &PairParams, m: &MaterialPair) -> Self {
        let tangential = (m.friction > 0.0)
            .then(|| TangentialLaw::new(m.g_star, p.r_star, p.m_star, m.beta, m.friction));
        let normal = NormalLaw::new(m.e_star, p.r_star, p.m_star, m.beta);
        let coef = Coef {
            kn: normal.kn,
            gn: normal.gn,
            kt: tangential.map_or(0.0, |t| t.kt),
            gt: tangential.map_or(0.0, |t| t.gt),
            mu: tangential.map_or(0.0, |t| t.mu),
        };
        let cdt_arm_rstar = m.cdt.is_some_and(|c| c.arm == RollingArm::RStar);
        let rolling_load_elastic = m.cdt.is_some_and(|c| c.load == RollingLoad::Elastic)
            || m.epsd_load == Some(RollingLoad::Elastic);
        Self {
            r_star: p.r_star,
            m_star: p.m_star,
            i_star: p.i_star,
            e_star: m.e_star,
            g_star: m.g_star,
            normal,
            tangential,
            kt_sqrt: 8.0 * m.g_star * p.r_star.sqrt(),
            rolling: match (m.rolling, m.cdt.map(|c| c.omega)) {
                (RollingModel::Cdt, Some(RollingOmega::Relative)) => RollingModel::CdtRelative,
                (RollingModel::CdtRelative, Some(RollingOmega::Own)) => RollingModel::Cdt,
                (r, _) => r,
            },
            cdt_arm_rstar,
            rolling_load_elastic,
            epsd_sq_ref: (m.epsd_stiffness == Some(RollingStiffness::Reference))
                .then(|| p.delta_ref.sqrt()),
            mu_r: m.mu_r,
            restitution: m.restitution,
            beta: m.beta,
            coef,
            roll: RollCoef {
                mu_r: m.mu_r,
                r_star: p.r_star,
                i_star: p.i_star,
                arm_rstar: cdt_arm_rstar,
                load_elastic: rolling_load_elastic,
            },
        }
    }
}

/// Kinematics of one contact at the end of a step.
#[derive(Debug, Clone, Copy)]
pub struct ContactKin<D: Dim> {
    /// Unit normal from j to i.
    pub n: D::V,
    /// Overlap δ > 0.
    pub delta: f64,
    pub li: f64,
    pub lj: f64,
    /// Contact-point relative velocity at the half step (drives the history).
    pub v_mid: D::V,
    /// The same with the predicted end-of-step velocities (drives the dashpots).
    pub v_pred: D::V,
    /// ω_i − ω_j at the half step (`epsd` and `cdt-relative` only; zero otherwise).
    pub w_rel_mid: D::A,
    /// The share of the `cdt-relative` cap I* |ω_r| / Δt this contact may use:
    /// 1 / max(n_i, n_j, 1) with n the particles' contact counts ([`rolling`], "The CDT
    /// limiter"); 1 for the other models.
    pub roll_share: f64,
}

/// Force and torques of one contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactOut<D: Dim> {
    /// Force on i (−f on j).
    pub f: D::V,
    /// Torque on i, on j.
    pub ti: D::A,
    pub tj: D::A,
    /// `cdt` and `cdt-explicit` magnitudes μr |F_n| L for i and j (direction applied per
    /// particle).
    pub cdt_i: f64,
    pub cdt_j: f64,
}

impl<D: Dim> Default for ContactOut<D> {
    fn default() -> Self {
        Self {
            f: D::V::zero(),
            ti: D::A::zero(),
            tj: D::A::zero(),
            cdt_i: 0.0,
            cdt_j: 0.0,
        }
    }
}

/// Evaluate one contact: Hertz normal, Mindlin tangential with Coulomb, rolling. `roll`
/// is the contact's `epsd` spring torque (any scratch value for the other models).
#[inline(always)]
pub fn evaluate<D: Dim>(
    p: &ContactParams,
    k: &ContactKin<D>,
    state: &mut ContactState<D>,
    roll: &mut D::A,
    dt: f64,
) -> ContactOut<D> {
    let new_contact = !state.touching;
    state.touching = true;
    let o = batch::law(&p.coef, &law_in(k, &state.disp, new_contact), D::DIM, dt);
    if p.tangential.is_some() {
        state.disp = D::from_comps(o.disp);
    }
    finish(p, k, &o, new_contact, roll, dt)
}

/// The input of [`batch::law`] for contact `k` with stored displacement `disp`.
#[inline(always)]
pub fn law_in<D: Dim>(k: &ContactKin<D>, disp: &D::V, fresh: bool) -> LawIn {
    LawIn {
        n: D::to_comps(&k.n),
        v_mid: D::to_comps(&k.v_mid),
        v_pred: D::to_comps(&k.v_pred),
        disp: D::to_comps(disp),
        delta: k.delta,
        fresh,
    }
}

/// The force and torques of contact `k` from its normal and tangential law output `o`:
/// the tangential torques (Eq. 38) and the rolling resistance. `roll` is the contact's
/// `epsd` spring torque (any scratch value for the other models).
#[inline(always)]
pub fn finish<D: Dim>(
    p: &ContactParams,
    k: &ContactKin<D>,
    o: &LawOut,
    new_contact: bool,
    roll: &mut D::A,
    dt: f64,
) -> ContactOut<D> {
    let mut out = torques(p.rolling, &p.roll, k, o, dt);
    if p.rolling == RollingModel::Epsd {
        add_epsd(p, k.n, k.w_rel_mid, o, new_contact, roll, dt, &mut out);
    }
    out
}

/// The `epsd` rolling spring torque of a contact (normal `n`, half-step relative angular
/// velocity `w_rel`), added to `out`; `roll` is the contact's stored spring torque.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn add_epsd<D: Dim>(
    p: &ContactParams,
    n: D::V,
    w_rel: D::A,
    o: &LawOut,
    new_contact: bool,
    roll: &mut D::A,
    dt: f64,
    out: &mut ContactOut<D>,
) {
    let load = if p.rolling_load_elastic {
        o.fn_el
    } else {
        o.fn_tot
    };
    let m = rolling::epsd_torque::<D>(
        roll,
        new_contact,
        p.mu_r,
        load,
        p.r_star,
        p.kt_sqrt,
        p.epsd_sq_ref.unwrap_or(o.sq),
        w_rel,
        n,
        dt,
    );
    out.ti += m;
    out.tj -= m;
}

/// [`finish`] without the `epsd` spring (a model with per-contact state, added by
/// [`add_epsd`]), for a pair of rolling model `model` and coefficients `c`: no state, and
/// every branch a select on the pair's flags, so that the batched pair loop runs it on
/// SIMD lanes.
///
/// The tangential force is added whether or not the pair has friction: with μ = 0,
/// [`batch::law`] returns F_t = −0 and its torques are ±0, which leave every sum as it
/// was (x + (−0) = x, and +0 + (−0) = +0).
#[inline(always)]
pub fn torques<D: Dim>(
    model: RollingModel,
    c: &RollCoef,
    k: &ContactKin<D>,
    o: &LawOut,
    dt: f64,
) -> ContactOut<D> {
    let (fn_el, fn_tot) = (o.fn_el, o.fn_tot);
    let ft = D::from_comps(o.ft);
    // −L n × F_t (Eq. 38), n × F_t once for both bodies
    let nxf = D::cross_vv(k.n, ft);
    let mut out = ContactOut::<D> {
        f: k.n * fn_tot + ft,
        ti: nxf * (-k.li),
        tj: nxf * (-k.lj),
        cdt_i: 0.0,
        cdt_j: 0.0,
    };
    // the normal load of the rolling torque or cap: a select on the pair's flag
    let load = if c.load_elastic { fn_el } else { fn_tot };
    match model {
        RollingModel::None | RollingModel::Epsd => {}
        RollingModel::Cdt | RollingModel::CdtExplicit => {
            // The switches are selects on the pair's flags (no extra work per contact).
            let (ai, aj) = if c.arm_rstar {
                (c.r_star, c.r_star)
            } else {
                (k.li, k.lj)
            };
            out.cdt_i = c.mu_r * load * ai;
            out.cdt_j = c.mu_r * load * aj;
        }
        RollingModel::CdtRelative => {
            let arm = if c.arm_rstar { c.r_star } else { k.li };
            let tau = rolling::cdt_relative_torque::<D>(
                c.mu_r,
                load,
                arm,
                k.w_rel_mid,
                k.n,
                c.i_star * k.roll_share,
                dt,
            );
            out.ti += tau;
            // arm L_j on j: the same torque scaled by L_j / L_i (0 at a wall)
            out.tj -= if c.arm_rstar {
                tau
            } else {
                tau * (k.lj / k.li)
            };
        }
    }
    out
}
