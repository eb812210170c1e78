//! Typed per-contact state (the LIGGGHTS-style string-keyed history, made a struct).

use crate::math::{Dim, Vector};

/// What a contact remembers between steps. Pairs keep one per neighbour-list entry (carried
/// over by particle ids when the list is rebuilt); wall contacts one per (particle, wall).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactState<D: Dim> {
    /// In contact at the end of the previous step (so Eq. 30 applies when false).
    pub touching: bool,
    /// Tangential spring displacement δ_t (Eqs. 28–31), oriented as the force on the first
    /// body. Stays zero when μ = 0.
    pub disp: D::V,
    /// `epsd` rolling spring torque on the first body. Stays zero for the other models.
    pub roll: D::A,
}

impl<D: Dim> Default for ContactState<D> {
    fn default() -> Self {
        Self {
            touching: false,
            disp: D::V::zero(),
            roll: D::A::zero(),
        }
    }
}

impl<D: Dim> ContactState<D> {
    /// The same contact seen from the other body (all vectors flip).
    pub fn flipped(self) -> Self {
        Self {
            touching: self.touching,
            disp: -self.disp,
            roll: -self.roll,
        }
    }
    /// Forget the contact (on separation).
    #[inline]
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}
