//! `heapseg run SCENE --engine native|liggghts|yade --out DIR [--resume]`.
//!
//! Native runs checkpoint into DIR (see [`crate::dem::checkpoint`]); `--resume`
//! continues from DIR's checkpoint, or starts at t = 0 with a notice when there is none.
//! SIGINT/SIGTERM stop a native run with a checkpoint, and terminate an external code
//! (exit code 130); a second signal ends heapseg at once.

use crate::dem::checkpoint;
use crate::engines::{self, Engine, RunOptions};
use crate::error::{Error, Result};
use crate::scene;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scene file or built-in scene name.
    pub scene: String,
    /// Which code runs the scene.
    #[arg(long, value_enum, default_value_t = Engine::Native)]
    pub engine: Engine,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Override scene keys, e.g. `--set run.seed=7`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Threads (native: rayon; yade: -j).
    #[arg(long)]
    pub threads: Option<usize>,
    /// MPI ranks for LIGGGHTS (`mpirun -np N`).
    #[arg(long)]
    pub np: Option<usize>,
    /// Skip the VTK files.
    #[arg(long)]
    pub no_vtk: bool,
    /// After the run, draw the final heap into `DIR/heap.png` (ParaView) or `DIR/heap.svg`
    /// (see `heapseg view`).
    #[arg(long)]
    pub png: bool,
    /// Native: continue from the checkpoint in --out (same scene and overrides; any thread
    /// count). Without a checkpoint there, the run starts at t = 0.
    #[arg(long)]
    pub resume: bool,
}

/// The output directory must be a directory we can write in (or one we can create): else
/// a bad `--out` (exit 2) naming the path, before anything runs. Creates nothing (a scene
/// refused later leaves no directory behind).
fn check_out_dir(out: &Path) -> Result<()> {
    let bad = |why: String| {
        Error::Input(format!(
            "--out {}: {why}; choose a writable directory",
            out.display()
        ))
    };
    let probe = |dir: &Path| {
        tempfile::Builder::new()
            .prefix(".heapseg-write-test")
            .tempfile_in(dir)
            .map(drop)
    };
    if out.exists() {
        if !out.is_dir() {
            return Err(bad("is a file, not a directory".into()));
        }
        return probe(out).map_err(|e| bad(format!("cannot write in the output directory ({e})")));
    }
    // The nearest existing ancestor must be a writable directory.
    let mut up = out.parent();
    while let Some(p) = up {
        let p = if p.as_os_str().is_empty() {
            Path::new(".")
        } else {
            p
        };
        if p.exists() {
            if !p.is_dir() {
                return Err(bad(format!(
                    "cannot create the output directory ({} is a file)",
                    p.display()
                )));
            }
            return probe(p).map_err(|e| {
                bad(format!(
                    "cannot create the output directory in {} ({e})",
                    p.display()
                ))
            });
        }
        up = p.parent();
    }
    Ok(())
}

pub fn run(args: RunArgs) -> Result<()> {
    let ov = scene::parse_overrides(&args.set)?;
    let scene = scene::load_any(&args.scene, &ov)?;
    if args.threads == Some(0) || args.np == Some(0) {
        return Err(Error::Input("--threads and --np must be at least 1".into()));
    }
    if args.resume && args.engine != Engine::Native {
        return Err(Error::Input(format!(
            "--resume: only the native engine writes checkpoints (not {})",
            args.engine
        )));
    }
    check_out_dir(&args.out)?;
    for w in scene::cost::warnings(&scene) {
        eprintln!("warning: {w}");
    }
    let ck = checkpoint::path_in(&args.out);
    if args.resume && !ck.exists() {
        eprintln!(
            "note: --resume: no checkpoint {} yet; starting at t = 0",
            ck.display()
        );
    }
    let stop = Some(super::stop_on_signals()?);
    let opts = RunOptions {
        out: args.out.clone(),
        threads: args.threads,
        ranks: args.np,
        progress: std::io::stderr().is_terminal(),
        vtk: !args.no_vtk,
        resume: args.resume,
        stop,
        checkpoint_wall: Some(engines::DEFAULT_CHECKPOINT_WALL),
    };
    let result = args.engine.run(&scene, &opts)?;
    engines::write_outputs(&args.out, &result)?;
    engines::write_final_vtk(&opts, &result)?;
    let m = &result.metrics;
    let resumed = m
        .extra
        .get("resumed_from_time_s")
        .and_then(|t| t.as_f64())
        .map(|t| format!(" (resumed from t = {t:.6} s)"))
        .unwrap_or_default();
    println!(
        "{}: {} on {}: {} particles, {} steps, {:.4} s simulated{resumed} in {:.2} s wall ({:.3e} particle-steps/s); stop: {}; wrote {}",
        scene.name,
        m.engine,
        m.engine_version,
        m.particles,
        m.steps,
        m.sim_time_s,
        m.wall_time_s,
        m.particle_steps_per_s,
        m.stop_reason,
        args.out.display()
    );
    if args.png {
        let species: Vec<String> = scene.species.iter().map(|s| s.name.clone()).collect();
        let p = super::view::view(&args.out, None, &species, false)?;
        super::view::report(&p);
    }
    Ok(())
}
