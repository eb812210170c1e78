//! Typed per-contact state (the LIGGGHTS-style string-keyed history, made a struct).

use crate::math::{Dim, Vector};

/// What a contact remembers between steps. Pairs keep one per neighbour-list entry (carried
/// over by particle ids when the list is rebuilt); wall contacts one per (particle, wall).
///
/// The `epsd` rolling spring torque is not here: only a scene with an `epsd` pair keeps
/// one, in a list beside the slots ([`crate::dem::neighbor::PairList::roll`]), so that the
/// other scenes do not carry 24 bytes per neighbour they never use (32 instead of 64
/// bytes per slot in 3D).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactState<D: Dim> {
    /// In contact at the end of the previous step (so Eq. 30 applies when false).
    pub touching: bool,
    /// Tangential spring displacement δ_t (Eqs. 28–31), oriented as the force on the first
    /// body. Stays zero when μ = 0.
    pub disp: D::V,
}

impl<D: Dim> Default for ContactState<D> {
    fn default() -> Self {
        Self {
            touching: false,
            disp: D::V::zero(),
        }
    }
}

impl<D: Dim> ContactState<D> {
    /// The same contact seen from the other body (all vectors flip).
    pub fn flipped(self) -> Self {
        Self {
            touching: self.touching,
            disp: -self.disp,
        }
    }
    /// Forget the contact (on separation).
    #[inline]
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}
