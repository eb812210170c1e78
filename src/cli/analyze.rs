//! `heapseg analyze FRAME --scene SCENE [--format native|liggghts|yade]`: the heap
//! analysis (angle of repose, sampling boxes, segregation index) of one frame from any
//! engine, by the same code.

use crate::analysis::{heap, report};
use crate::engines::Engine;
use crate::error::Result;
use crate::scene;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// A frame: a heapseg CSV frame, a run directory (its final.csv), a LIGGGHTS dump
    /// or a YADE export.
    pub frame: PathBuf,
    /// The scene the frame came from (file or built-in name): heap line, boxes, species.
    #[arg(long)]
    pub scene: String,
    /// Override scene keys (e.g. the heap line), `KEY=VALUE`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Input format.
    #[arg(long, value_enum, default_value_t = Engine::Native)]
    pub format: Engine,
    /// Output directory (default: `analysis/` beside the frame).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: AnalyzeArgs) -> Result<()> {
    let ov = scene::parse_overrides(&args.set)?;
    let scene = scene::load_any(&args.scene, &ov)?;
    let frame = args.format.read_frame(&args.frame, &scene)?;
    let m = heap::analyze(&frame, &scene)?;
    let out = args.out.unwrap_or_else(|| {
        let base = if args.frame.is_dir() {
            args.frame.clone()
        } else {
            args.frame
                .parent()
                .map(Path::to_path_buf)
                .unwrap_or_default()
        };
        base.join("analysis")
    });
    report::write_heap_outputs(
        &out,
        &format!("{} ({}), t = {:.3} s", scene.name, args.format, frame.time),
        &m,
    )?;
    println!(
        "{}: {} particles ({} in the slice); angle of repose {:.2} ± {:.2}° ({} flank{})",
        args.frame.display(),
        m.particles,
        m.particles_in_slice,
        m.angle_of_repose_deg,
        m.angle_stderr_deg,
        m.flanks.len(),
        if m.flanks.len() == 1 { "" } else { "s" }
    );
    if let Some(is) = m.segregation_index {
        let prof: Vec<String> = m
            .fine_fraction_profile
            .iter()
            .map(|v| v.map(|v| format!("{v:.3}")).unwrap_or_else(|| "—".into()))
            .collect();
        println!(
            "segregation index {is:.3}; fine fraction, heap top first: {}",
            prof.join(" ")
        );
    }
    println!(
        "packing fraction {:.3}; wrote {}",
        m.packing_fraction,
        out.display()
    );
    Ok(())
}
