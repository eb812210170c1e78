//! `heapseg analyze FRAME --scene SCENE [--format F] [--frame N|last] [--columns MAP]`:
//! the heap analysis (angle of repose, sampling boxes, segregation index) of one frame
//! from any code, by the same code. The format is detected from the content unless
//! given (see [`crate::formats`]); it and every assumption the reader made are printed
//! and stored in `metrics.json` (`input_format`, `notes`).

use crate::analysis::{heap, report};
use crate::error::Result;
use crate::formats::{self, ColumnMap, Format, FrameSel, ReadOptions};
use crate::scene;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// A frame: a heapseg CSV frame, a run directory (its final.csv), a LIGGGHTS `dump
    /// custom` or `custom/vtk` file, a YADE `export.text`/`textExt` file or `VTKRecorder`
    /// `.vtu`, any VTK particle file, or a table read with `--columns`.
    pub frame: PathBuf,
    /// The scene the frame came from (file or built-in name): heap line, boxes, species.
    #[arg(long)]
    pub scene: String,
    /// Override scene keys (e.g. the heap line), `KEY=VALUE`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Input format (default: detected from the content). `native` is an alias of
    /// `heapseg`.
    #[arg(long, value_enum)]
    pub format: Option<Format>,
    /// Which snapshot of a file holding several (LIGGGHTS dumps): `last` or an index,
    /// 0 = the first.
    #[arg(long = "frame", value_name = "N|last", default_value = "last")]
    pub frame_index: FrameSel,
    /// For a generic table (implies `--format csv`): which column is which, by 0-based
    /// index or header name, e.g. `x=0,y=1,z=2,r=3` or `x=X,y=Y,z=Z,d=diam,id=ID`.
    /// Quantities: x y z, r or d, and optionally id, species (0-based), type (1-based),
    /// vx vy vz.
    #[arg(long)]
    pub columns: Option<String>,
    /// Output directory (default: `analysis/` beside the frame).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: AnalyzeArgs) -> Result<()> {
    let ov = scene::parse_overrides(&args.set)?;
    let scene = scene::load_any(&args.scene, &ov)?;
    let columns = args.columns.as_deref().map(ColumnMap::parse).transpose()?;
    let loaded = formats::read(
        &args.frame,
        &scene,
        &ReadOptions {
            format: args.format,
            frame: args.frame_index,
            columns,
        },
    )?;
    println!(
        "{}: read as {} [{}]: {} particles",
        loaded.path.display(),
        loaded.format.name(),
        loaded.detail,
        loaded.frame.len()
    );
    for n in &loaded.notes {
        println!("note: {n}");
    }
    let frame = loaded.frame;
    let mut m = heap::analyze(&frame, &scene)?;
    m.input_format = Some(format!("{} [{}]", loaded.format.name(), loaded.detail));
    m.notes = loaded.notes;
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
        &format!(
            "{} ({}), t = {:.3} s",
            scene.name,
            m.input_format.as_deref().unwrap_or(""),
            frame.time
        ),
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
    let bulk = m
        .packing_fraction
        .map(|v| format!("{v:.3}"))
        .unwrap_or_else(|| "— (heap too small for the bulk region)".into());
    println!(
        "packing fraction {bulk} (bulk), {:.3} (surface boxes); wrote {}",
        m.surface_packing_fraction,
        out.display()
    );
    Ok(())
}
