//! The native engine: runs a [`Sim`] of the scene and writes its outputs.
//!
//! Outputs of [`run`] in `opts.out`: `frames/frame_NNNNN.csv` at the scene's output
//! interval (and `.vtu` with `frames.pvd` and `walls.vtp` when `opts.vtk`); `final.csv`
//! and `metrics.json` are written by the caller ([`super::write_outputs`]). When the run
//! goes unstable, the last good frame is written to `last_good.csv` and the error names
//! the particle and the reason.
//!
//! Long runs: `checkpoint.bin` is replaced every `run.checkpoint_interval` simulated
//! seconds (without it, every [`super::DEFAULT_CHECKPOINT_WALL`] of wall time); with
//! `opts.resume` the run continues from it, bit-identically ([`crate::dem::checkpoint`]),
//! rewriting the frames from there on. When `opts.stop` is set (SIGINT/SIGTERM), the run
//! stops at the end of the step with a checkpoint and the current state in
//! [`INTERRUPTED_FILE`], and returns [`Error::Interrupted`].

use super::{Engine, RunOptions, RunResult, base_metrics, signal_name};
use crate::dem::Sim;
use crate::dem::checkpoint::{self, Progress};
use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::math::{D2, D3, Dim};
use crate::model::Model;
use crate::output;
use crate::scene::Scene;
use std::path::Path;
use std::time::Instant;

/// The state of an interrupted run (SIGINT/SIGTERM), beside its checkpoint; removed when
/// the run (resumed) finishes.
pub const INTERRUPTED_FILE: &str = "interrupted.csv";

/// Run a scene on the native engine (see the module docs for the outputs); derives the
/// scene's [`Model`] first.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<RunResult> {
    run_with_model(scene, &Model::new(scene)?, opts)
}

/// Run a scene whose [`Model`] the caller derived (the engine seam derives it once).
pub fn run_with_model(scene: &Scene, model: &Model, opts: &RunOptions) -> Result<RunResult> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(n) = opts.threads {
        builder = builder.num_threads(n);
    }
    let pool = builder
        .build()
        .map_err(|e| Error::Run(format!("cannot start the thread pool: {e}")))?;
    pool.install(|| match scene.dimension {
        2 => run_dim::<D2>(scene, model, opts),
        3 => run_dim::<D3>(scene, model, opts),
        d => Err(Error::Input(format!("dimension = {d}: must be 2 or 3"))),
    })
}

fn write_frame(
    opts: &RunOptions,
    frame: &Frame,
    index: usize,
    pvd: &mut Vec<(f64, String)>,
) -> Result<()> {
    let dir = opts.out.join("frames");
    frame.write_csv(dir.join(format!("frame_{index:05}.csv")))?;
    if opts.vtk {
        let name = format!("frame_{index:05}.vtu");
        output::vtk::write_frame_vtu(dir.join(&name), frame)?;
        pvd.push((frame.time, format!("frames/{name}")));
        output::vtk::write_pvd(opts.out.join("frames.pvd"), pvd)?;
    }
    Ok(())
}

/// Remove temporary files that a killed run left (`.NAME.tmp-PID`, see
/// [`crate::atomic::AtomicFile`]) in `dir` and `dir/frames`.
fn remove_stale_temps(dir: &Path) {
    for d in [dir.to_path_buf(), dir.join("frames")] {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') && name.contains(".tmp-") {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

fn run_dim<D: Dim>(scene: &Scene, model: &Model, opts: &RunOptions) -> Result<RunResult> {
    let start = Instant::now();
    output::ensure_dir(opts.out.join("frames"))?;
    let ck_path = checkpoint::path_in(&opts.out);
    let duration = scene.run.duration;
    let interval = scene.run.output_interval;
    // Kinetic-energy samples: at every output, or 100 over the run without outputs.
    let sample = if interval > 0.0 {
        interval
    } else {
        duration / 100.0
    };
    let resumed = opts.resume && ck_path.exists();
    let (mut sim, mut prog) = if resumed {
        remove_stale_temps(&opts.out);
        checkpoint::load_with_model::<D>(&ck_path, scene, model)?
    } else {
        let sim = Sim::<D>::with_model(scene, model)?;
        let prog = Progress {
            frame_index: 0,
            last_written: f64::NAN,
            next_out: interval,
            next_sample: sample,
            kinetic_energy: Vec::new(),
            pvd: Vec::new(),
        };
        (sim, prog)
    };
    if opts.vtk && !scene.walls.is_empty() {
        super::write_walls(&opts.out, scene)?;
    }
    let mut metrics = base_metrics(Engine::Native, env!("CARGO_PKG_VERSION"), scene);
    metrics.time_step_s = sim.dt();
    let (t_resumed, step_resumed, ps_resumed) = (sim.time(), sim.steps(), sim.particle_steps());
    if !resumed {
        if interval > 0.0 {
            write_frame(opts, &sim.frame(), prog.frame_index as usize, &mut prog.pvd)?;
            prog.frame_index += 1;
            prog.last_written = 0.0;
        }
        prog.kinetic_energy.push((0.0, sim.kinetic_energy()));
    }
    let settle_after = scene.run.settle.map(|s| {
        s.after.unwrap_or_else(|| {
            scene
                .feed
                .as_ref()
                .map(|f| f.stop_time(&scene.run))
                .unwrap_or(0.0)
        })
    });
    let total_steps = (duration / sim.dt()).ceil() as u64;
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(total_steps);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% t={msg} eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.set_position(sim.steps());
        Some(b)
    } else {
        None
    };
    // Checkpoints: every run.checkpoint_interval of simulated time (the k-th at the first
    // step reaching k × interval), else every opts.checkpoint_wall of wall time. Writing
    // one only reads the state, so where they fall changes nothing in the run.
    let ck_interval = scene.run.checkpoint_interval;
    let half = 0.5 * sim.dt();
    let next_k = |t: f64, k: f64| ((t + half) / k).floor() + 1.0;
    let mut ck_next = ck_interval.map(|k| next_k(sim.time(), k) * k);
    let mut ck_wall_from = Instant::now();
    let mut ck_count = 0u64;
    let mut ck_bytes = 0usize;
    let mut ck_seconds = 0.0f64;
    let mut save = |sim: &Sim<D>, prog: &Progress| -> Result<()> {
        let t0 = Instant::now();
        ck_bytes = checkpoint::save(&ck_path, sim, prog)?;
        ck_seconds = t0.elapsed().as_secs_f64();
        ck_count += 1;
        Ok(())
    };
    let mut stop_reason = "duration".to_string();
    let mut interrupted = 0usize;
    // Steps between looks at the wall-clock checkpoint and the progress bar.
    const LOOK_EVERY: u64 = 64;
    let out_due = |t: f64, next_out: f64| interval > 0.0 && t + half >= next_out;
    let result: Result<()> = (|| {
        while sim.time() + half < duration {
            // A step after which nothing below reads the particles (no frame, sample or
            // checkpoint due, no signal, and not a LOOK_EVERY-th step, where the wall-clock
            // checkpoint and the progress bar are looked at) runs the next step's
            // kick–drift in its closing pass (`Sim::step_then`; the same bits).
            let t = sim.time_after_step();
            let quiet = t + half < duration
                && !(sim.steps() + 1).is_multiple_of(LOOK_EVERY)
                && !out_due(t, prog.next_out)
                && t + half < prog.next_sample
                && !ck_next.is_some_and(|at| t + half >= at)
                && super::signal_of(opts.stop.as_ref()) == 0;
            sim.step_then(quiet)?;
            if quiet {
                continue;
            }
            let t = sim.time();
            if out_due(t, prog.next_out) {
                write_frame(opts, &sim.frame(), prog.frame_index as usize, &mut prog.pvd)?;
                prog.frame_index += 1;
                prog.last_written = t;
                prog.next_out += interval;
            }
            if t + half >= prog.next_sample {
                prog.kinetic_energy.push((t, sim.kinetic_energy()));
                prog.next_sample += sample;
                if let (Some(s), Some(after)) = (scene.run.settle, settle_after)
                    && t >= after
                    && sim.kinetic_energy() < s.kinetic_energy
                {
                    stop_reason = "settled".into();
                    return Ok(());
                }
            }
            if let (Some(k), Some(at)) = (ck_interval, ck_next) {
                if t + half >= at {
                    save(&sim, &prog)?;
                    ck_next = Some(next_k(t, k) * k);
                }
            } else if let Some(w) = opts.checkpoint_wall
                && sim.steps().is_multiple_of(LOOK_EVERY)
                && ck_wall_from.elapsed() >= w
            {
                save(&sim, &prog)?;
                ck_wall_from = Instant::now();
            }
            let sig = super::signal_of(opts.stop.as_ref());
            if sig != 0 {
                interrupted = sig;
                return Ok(());
            }
            if let Some(b) = &bar
                && sim.steps().is_multiple_of(LOOK_EVERY)
            {
                b.set_position(sim.steps());
                b.set_message(format!("{t:.4} s"));
            }
        }
        Ok(())
    })();
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    if let Err(e) = result {
        // An unstable simulation keeps its last good state; an output that could not be
        // written (a full disk) is reported as it is, not masked by a second failure.
        return Err(match e {
            Error::Run(m) => {
                let path = opts.out.join("last_good.csv");
                match sim.last_good().write_csv(&path) {
                    Ok(()) => Error::Run(format!(
                        "{m}; the last good frame (t = {:.6e} s) is in {}",
                        sim.last_good().time,
                        path.display()
                    )),
                    Err(w) => {
                        Error::Run(format!("{m}; the last good frame could not be kept: {w}"))
                    }
                }
            }
            other => other,
        });
    }
    let state_path = opts.out.join(INTERRUPTED_FILE);
    if interrupted != 0 {
        save(&sim, &prog)?;
        sim.frame().write_csv(&state_path)?;
        return Err(Error::Interrupted(format!(
            "interrupted by {} at t = {:.6e} s (step {}): the checkpoint is in {} and the state at that time in {}; continue with the same command and --resume",
            signal_name(interrupted),
            sim.time(),
            sim.steps(),
            ck_path.display(),
            state_path.display()
        )));
    }
    let final_frame = sim.frame();
    if interval > 0.0 && prog.last_written != final_frame.time {
        write_frame(opts, &final_frame, prog.frame_index as usize, &mut prog.pvd)?;
    }
    if state_path.exists() {
        // superseded by final.csv
        let _ = std::fs::remove_file(&state_path);
    }
    let wall = start.elapsed().as_secs_f64();
    metrics.particles = sim.len();
    metrics.steps = sim.steps();
    metrics.sim_time_s = sim.time();
    metrics.wall_time_s = wall;
    metrics.particle_steps_per_s = (sim.particle_steps() - ps_resumed) as f64 / wall.max(1e-9);
    metrics.stop_reason = stop_reason;
    metrics.kinetic_energy = std::mem::take(&mut prog.kinetic_energy);
    let ke = sim.kinetic_energy();
    if metrics.kinetic_energy.last().map(|k| k.0) != Some(sim.time()) {
        metrics.kinetic_energy.push((sim.time(), ke));
    }
    metrics.extra = sim.extra_metrics();
    metrics.extra.insert(
        "threads".into(),
        (rayon::current_num_threads() as u64).into(),
    );
    if resumed {
        metrics
            .extra
            .insert("resumed_from_time_s".into(), t_resumed.into());
        metrics
            .extra
            .insert("resumed_from_step".into(), step_resumed.into());
    }
    metrics
        .extra
        .insert("checkpoints_written".into(), ck_count.into());
    if ck_count > 0 {
        metrics
            .extra
            .insert("checkpoint_bytes".into(), (ck_bytes as u64).into());
        metrics
            .extra
            .insert("checkpoint_write_s".into(), ck_seconds.into());
    }
    Ok(RunResult {
        final_frame,
        metrics,
    })
}
