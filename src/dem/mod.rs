//! The native DEM engine: Hertz–Mindlin contacts with EDEM damping, three rolling
//! resistance models, walls, a seeded binary feed with a rising tank — in 3D and planar
//! from one generic implementation ([`crate::math::Dim`]), parallel on a pinned team of
//! threads ([`team`]; as many as the rayon pool it runs in) and bit-identical for any
//! thread count.
//!
//! Physics (report Section 2.1): [`contact`] (Eqs. 13–38, with the decisions on the
//! garbled Eq. 31 and the CDT limiter documented in its submodules), [`walls`],
//! [`integrate`] (the scheme), [`sim`] (the step pipeline and the instability checks),
//! [`neighbor`] (Verlet list, determinism). What every engine shares — the pair table
//! (Eq. 18, the restitution modes), the time step and its critical limits, the feed
//! schedule (Eqs. 91–93, Table 1) — comes from [`crate::model`]; this module never
//! imports the engines above it.
//!
//! [`crate::engines::native`] runs a [`Sim`] and writes its outputs.

pub mod checkpoint;
pub mod contact;
pub mod integrate;
pub mod neighbor;
pub mod particles;
pub mod sim;
pub mod team;
pub mod walls;

pub use sim::Sim;
