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
use crate::model::Model;
use crate::scene::Scene;

/// Run `scene` on LIGGGHTS (`opts.ranks` > 1: through `mpirun`); the deck and all
/// LIGGGHTS files go to `opts.out/liggghts/`.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<RunResult> {
    run::run(scene, &Model::new(scene)?, opts)
}

/// [`run`] with the scene's [`Model`] already derived (by the engine seam).
pub fn run_with_model(scene: &Scene, model: &Model, opts: &RunOptions) -> Result<RunResult> {
    run::run(scene, model, opts)
}

/// True when the LIGGGHTS binary can be found.
pub fn available() -> bool {
    crate::engines::external::which(&liggghts_program()).is_some()
}

/// The installed LIGGGHTS' version from its banner (`liggghts -h`), e.g.
/// `LIGGGHTS-PUBLIC 3.8.0`.
pub fn installed_version() -> Option<String> {
    let out = crate::engines::external::probe_output(
        &liggghts_program(),
        &["-h"],
        std::time::Duration::from_secs(20),
    )?;
    run::parse_version(&out)
}

/// The last snapshot of a LIGGGHTS `dump custom` file as a Frame of `scene`.
pub fn read_last_frame(path: &std::path::Path, scene: &Scene) -> Result<crate::frame::Frame> {
    let frames = dump::read_dump(path)?;
    let last = frames.last().ok_or_else(|| crate::error::Error::Parse {
        file: path.display().to_string(),
        line: 1,
        message: "no snapshot in the dump".into(),
    })?;
    let dt = scene.time_step().unwrap_or(0.0);
    last.to_frame(dt, scene.species.len(), &path.display().to_string())
}

/// Write the deck of `scene` (laid out for `ranks` MPI ranks) and its meshes to `dir`.
pub fn export(
    scene: &Scene,
    dir: &std::path::Path,
    ranks: usize,
) -> Result<crate::engines::Export> {
    export_with_model(scene, &Model::new(scene)?, dir, ranks)
}

/// [`export`] with the scene's [`Model`] already derived (by the engine seam).
pub fn export_with_model(
    scene: &Scene,
    model: &Model,
    dir: &std::path::Path,
    ranks: usize,
) -> Result<crate::engines::Export> {
    let deck = deck::generate_with(scene, model, &DeckOptions { ranks })?;
    deck.write_to(dir)?;
    Ok(crate::engines::Export {
        main_file: deck::DECK_FILE.to_string(),
        extra_files: deck.files.len(),
        warnings: deck.warnings,
        run_command: format!("liggghts -in {}", deck::DECK_FILE),
    })
}

/// Known model differences of LIGGGHTS against the native model, for `scene`.
pub fn model_notes(scene: &Scene) -> Vec<String> {
    let own_cdt = scene
        .pairs
        .iter()
        .any(|p| p.effective_rolling() == crate::scene::RollingModel::Cdt);
    if own_cdt {
        vec![
            "LIGGGHTS has no own-ω CDT (Eq. 35); its cdt uses relative ω and the elastic Fn".into(),
        ]
    } else {
        Vec::new()
    }
}
