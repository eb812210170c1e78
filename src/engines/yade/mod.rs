//! The YADE 2023.02a bridge: a [`Scene`] becomes a Python script ([`script`]) with heapseg's
//! own feed schedule; [`run`] runs the real `yade -n -x` on it and reads the script's
//! full-precision frames ([`output`]) into the same [`crate::frame::Frame`] and metrics as
//! the other engines. See `docs/yade-mapping.md` for the mapping and the known differences.

pub mod doc;
pub mod output;
pub mod run;
pub mod script;

pub use output::{parse_frame, read_yade_frame};
pub use run::{WORK_DIR, bound_addresses, command, run_with, yade_program};
pub use script::{SCRIPT_FILE, Script, ScriptOptions, generate};

use crate::engines::{RunOptions, RunResult};
use crate::error::Result;
use crate::frame::Frame;
use crate::scene::Scene;

/// Run `scene` on YADE (`opts.threads` → `-j N`); the script and all YADE files go to
/// `opts.out/yade/`. `opts.vtk` adds heapseg's VTK files (from the parsed frames).
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<RunResult> {
    run::run_with(scene, opts, &ScriptOptions::default())
}

/// True when the YADE binary can be found.
pub fn available() -> bool {
    crate::engines::external::which(&yade_program()).is_some()
}

/// Read a frame file the generated script wrote (`post/final.txt`, `post/frame_*.txt`).
pub fn read_frame(path: impl AsRef<std::path::Path>) -> Result<Frame> {
    output::read_frame(path)
}
