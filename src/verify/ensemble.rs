//! Running ensembles: one scene over several seeds on one engine, each final frame
//! analysed by the same heap analysis ([`crate::analysis::ensemble`] summarises them).
//!
//! # Parallel
//! [`run_seeds`] runs `jobs` seeds at a time, one run per job (external engines are
//! separate processes; a native run gets 1 thread when `jobs > 1` unless the caller
//! asked for a thread count). The result is ordered by seed and does not depend on
//! `jobs`: every run is deterministic given its seed, whatever its thread count.
//! [`run_batches`] runs several ensembles in one pool, the longest runs first (`verify`
//! puts every case's live runs in one, so that no core idles at the end of a case).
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
    let batch = Batch {
        engine,
        scene,
        seeds,
        out,
    };
    let mut all = run_batches(&[batch], opts, &mut |_, ev| each(ev))?;
    Ok(all.remove(0))
}

/// One ensemble of a [`run_batches`] call: `scene` with each of `seeds` on `engine`,
/// written under `out`.
#[derive(Debug, Clone, Copy)]
pub struct Batch<'a> {
    pub engine: Engine,
    pub scene: &'a Scene,
    pub seeds: &'a [u64],
    pub out: &'a Path,
}

impl Batch<'_> {
    /// The estimated cost of one of its runs, for the order in which runs start
    /// ([`crate::verify::live_cost_estimate_s`]; 0 when it cannot be told).
    fn run_cost(&self) -> f64 {
        crate::verify::live_cost_estimate_s(self.engine, self.scene, 1).unwrap_or(0.0)
    }
}

/// Native ensembles of each of `scenes` with `n` seeds (`run.seed`, `run.seed + 1`, …)
/// into the matching `dirs`, all in one pool ([`run_batches`]); `each(k, run)` after
/// every run of `scenes[k]` (reused or run). The runs per scene in seed order, or the
/// first failed run's error once every run has ended.
pub fn run_native_pool(
    scenes: &[Scene],
    dirs: &[PathBuf],
    n: usize,
    opts: &EnsembleOptions,
    each: &mut dyn FnMut(usize, &SeedRun),
) -> Result<Vec<Vec<SeedRun>>> {
    let seed_lists: Vec<Vec<u64>> = scenes.iter().map(|s| seeds_of(s, n)).collect();
    let batches: Vec<Batch> = scenes
        .iter()
        .zip(dirs)
        .zip(&seed_lists)
        .map(|((scene, out), seeds)| Batch {
            engine: Engine::Native,
            scene,
            seeds,
            out,
        })
        .collect();
    let all = run_batches(&batches, opts, &mut |k, e| match e {
        Event::Reused(r) | Event::Finished(r) => each(k, r),
        _ => {}
    })?;
    all.into_iter().map(EnsembleRuns::into_result).collect()
}

/// Several ensembles in one pool of `opts.jobs` runs at a time, as [`run_seeds`] runs
/// one: each batch's finished runs are reused, the rest run, and a failed run is
/// reported while the others go on. `each` hears of every event with its batch's index.
/// The results are per batch, in `batches` order, each in seed order.
///
/// The runs start in order of their estimated cost, largest first (stable: a batch's
/// own runs in seed order, equal costs in batch order), so that no core waits at the
/// end of one ensemble for its last long run while short runs of the next one could
/// fill it: run one after the other with a barrier between ensembles, the default
/// `verify`'s 60 native runs (run times of 2026-12-25) would take 966 s on 2 jobs, in
/// one pool in case order 957 s, longest first 912 s, the sum over 2. Which run starts
/// when changes no result: every run is deterministic given its seed.
pub fn run_batches(
    batches: &[Batch],
    opts: &EnsembleOptions,
    each: &mut dyn FnMut(usize, Event),
) -> Result<Vec<EnsembleRuns>> {
    let mut done: Vec<Vec<Option<SeedRun>>> = Vec::with_capacity(batches.len());
    // (batch, index in its seeds, seed, version key)
    let mut todo: Vec<(usize, usize, u64, String)> = Vec::new();
    let mut reused_of = Vec::with_capacity(batches.len());
    for (b, batch) in batches.iter().enumerate() {
        crate::output::ensure_dir(batch.out)?;
        let identity = if opts.reuse {
            engine_identity(batch.engine)
        } else {
            None
        };
        let mut d: Vec<Option<SeedRun>> = Vec::with_capacity(batch.seeds.len());
        let mut to_run = 0usize;
        for (i, &seed) in batch.seeds.iter().enumerate() {
            let s = seeded(batch.scene, seed);
            let version = identity.as_ref().map(|v| seed_version(batch.engine, v, &s));
            let reused = version
                .as_ref()
                .and_then(|v| reuse(batch.engine, &s, &seed_dir(batch.out, seed), v));
            if reused.is_none() {
                todo.push((b, i, seed, version.unwrap_or_default()));
                to_run += 1;
            }
            d.push(reused);
        }
        let reused = d.iter().flatten().count();
        each(
            b,
            Event::Plan {
                reused,
                to_run,
                jobs: opts.jobs.max(1).min(to_run.max(1)),
            },
        );
        for r in d.iter().flatten() {
            each(b, Event::Reused(r));
        }
        reused_of.push(reused);
        done.push(d);
    }
    let costs: Vec<f64> = batches.iter().map(Batch::run_cost).collect();
    // stable: equal costs keep batch and seed order
    todo.sort_by(|a, b| costs[b.0].total_cmp(&costs[a.0]));
    let jobs = opts.jobs.max(1).min(todo.len().max(1));
    let threads = match (opts.threads, opts.jobs > 1) {
        (Some(t), _) => Some(t),
        (None, true) => Some(1),
        (None, false) => None,
    };
    let mut failed: Vec<Vec<FailedRun>> = batches.iter().map(|_| Vec::new()).collect();
    let mut interrupted = vec![0usize; batches.len()];
    let next = AtomicUsize::new(0);
    let (tx, rx) = std::sync::mpsc::channel::<(usize, usize, u64, Result<SeedRun>)>();
    std::thread::scope(|sc| {
        for _ in 0..jobs {
            let tx = tx.clone();
            let (todo, next) = (&todo, &next);
            sc.spawn(move || {
                loop {
                    // after SIGINT/SIGTERM no further run starts
                    if crate::engines::stop_signal() != 0 {
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some((b, i, seed, kv)) = todo.get(k) else {
                        break;
                    };
                    let batch = &batches[*b];
                    let r = run_one(batch.engine, batch.scene, *seed, batch.out, threads, kv);
                    if tx.send((*b, *i, *seed, r)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        for (b, i, seed, r) in rx {
            match r {
                Ok(run) => {
                    each(b, Event::Finished(&run));
                    done[b][i] = Some(run);
                }
                Err(Error::Interrupted(_)) => interrupted[b] += 1,
                Err(error) => {
                    each(
                        b,
                        Event::Failed {
                            seed,
                            error: &error,
                        },
                    );
                    failed[b].push(FailedRun { seed, error });
                }
            }
        }
    });
    for f in &mut failed {
        f.sort_by_key(|f| f.seed);
    }
    let sig = crate::engines::stop_signal();
    // With no batch there was no run to stop.
    if sig != 0 && !batches.is_empty() {
        let finished: Vec<usize> = done.iter().map(|d| d.iter().flatten().count()).collect();
        let stopped =
            |b: usize| stopped_message(&batches[b], sig, finished[b], interrupted[b], &failed[b]);
        let unfinished: Vec<String> = (0..batches.len())
            .filter(|&b| finished[b] < batches[b].seeds.len())
            .map(stopped)
            .collect();
        let msg = if unfinished.is_empty() {
            stopped(0)
        } else {
            unfinished.join("; ")
        };
        return Err(Error::Interrupted(msg));
    }
    Ok(done
        .into_iter()
        .zip(failed)
        .zip(reused_of)
        .map(|((d, failed), reused)| EnsembleRuns {
            runs: d.into_iter().flatten().collect(),
            failed,
            reused,
        })
        .collect())
}

/// What [`run_batches`] says of one batch when a signal stopped it.
fn stopped_message(
    batch: &Batch,
    sig: usize,
    finished: usize,
    interrupted: usize,
    failed: &[FailedRun],
) -> String {
    format!(
        "the {} ensemble was stopped by {}: {finished} of {} runs finished and kept under {}{}{}; run the same command again to continue",
        batch.engine,
        crate::engines::signal_name(sig),
        batch.seeds.len(),
        batch.out.display(),
        match (batch.engine, interrupted) {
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
    )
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
