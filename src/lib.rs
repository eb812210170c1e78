//! heapseg: a validation harness for granular heap segregation.
//!
//! One data model (the [`scene::Scene`] in, the [`frame::Frame`] out) shared by the
//! native DEM, the bridges to LIGGGHTS and YADE, the screening layer model and the
//! analysis. See `README.md` for a tour.

pub mod analysis;
pub mod atomic;
pub mod cli;
pub mod dem;
pub mod engines;
pub mod error;
pub mod frame;
pub mod math;
pub mod model;
pub mod output;
pub mod scene;
pub mod slm;
pub mod studies;
pub mod verify;
