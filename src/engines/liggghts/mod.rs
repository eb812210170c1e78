//! The LIGGGHTS 3.8 bridge: a [`Scene`] becomes an input deck ([`deck`]) with STL meshes
//! ([`mesh`]); [`run`] runs the real `liggghts` on it and reads its `dump custom` output
//! ([`dump`]) into the same [`crate::frame::Frame`] and metrics as the native engine.
//! See `docs/liggghts-mapping.md` for the key-by-key mapping and the model differences.

pub mod deck;
pub mod docs;
pub mod dump;
pub mod mesh;
pub mod restitution;
mod run;

pub use deck::{Deck, DeckOptions, generate};
pub use run::{ThermoRow, WORK_DIR, command, liggghts_program, parse_thermo_row, parse_version};

use crate::engines::{RunOptions, RunResult};
use crate::error::Result;
use crate::scene::Scene;

/// Run `scene` on LIGGGHTS (`opts.ranks` > 1: through `mpirun`); the deck and all
/// LIGGGHTS files go to `opts.out/liggghts/`.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<RunResult> {
    run::run(scene, opts)
}

/// True when the LIGGGHTS binary can be found.
pub fn available() -> bool {
    crate::engines::external::which(&liggghts_program()).is_some()
}
