//! The model layer: everything every engine must agree on, derived once from a
//! validated [`Scene`] — the pair table ([`pairs`], with the shared Hertz–dashpot
//! formulas of [`hertz`]), the run plan and its critical-step checks ([`plan`]), the feed
//! schedule ([`feed`], Eqs. 90–93) and the wall meshes ([`mesh`]).
//!
//! The native DEM, the LIGGGHTS and YADE generators, the VTK output and `scene check`
//! all read a [`Model`]; none derives its own. A scene that one engine would refuse
//! (a time step above the critical one, a missing material pair) is refused by
//! [`Model::new`], so it is refused everywhere with the same message.

pub mod feed;
pub mod hertz;
pub mod mesh;
pub mod pairs;
pub mod plan;

use crate::error::Result;
use crate::scene::Scene;
pub use pairs::{MaterialPair, PairParams, PairTable};
pub use plan::{CriticalSteps, RunPlan};

/// A scene's physics, derived once.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    pub pairs: PairTable,
    pub plan: RunPlan,
}

impl Model {
    /// Derive the pair table and the run plan; refuses what no engine may run.
    pub fn new(scene: &Scene) -> Result<Self> {
        let pairs = PairTable::new(scene)?;
        let plan = RunPlan::new(scene, &pairs)?;
        Ok(Self { pairs, plan })
    }
}
