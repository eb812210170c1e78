//! Running a scene on the real LIGGGHTS: write the deck into `DIR/liggghts/`, run
//! `liggghts -in in.heapseg` (or `mpirun -np N liggghts ...`), stream progress from its
//! thermo output, read the final dump into a Frame and fill the common metrics; the
//! periodic dumps become `DIR/frames/frame_NNNNN.csv` (and VTK), as with the native engine.
//!
//! The binaries can be overridden with `HEAPSEG_LIGGGHTS` and `HEAPSEG_MPIRUN`
//! (paths or names on PATH); `HEAPSEG_LIGGGHTS_TIMEOUT` (seconds) kills a run that
//! takes too long.
//!
//! **Each run has its own Open MPI session directory.** Even a 1-rank `liggghts` starts
//! MPI, and Open MPI 4 keeps every process's session under one shared directory,
//! `/tmp/ompi.<host>.<uid>`, which it creates on start and removes when the last
//! process ends. Two runs that start and end at once (an ensemble with `--jobs 2`) race
//! on it. Once in the first 26 LIGGGHTS runs of a `verify` on 2026-12-24, a run died
//! before its first step with "A call to mkdir was unable to create the desired
//! directory: /tmp/ompi.vm.0, File exists" and `orte_session_dir failed`. So every run
//! gets `OMPI_MCA_orte_tmpdir_base` set to a fresh directory of its own under the
//! system's temp directory (short, since Open MPI puts sockets in it), removed after
//! the run ([`private_session_dir`]). A user who sets that variable keeps theirs.

use super::deck::{self, Deck, DeckOptions};
use super::dump;
use crate::engines::external::External;
use crate::engines::{Engine, RunMetrics, RunOptions, RunResult, base_metrics};
use crate::error::{Error, Result};
use crate::model::Model;
use crate::scene::Scene;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Name of the working directory inside the output directory.
pub const WORK_DIR: &str = "liggghts";

/// The LIGGGHTS program to run.
pub fn liggghts_program() -> String {
    std::env::var("HEAPSEG_LIGGGHTS").unwrap_or_else(|_| "liggghts".into())
}

fn mpirun_program() -> String {
    std::env::var("HEAPSEG_MPIRUN").unwrap_or_else(|_| "mpirun".into())
}

fn running_as_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .and_then(|l| l.split_whitespace().nth(1).map(|u| u == "0"))
        })
        .unwrap_or(false)
}

/// One row of thermo output: step, time, atoms, translational and rotational KE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermoRow {
    pub step: u64,
    pub time: f64,
    pub atoms: u64,
    pub ke: f64,
    pub erot: f64,
}

/// Parse a thermo row of the deck's `thermo_style custom step time atoms c_ke c_erot
/// v_ke_total ...`; `None` for any other line.
pub fn parse_thermo_row(line: &str) -> Option<ThermoRow> {
    let w: Vec<&str> = line.split_whitespace().collect();
    if w.len() < 6 {
        return None;
    }
    Some(ThermoRow {
        step: w[0].parse().ok()?,
        time: w[1].parse().ok()?,
        atoms: w[2].parse().ok()?,
        ke: w[3].parse().ok()?,
        erot: w[4].parse().ok()?,
    })
}

/// The LIGGGHTS version from its banner line, e.g. `LIGGGHTS-PUBLIC 3.8.0`.
pub fn parse_version(output: &str) -> Option<String> {
    output.lines().find_map(|l| {
        let rest = l.trim().strip_prefix("LIGGGHTS (Version ")?;
        let v = rest.split(',').next()?.trim_end_matches(')');
        Some(v.trim().to_string())
    })
}

/// Remove outputs of an earlier run in the same working directory.
fn clean_previous(work: &Path) -> Result<()> {
    let post = work.join("post");
    if let Ok(rd) = std::fs::read_dir(&post) {
        for e in rd.flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "heapseg") {
                std::fs::remove_file(&p).map_err(|err| Error::io(&p, err))?;
            }
        }
    }
    crate::output::ensure_dir(&post)
}

/// The command that runs `deck` with `ranks` MPI ranks.
pub fn command(work: &Path, ranks: usize) -> External {
    let lig = liggghts_program();
    let base = ["-in", deck::DECK_FILE, "-log", "log.liggghts"].map(String::from);
    let mut ext = if ranks > 1 {
        let mut e = External::new(mpirun_program(), work, work.join("output.log"));
        let cores = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1);
        e.args = vec!["-np".into(), ranks.to_string()];
        if ranks > cores {
            e.args.push("--oversubscribe".into());
        }
        e.args.push(lig);
        e.args.extend(base);
        if running_as_root() {
            e.env.push(("OMPI_ALLOW_RUN_AS_ROOT".into(), "1".into()));
            e.env
                .push(("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM".into(), "1".into()));
        }
        e.install_hint =
            "install Open MPI (Debian: apt-get install openmpi-bin) or run without --np".into();
        e
    } else {
        let mut e = External::new(lig, work, work.join("output.log"));
        e.args = base.to_vec();
        e
    };
    if ext.install_hint.is_empty() {
        ext.install_hint =
            "install LIGGGHTS 3.8 (Debian/Ubuntu: apt-get install liggghts) or set HEAPSEG_LIGGGHTS".into();
    }
    ext.timeout = std::env::var("HEAPSEG_LIGGGHTS_TIMEOUT")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .filter(|t| *t > 0.0)
        .map(Duration::from_secs_f64);
    ext
}

/// Give `ext` a fresh Open MPI session directory (the module docs say why); it is
/// removed when the returned guard drops. None when `OMPI_MCA_orte_tmpdir_base` is set.
fn private_session_dir(ext: &mut External) -> Result<Option<tempfile::TempDir>> {
    if std::env::var_os("OMPI_MCA_orte_tmpdir_base").is_some() {
        return Ok(None);
    }
    let dir = tempfile::Builder::new()
        .prefix("hs-ompi-")
        .tempdir()
        .map_err(|e| Error::io(std::env::temp_dir(), e))?;
    ext.env.push((
        "OMPI_MCA_orte_tmpdir_base".into(),
        dir.path().display().to_string(),
    ));
    Ok(Some(dir))
}

/// Run `scene` on LIGGGHTS.
pub fn run(scene: &Scene, model: &Model, opts: &RunOptions) -> Result<RunResult> {
    let ranks = opts.ranks.unwrap_or(1).max(1);
    let deck = deck::generate_with(scene, model, &DeckOptions { ranks })?;
    for w in &deck.warnings {
        eprintln!("warning: liggghts: {w}");
    }
    let work: PathBuf = opts.out.join(WORK_DIR);
    deck.write_to(&work)?;
    clean_previous(&work)?;
    let mut ext = command(&work, ranks);
    ext.stop = opts.stop.clone();
    let _session = private_session_dir(&mut ext)?;
    let total = deck.steps.max(1);
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "liggghts {bar:40} {pos}/{len} steps, {msg} [{elapsed_precise} < {eta_precise}]",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Some(b)
    } else {
        None
    };
    let mut rows: Vec<ThermoRow> = Vec::new();
    let mut last_report = 0u64;
    let mut on_line = |line: &str| {
        if let Some(r) = parse_thermo_row(line) {
            if rows.last().is_some_and(|p| p.step == r.step) {
                return;
            }
            rows.push(r);
            match &bar {
                Some(b) => {
                    b.set_position(r.step.min(total));
                    b.set_message(format!("{} particles, KE {:.3e} J", r.atoms, r.ke + r.erot));
                }
                None => {
                    // a line every ~10 % on a non-terminal
                    if r.step >= last_report + total / 10 || r.step >= total {
                        last_report = r.step;
                        eprintln!(
                            "liggghts: step {}/{} t = {:.4} s, {} particles, KE {:.3e} J",
                            r.step,
                            total,
                            r.time,
                            r.atoms,
                            r.ke + r.erot
                        );
                    }
                }
            }
        }
    };
    let result = ext.run(&mut on_line);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let finished = result?;
    let result = finish(
        scene,
        &deck,
        &work,
        &finished.output,
        finished.wall_time,
        rows,
        ranks,
    )?;
    write_frames(scene, &deck, &work, &result.final_frame, opts)?;
    Ok(result)
}

/// The periodic dumps (sorted by step) as `DIR/frames/frame_NNNNN.csv` (+ `.vtu`, the
/// `frames.pvd` series and `walls.vtp` with VTK on), like the native engine writes them;
/// the final frame is appended when it is later than the last dump.
fn write_frames(
    scene: &Scene,
    deck: &Deck,
    work: &Path,
    final_frame: &crate::frame::Frame,
    opts: &RunOptions,
) -> Result<()> {
    let post = work.join("post");
    let mut dumps: Vec<(u64, PathBuf)> = std::fs::read_dir(&post)
        .map_err(|e| Error::io(&post, e))?
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            let name = p.file_name()?.to_str()?.to_string();
            let step: u64 = name
                .strip_prefix("dump.")?
                .strip_suffix(".heapseg")?
                .parse()
                .ok()?;
            Some((step, p))
        })
        .collect();
    dumps.sort();
    let dir = opts.out.join("frames");
    crate::output::ensure_dir(&dir)?;
    let mut pvd: Vec<(f64, String)> = Vec::new();
    let mut index = 0usize;
    let mut last_time = f64::NEG_INFINITY;
    let mut write = |frame: &crate::frame::Frame, pvd: &mut Vec<(f64, String)>| -> Result<()> {
        frame.write_csv(dir.join(format!("frame_{index:05}.csv")))?;
        if opts.vtk {
            let name = format!("frame_{index:05}.vtu");
            crate::output::vtk::write_frame_vtu(dir.join(&name), frame)?;
            pvd.push((frame.time, format!("frames/{name}")));
        }
        index += 1;
        Ok(())
    };
    for (_, path) in &dumps {
        let name = path.display().to_string();
        for df in dump::read_dump(path)? {
            let frame = df.to_frame(deck.dt, scene.species.len(), &name)?;
            last_time = frame.time;
            write(&frame, &mut pvd)?;
        }
    }
    if final_frame.time > last_time {
        write(final_frame, &mut pvd)?;
    }
    if opts.vtk {
        crate::output::vtk::write_pvd(opts.out.join("frames.pvd"), &pvd)?;
        if !scene.walls.is_empty() {
            crate::engines::write_walls(&opts.out, scene)?;
        }
    }
    Ok(())
}

fn finish(
    scene: &Scene,
    deck: &Deck,
    work: &Path,
    output: &str,
    wall: Duration,
    rows: Vec<ThermoRow>,
    ranks: usize,
) -> Result<RunResult> {
    let tail = || crate::engines::tail_lines(output, super::super::external::TAIL_LINES);
    if let Some(err) = output.lines().find(|l| l.trim_start().starts_with("ERROR")) {
        return Err(Error::External {
            program: "liggghts".into(),
            message: format!("reported `{}`", err.trim()),
            log_tail: tail(),
        });
    }
    let final_path = work.join(deck::FINAL_DUMP);
    if !final_path.exists() {
        return Err(Error::External {
            program: "liggghts".into(),
            message: format!(
                "ended without writing {} (crashed or stopped early?)",
                final_path.display()
            ),
            log_tail: tail(),
        });
    }
    let frames = dump::read_dump(&final_path)?;
    let last = frames.last().ok_or_else(|| Error::Parse {
        file: final_path.display().to_string(),
        line: 1,
        message: "no snapshot".into(),
    })?;
    let frame = last.to_frame(
        deck.dt,
        scene.species.len(),
        &final_path.display().to_string(),
    )?;
    let version = parse_version(output).unwrap_or_else(|| "LIGGGHTS (unknown version)".into());
    let mut m: RunMetrics = base_metrics(Engine::Liggghts, &version, scene);
    m.time_step_s = deck.dt;
    m.particles = frame.len();
    m.steps = last.timestep;
    m.sim_time_s = frame.time;
    m.wall_time_s = wall.as_secs_f64();
    // Σ over steps of the particle count, from the thermo rows (trapezoids)
    let mut psteps = 0.0;
    for w2 in rows.windows(2) {
        psteps += 0.5 * (w2[0].atoms + w2[1].atoms) as f64 * (w2[1].step - w2[0].step) as f64;
    }
    m.particle_steps_per_s = if m.wall_time_s > 0.0 {
        psteps / m.wall_time_s
    } else {
        0.0
    };
    m.kinetic_energy = rows.iter().map(|r| (r.time, r.ke + r.erot)).collect();
    m.stop_reason = output
        .lines()
        .find_map(|l| l.trim().strip_prefix(deck::STOP_MARKER).map(str::to_string))
        .unwrap_or_else(|| "duration".into());
    let mut warnings: Vec<String> = Vec::new();
    for l in output.lines() {
        if let Some(wr) = l.trim().strip_prefix("WARNING:") {
            let wr = wr.trim().to_string();
            if !warnings.contains(&wr) {
                warnings.push(wr);
            }
        }
    }
    let extra = &mut m.extra;
    extra.insert("ranks".into(), ranks.into());
    extra.insert(
        "processors".into(),
        serde_json::json!([deck.processors[0], deck.processors[1], deck.processors[2]]),
    );
    extra.insert("work_dir".into(), work.display().to_string().into());
    extra.insert("liggghts_warnings".into(), serde_json::json!(warnings));
    extra.insert("deck_notes".into(), serde_json::json!(deck.warnings));
    // heights the feed tank moved to ("heapseg: tank z=<z> left=<n>")
    let tank: Vec<f64> = output
        .lines()
        .filter_map(|l| {
            let rest = l.trim().strip_prefix("heapseg: tank z=")?;
            rest.split_whitespace().next()?.parse().ok()
        })
        .collect();
    if !tank.is_empty() {
        extra.insert("tank_region_zlo_m".into(), serde_json::json!(tank));
    }
    if let Some(n) = deck.feed_particles {
        extra.insert("feed_particles_requested".into(), n.into());
    }
    Ok(RunResult {
        final_frame: frame,
        metrics: m,
    })
}
