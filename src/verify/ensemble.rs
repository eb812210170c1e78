//! Running ensembles: one scene over several seeds on one engine, each final frame
//! analysed by the same heap analysis ([`crate::analysis::ensemble`] summarises them).
//!
//! # Parallel
//! [`run_seeds`] runs `jobs` seeds at a time, one run per job (external engines are
//! separate processes; a native run gets 1 thread when `jobs > 1` unless the caller
//! asked for a thread count). The result is ordered by seed and does not depend on
//! `jobs`: every run is deterministic given its seed, whatever its thread count.
//!
//! # Resumable
//! Every finished run leaves `out/seed-<k>/` with `final.csv`, `metrics.json`,
//! `analysis/` and, written last, [`RESULT_FILE`]: the run's key (engine, scene hash,
//! seed, engine version; see [`RunKey`]) and its metrics. Started again (after a kill,
//! or to add seeds), an ensemble reuses every run whose key matches today's — its final
//! frame re-analysed by today's analysis code — and runs only what is missing. A run
//! killed before its result file was written leaves no result and runs again — a native
//! one from its last checkpoint (`checkpoint.bin`, every 10 min of wall time by default;
//! [`crate::dem::checkpoint`]), so the continuation is bit-identical to an uninterrupted
//! run of the same binary; a failed run leaves none either. A run directory that holds a
//! result of another key loses its checkpoint with it.
//!
//! # Stopped
//! When the process's stop flag is set (SIGINT/SIGTERM, [`crate::engines::stop_flag`]),
//! every run in progress stops (native: at the end of its step, with a checkpoint;
//! external: terminated), no further run starts, and [`run_seeds`] returns
//! [`Error::Interrupted`] saying how many runs finished; the same call again continues.
//!
//! # Failures
//! A run that fails (an external program that dies, with the tail of its log; a native
//! run that goes unstable; a frame the analysis cannot read) is reported and the
//! ensemble goes on with the other seeds ([`EnsembleRuns::failed`]).

use crate::analysis::ensemble::SeedRun;
use crate::analysis::{heap, report};
use crate::engines::{Engine, RunMetrics, RunOptions};
use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The file in a seed's directory that marks a finished run (written last, atomically).
pub const RESULT_FILE: &str = "result.json";

/// What identifies a finished run: reused only when all four match.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunKey {
    pub engine: Engine,
    /// [`Scene::content_hash`] of the scene that ran (the ensemble's scene with this
    /// seed).
    pub scene_hash: String,
    pub seed: u64,
    /// [`engine_identity`]: the installed code's version (for native, heapseg's version
    /// and the build of the running program).
    pub engine_version: String,
}

/// `RESULT_FILE`: a finished run.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Finished {
    key: RunKey,
    metrics: RunMetrics,
}

/// How to run an ensemble.
#[derive(Debug, Clone)]
pub struct EnsembleOptions {
    /// Runs at a time (at least 1).
    pub jobs: usize,
    /// Threads per run (native: its pool; YADE: `-j`); `None`: the engine's default with
    /// one job, 1 with several.
    pub threads: Option<usize>,
    /// Reuse finished runs under the output directory whose key matches.
    pub reuse: bool,
}

impl EnsembleOptions {
    /// One run at a time, reusing finished runs.
    pub fn sequential(threads: Option<usize>) -> Self {
        Self {
            jobs: 1,
            threads,
            reuse: true,
        }
    }
}

/// The machine's cores (the default of `--jobs`).
pub fn default_jobs() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// What happens while an ensemble runs, for progress reporting.
#[derive(Debug)]
pub enum Event<'a> {
    /// Before any run: how many finished runs are reused and how many will run.
    Plan {
        reused: usize,
        to_run: usize,
        jobs: usize,
    },
    /// A finished run found under the output directory and re-analysed.
    Reused(&'a SeedRun),
    /// A run that just finished.
    Finished(&'a SeedRun),
    /// A run that failed (the ensemble goes on).
    Failed { seed: u64, error: &'a Error },
    /// A stored reference stood in for `seeds` runs (see [`crate::verify::outcome`]).
    Stored { seeds: usize },
}

/// A failed run of an ensemble.
#[derive(Debug)]
pub struct FailedRun {
    pub seed: u64,
    pub error: Error,
}

/// The runs of an ensemble, in seed order.
#[derive(Debug)]
pub struct EnsembleRuns {
    /// The runs that finished, ordered by seed.
    pub runs: Vec<SeedRun>,
    /// The runs that failed, ordered by seed.
    pub failed: Vec<FailedRun>,
    /// How many of `runs` were reused rather than run.
    pub reused: usize,
}

impl EnsembleRuns {
    /// The runs, or the first failure's error.
    pub fn into_result(self) -> Result<Vec<SeedRun>> {
        match self.failed.into_iter().next() {
            Some(f) => Err(f.error),
            None => Ok(self.runs),
        }
    }
}

/// The identity of the engine for [`RunKey::engine_version`]: the installed external
/// code's version ([`Engine::installed_version`]); for native, heapseg's version and the
/// build of the running program (its size and modification time), so that a rebuilt
/// heapseg never reuses a run of another build. `None` when it cannot be told (then
/// nothing is reused).
pub fn engine_identity(engine: Engine) -> Option<String> {
    let v = engine.installed_version()?;
    if engine != Engine::Native {
        return Some(v);
    }
    let exe = std::env::current_exe().ok()?;
    let meta = std::fs::metadata(&exe).ok()?;
    let mtime = meta
        .modified()
        .ok()?
        .duration_since(std::time::UNIX_EPOCH)
        .ok()?;
    Some(format!(
        "{v} (build {} bytes, {}.{:09})",
        meta.len(),
        mtime.as_secs(),
        mtime.subsec_nanos()
    ))
}

/// Run `scene` with seeds `seed0, seed0 + 1, …` (`n` runs) on `engine`, one at a time,
/// reusing finished runs, writing each run to `out/seed-<k>/` and its analysis to
/// `out/seed-<k>/analysis/`; the first failed run is the error. `each` is called after
/// every run (for progress bars).
pub fn run_ensemble(
    engine: Engine,
    scene: &Scene,
    n: usize,
    out: &Path,
    threads: Option<usize>,
    each: &mut dyn FnMut(&SeedRun),
) -> Result<Vec<SeedRun>> {
    run_ensemble_with(
        engine,
        scene,
        n,
        out,
        &EnsembleOptions::sequential(threads),
        each,
    )
}

/// [`run_ensemble`] with `opts` (parallel with `opts.jobs`): `each` after every run
/// (reused or run), in the order they finish; the runs in seed order, or the first
/// failed run's error once every run has ended.
pub fn run_ensemble_with(
    engine: Engine,
    scene: &Scene,
    n: usize,
    out: &Path,
    opts: &EnsembleOptions,
    each: &mut dyn FnMut(&SeedRun),
) -> Result<Vec<SeedRun>> {
    let seeds = seeds_of(scene, n);
    run_seeds(engine, scene, &seeds, out, opts, &mut |e| match e {
        Event::Reused(r) | Event::Finished(r) => each(r),
        _ => {}
    })?
    .into_result()
}

/// The seeds of an ensemble of `n` runs of `scene`: `run.seed`, `run.seed + 1`, ….
pub fn seeds_of(scene: &Scene, n: usize) -> Vec<u64> {
    (0..n as u64).map(|k| scene.run.seed + k).collect()
}

/// The directory of one seed's run in an ensemble's output directory.
pub fn seed_dir(out: &Path, seed: u64) -> PathBuf {
    out.join(format!("seed-{seed}"))
}

/// `scene` with `run.seed = seed`.
pub fn seeded(scene: &Scene, seed: u64) -> Scene {
    let mut s = scene.clone();
    s.run.seed = seed;
    s
}

/// Run `scene` with each of `seeds` on `engine` (see the module docs: parallel with
/// `opts.jobs`, reusing finished runs with `opts.reuse`, going on past a failed run).
/// An error only when nothing can run (the output directory cannot be made).
pub fn run_seeds(
    engine: Engine,
    scene: &Scene,
    seeds: &[u64],
    out: &Path,
    opts: &EnsembleOptions,
    each: &mut dyn FnMut(Event),
) -> Result<EnsembleRuns> {
    crate::output::ensure_dir(out)?;
    let identity = if opts.reuse {
        engine_identity(engine)
    } else {
        None
    };
    let mut done: Vec<Option<SeedRun>> = Vec::with_capacity(seeds.len());
    let mut todo: Vec<(usize, u64)> = Vec::new();
    for (i, &seed) in seeds.iter().enumerate() {
        let s = seeded(scene, seed);
        let reused = identity
            .as_ref()
            .map(|v| seed_version(engine, v, &s))
            .and_then(|v| reuse(engine, &s, &seed_dir(out, seed), &v));
        if reused.is_none() {
            todo.push((i, seed));
        }
        done.push(reused);
    }
    let reused = done.iter().flatten().count();
    let jobs = opts.jobs.max(1).min(todo.len().max(1));
    each(Event::Plan {
        reused,
        to_run: todo.len(),
        jobs,
    });
    for r in done.iter().flatten() {
        each(Event::Reused(r));
    }
    let threads = match (opts.threads, opts.jobs > 1) {
        (Some(t), _) => Some(t),
        (None, true) => Some(1),
        (None, false) => None,
    };
    let key_version = identity.unwrap_or_default();
    let mut failed: Vec<FailedRun> = Vec::new();
    let mut interrupted = 0usize;
    let next = AtomicUsize::new(0);
    let (tx, rx) = std::sync::mpsc::channel::<(usize, u64, Result<SeedRun>)>();
    std::thread::scope(|sc| {
        for _ in 0..jobs {
            let tx = tx.clone();
            let (todo, next, key_version) = (&todo, &next, &key_version);
            sc.spawn(move || {
                loop {
                    // after SIGINT/SIGTERM no further run starts
                    if crate::engines::stop_signal() != 0 {
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&(i, seed)) = todo.get(k) else { break };
                    let kv = if key_version.is_empty() {
                        String::new()
                    } else {
                        seed_version(engine, key_version, &seeded(scene, seed))
                    };
                    let r = run_one(engine, scene, seed, out, threads, &kv);
                    if tx.send((i, seed, r)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        for (i, seed, r) in rx {
            match r {
                Ok(run) => {
                    each(Event::Finished(&run));
                    done[i] = Some(run);
                }
                Err(Error::Interrupted(_)) => interrupted += 1,
                Err(error) => {
                    each(Event::Failed {
                        seed,
                        error: &error,
                    });
                    failed.push(FailedRun { seed, error });
                }
            }
        }
    });
    failed.sort_by_key(|f| f.seed);
    let sig = crate::engines::stop_signal();
    if sig != 0 {
        let finished = done.iter().flatten().count();
        return Err(Error::Interrupted(format!(
            "the {} ensemble was stopped by {}: {finished} of {} runs finished and kept under {}{}{}; run the same command again to continue",
            engine,
            crate::engines::signal_name(sig),
            seeds.len(),
            out.display(),
            match (engine, interrupted) {
                (_, 0) => String::new(),
                (Engine::Native, k) =>
                    format!(", {k} stopped with a checkpoint (they continue from it)"),
                (_, k) => format!(", {k} terminated (they start again)"),
            },
            // a run that failed before the stop is named here, not only in the progress
            // output (it would fail the same way again: the runs are deterministic)
            if failed.is_empty() {
                String::new()
            } else {
                format!(
                    ", {} failed ({})",
                    failed.len(),
                    failed
                        .iter()
                        .map(|f| format!(
                            "seed {}: {}",
                            f.seed,
                            f.error.to_string().lines().next().unwrap_or_default()
                        ))
                        .collect::<Vec<_>>()
                        .join("; ")
                )
            }
        )));
    }
    Ok(EnsembleRuns {
        runs: done.into_iter().flatten().collect(),
        failed,
        reused,
    })
}

/// One run: the engine's outputs, the analysis, and the result file last.
fn run_one(
    engine: Engine,
    scene: &Scene,
    seed: u64,
    out: &Path,
    threads: Option<usize>,
    key_version: &str,
) -> Result<SeedRun> {
    let s = seeded(scene, seed);
    let dir = seed_dir(out, seed);
    // an earlier result here (of another key) no longer describes this directory
    let marker = dir.join(RESULT_FILE);
    let checkpoint = dir.join(crate::dem::checkpoint::FILE_NAME);
    if marker.exists() {
        std::fs::remove_file(&marker).map_err(|e| Error::io(&marker, e))?;
        // its checkpoint belongs to that other run too
        if checkpoint.exists() {
            std::fs::remove_file(&checkpoint).map_err(|e| Error::io(&checkpoint, e))?;
        }
    }
    let mut ro = RunOptions::new(&dir);
    ro.threads = threads;
    ro.vtk = false;
    // A native run killed mid-way left its checkpoint (every 10 min of wall time by
    // default): continue it, bit-identical to an uninterrupted run.
    ro.resume = engine == Engine::Native && checkpoint.exists();
    let result = engine.run(&s, &ro)?;
    crate::engines::write_outputs(&dir, &result)?;
    let hm = analyse(&result.final_frame, &s, &dir, engine)?;
    if !key_version.is_empty() {
        let f = Finished {
            key: RunKey {
                engine,
                scene_hash: s.content_hash(),
                seed,
                engine_version: key_version.to_string(),
            },
            metrics: result.metrics.clone(),
        };
        crate::output::write_json(&marker, &f)?;
    }
    Ok(SeedRun {
        seed,
        run: result.metrics,
        heap: hm,
    })
}

/// The heap analysis of a run's final frame, written to `dir/analysis/`.
fn analyse(frame: &Frame, s: &Scene, dir: &Path, engine: Engine) -> Result<heap::HeapMetrics> {
    let hm = heap::analyze(frame, s).map_err(|e| {
        Error::Run(format!(
            "{}: the final frame cannot be analysed: {e}",
            dir.join("final.csv").display()
        ))
    })?;
    report::write_heap_outputs(
        &dir.join("analysis"),
        &format!("{} seed {} ({engine})", s.name, s.run.seed),
        &hm,
    )?;
    Ok(hm)
}

/// [`RunKey::engine_version`] of one seed's run: the engine's identity and, for an
/// external engine, the fingerprint of the input heapseg generates for the seeded scene
/// ([`Engine::input_fingerprint`]), so that runs made from another deck or script are
/// not reused.
fn seed_version(engine: Engine, identity: &str, s: &Scene) -> String {
    match engine.input_fingerprint(s) {
        Some(f) => format!("{identity}; input {f}"),
        None => identity.to_string(),
    }
}

/// A finished run in `dir` whose key matches, re-analysed; `None` when there is none
/// (or it cannot be read: then it runs again).
fn reuse(engine: Engine, s: &Scene, dir: &Path, identity: &str) -> Option<SeedRun> {
    let text = std::fs::read_to_string(dir.join(RESULT_FILE)).ok()?;
    let f: Finished = serde_json::from_str(&text).ok()?;
    let want = RunKey {
        engine,
        scene_hash: s.content_hash(),
        seed: s.run.seed,
        engine_version: identity.to_string(),
    };
    if f.key != want {
        return None;
    }
    let frame = Frame::read_csv(dir.join("final.csv")).ok()?;
    if frame.len() != f.metrics.particles {
        return None;
    }
    let hm = analyse(&frame, s, dir, engine).ok()?;
    Some(SeedRun {
        seed: s.run.seed,
        run: f.metrics,
        heap: hm,
    })
}
