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

pub mod history;
pub mod normal;
pub mod rolling;
pub mod tangential;

use crate::math::{Dim, Vector};
use crate::model::{MaterialPair, PairParams};
use crate::scene::{RollingArm, RollingLoad, RollingModel, RollingOmega};
use history::ContactState;
use normal::NormalLaw;
use tangential::TangentialLaw;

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
    pub mu_r: f64,
    /// Input restitution and the β the dashpots use.
    pub restitution: f64,
    pub beta: f64,
}

impl ContactParams {
    /// The native contact laws of one entry of the pair table (`p`, the bodies' R*, m*,
    /// I*) and its material pair (`m`, E*, G*, μ, μr, e, β).
    pub fn from_pair(p: &PairParams, m: &MaterialPair) -> Self {
        let tangential = (m.friction > 0.0)
            .then(|| TangentialLaw::new(m.g_star, p.r_star, p.m_star, m.beta, m.friction));
        Self {
            r_star: p.r_star,
            m_star: p.m_star,
            i_star: p.i_star,
            e_star: m.e_star,
            g_star: m.g_star,
            normal: NormalLaw::new(m.e_star, p.r_star, p.m_star, m.beta),
            tangential,
            kt_sqrt: 8.0 * m.g_star * p.r_star.sqrt(),
            rolling: match (m.rolling, m.cdt.map(|c| c.omega)) {
                (RollingModel::Cdt, Some(RollingOmega::Relative)) => RollingModel::CdtRelative,
                (RollingModel::CdtRelative, Some(RollingOmega::Own)) => RollingModel::Cdt,
                (r, _) => r,
            },
            cdt_arm_rstar: m.cdt.is_some_and(|c| c.arm == RollingArm::RStar),
            rolling_load_elastic: m.cdt.is_some_and(|c| c.load == RollingLoad::Elastic)
                || m.epsd_load == Some(RollingLoad::Elastic),
            mu_r: m.mu_r,
            restitution: m.restitution,
            beta: m.beta,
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
    let sq = k.delta.sqrt();
    let qd = sq.sqrt();
    let vn_pred = k.v_pred.dot(&k.n);
    let (fn_el, fn_tot) = p.normal.force(k.delta, sq, qd, vn_pred);
    let mut out = ContactOut::<D> {
        f: k.n * fn_tot,
        ..Default::default()
    };
    if let Some(t) = &p.tangential {
        let ft = t.force::<D>(
            &mut state.disp,
            new_contact,
            k.n,
            k.delta,
            sq,
            qd,
            k.v_mid,
            k.v_pred,
            vn_pred,
            fn_tot,
            dt,
        );
        out.f += ft;
        // −L n × F_t (Eq. 38), n × F_t once for both bodies
        let nxf = D::cross_vv(k.n, ft);
        out.ti = nxf * (-k.li);
        out.tj = nxf * (-k.lj);
    }
    // the normal load of the rolling torque or cap: a select on the pair's flag
    let load = if p.rolling_load_elastic {
        fn_el
    } else {
        fn_tot
    };
    match p.rolling {
        RollingModel::None => {}
        RollingModel::Cdt | RollingModel::CdtExplicit => {
            // The switches are selects on the pair's flags (no extra work per contact).
            let (ai, aj) = if p.cdt_arm_rstar {
                (p.r_star, p.r_star)
            } else {
                (k.li, k.lj)
            };
            out.cdt_i = p.mu_r * load * ai;
            out.cdt_j = p.mu_r * load * aj;
        }
        RollingModel::CdtRelative => {
            let arm = if p.cdt_arm_rstar { p.r_star } else { k.li };
            let tau = rolling::cdt_relative_torque::<D>(
                p.mu_r,
                load,
                arm,
                k.w_rel_mid,
                k.n,
                p.i_star,
                dt,
            );
            out.ti += tau;
            if p.cdt_arm_rstar {
                out.tj -= tau;
            } else {
                // arm L_j on j: the same torque scaled by L_j / L_i (0 at a wall)
                out.tj -= tau * (k.lj / k.li);
            }
        }
        RollingModel::Epsd => {
            let m = rolling::epsd_torque::<D>(
                roll,
                new_contact,
                p.mu_r,
                load,
                p.r_star,
                p.kt_sqrt,
                sq,
                k.w_rel_mid,
                k.n,
                dt,
            );
            out.ti += m;
            out.tj -= m;
        }
    }
    out
}
