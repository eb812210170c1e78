//! `heapseg export ENGINE SCENE --out DIR`: write the input of an external code for a
//! scene without running it (LIGGGHTS: the deck `in.heapseg` and its STL meshes).

use crate::error::{Error, Result};
use crate::scene;
use std::path::PathBuf;

/// Engines `heapseg export` can write input for.
pub const EXPORT_ENGINES: &[&str] = &["liggghts", "yade"];

#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// Which code's input to write.
    #[arg(value_parser = clap::builder::PossibleValuesParser::new(EXPORT_ENGINES))]
    pub engine: String,
    /// Scene file or built-in scene name.
    pub scene: String,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Override scene keys, e.g. `--set run.seed=7`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// MPI ranks the deck is laid out for (its `processors` line).
    #[arg(long, default_value_t = 1)]
    pub np: usize,
}

pub fn run(args: ExportArgs) -> Result<()> {
    if args.np == 0 {
        return Err(Error::Input("--np must be at least 1".into()));
    }
    let ov = scene::parse_overrides(&args.set)?;
    let scene = scene::load_any(&args.scene, &ov)?;
    match args.engine.as_str() {
        "liggghts" => {
            let deck = crate::engines::liggghts::generate(
                &scene,
                &crate::engines::liggghts::DeckOptions { ranks: args.np },
            )?;
            deck.write_to(&args.out)?;
            for w in &deck.warnings {
                eprintln!("warning: {w}");
            }
            println!(
                "{}: wrote {} and {} mesh file(s) to {}; run with `cd {} && liggghts -in {}`",
                scene.name,
                crate::engines::liggghts::deck::DECK_FILE,
                deck.files.len(),
                args.out.display(),
                args.out.display(),
                crate::engines::liggghts::deck::DECK_FILE
            );
            Ok(())
        }
        "yade" => {
            let script = crate::engines::yade::generate(
                &scene,
                &crate::engines::yade::ScriptOptions::default(),
            )?;
            script.write_to(&args.out)?;
            for w in &script.warnings {
                eprintln!("warning: {w}");
            }
            println!(
                "{}: wrote {} and {} file(s) to {}; run with `cd {} && yade -n -x {}`",
                scene.name,
                crate::engines::yade::SCRIPT_FILE,
                script.files.len(),
                args.out.display(),
                args.out.display(),
                crate::engines::yade::SCRIPT_FILE
            );
            Ok(())
        }
        other => Err(Error::Input(format!(
            "export {other}: not available (valid: {})",
            EXPORT_ENGINES.join(", ")
        ))),
    }
}
