//! `heapseg export ENGINE SCENE --out DIR`: write the input of an external code for a
//! scene without running it (LIGGGHTS: the deck `in.heapseg` and its STL meshes; YADE:
//! the script and its feed schedule).

use crate::engines::Engine;
use crate::error::{Error, Result};
use crate::scene;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// Which code's input to write (liggghts or yade).
    #[arg(value_enum)]
    pub engine: Engine,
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
    let e = args.engine.export(&scene, &args.out, args.np)?;
    for w in &e.warnings {
        eprintln!("warning: {w}");
    }
    println!(
        "{}: wrote {} and {} other file(s) to {}; run with `cd {} && {}`",
        scene.name,
        e.main_file,
        e.extra_files,
        args.out.display(),
        args.out.display(),
        e.run_command
    );
    Ok(())
}
