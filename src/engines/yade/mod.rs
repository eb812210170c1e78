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
use crate::model::Model;
use crate::scene::Scene;

/// Run `scene` on YADE (`opts.threads` → `-j N`); the script and all YADE files go to
/// `opts.out/yade/`. `opts.vtk` adds heapseg's VTK files (from the parsed frames).
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<RunResult> {
    run::run_with(scene, opts, &ScriptOptions::default())
}

/// [`run`] with the scene's [`Model`] already derived (by the engine seam).
pub fn run_with_model(scene: &Scene, model: &Model, opts: &RunOptions) -> Result<RunResult> {
    run::run_model(scene, model, opts, &ScriptOptions::default())
}

/// True when the YADE binary can be found.
pub fn available() -> bool {
    crate::engines::external::which(&yade_program()).is_some()
}

/// The installed YADE's version (`yade --version` prints `Yade version: 2023.02a`), as
/// the generated script reports it (`yade.config.version`).
pub fn installed_version() -> Option<String> {
    let out = crate::engines::external::probe_output(
        &run::yade_program(),
        &["--version"],
        std::time::Duration::from_secs(30),
    )?;
    out.lines().find_map(|l| {
        let v = l.trim().strip_prefix("Yade version:")?.trim();
        (!v.is_empty()).then(|| v.to_string())
    })
}

/// Read a frame file the generated script wrote (`post/final.txt`, `post/frame_*.txt`).
pub fn read_frame(path: impl AsRef<std::path::Path>) -> Result<Frame> {
    output::read_frame(path)
}

/// Write the script of `scene` and its side files (feed schedule) to `dir`.
pub fn export(scene: &Scene, dir: &std::path::Path) -> Result<crate::engines::Export> {
    export_with_model(scene, &Model::new(scene)?, dir)
}

/// [`export`] with the scene's [`Model`] already derived (by the engine seam).
pub fn export_with_model(
    scene: &Scene,
    model: &Model,
    dir: &std::path::Path,
) -> Result<crate::engines::Export> {
    let script = script::generate_with(scene, model, &ScriptOptions::default())?;
    script.write_to(dir)?;
    Ok(crate::engines::Export {
        main_file: SCRIPT_FILE.to_string(),
        extra_files: script.files.len(),
        warnings: script.warnings,
        run_command: format!("yade -n -x {SCRIPT_FILE}"),
    })
}

/// Known model differences of YADE against the native model, for `scene`.
pub fn model_notes(scene: &Scene) -> Vec<String> {
    let mut notes = Vec::new();
    if scene.materials_in_use().len() > 1 {
        notes.push(
            "YADE averages G and ν arithmetically for unlike materials (particle–wall)".into(),
        );
    }
    notes.push("YADE takes the shear damping equal to the normal damping".into());
    if scene.pairs.iter().any(|p| p.effective_rolling().is_cdt()) {
        notes.push("YADE has no CDT rolling model".into());
    }
    if scene
        .pairs
        .iter()
        .any(|p| p.epsd_stiffness() == Some(crate::scene::RollingStiffness::Overlap))
    {
        notes.push(
            "YADE's rolling stiffness is fixed per contact at the overlap under the lighter body's weight (heapseg's epsd grows with the overlap; rolling_stiffness = \"reference\" runs YADE's)"
                .into(),
        );
    }
    notes
}
