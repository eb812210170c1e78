//! Benchmarks. They print figures side by side, measured in the same process one after
//! the other; they assert nothing about time (the machines are shared and noisy).
//!
//! - `heapseg bench pour [SCENE]`: the workload users run — a pour with insertions, a
//!   falling stream, list rebuilds and a growing heap (built-in `bench-pour`: 2500 × 2 mm
//!   glass at 2000/s into a 10 mm × 25 cm slot) — on the native engine and, when it is
//!   installed, on LIGGGHTS 3.8 through heapseg's own deck, interleaved repetition by
//!   repetition. Prints µs per particle-step of every run, each code's fastest skin, the
//!   LIGGGHTS/native ratio per repetition (median and range), the native 2-thread speed-up,
//!   bytes per particle and the native stage breakdown.
//! - `heapseg bench dem`: native DEM cost (µs per particle-step) on settled beds from 1e3
//!   to 1e6 particles, 3D and planar, monodisperse and binary, at several thread counts,
//!   with the ratio to the smallest bed (is the cost flat in N?), pairs and contacts per
//!   particle, rebuilds, bytes per particle and the stage times of the timed steps.
//!
//! A random bed (default) is a poured and settled tile laid side by side
//! ([`crate::studies::beds`]): random packing, contacts that slide as the seams settle,
//! list rebuilds. A lattice bed (`--beds lattice`) is a simple cubic (3D) / square
//! (planar) stack of touching glass spheres (E = 1e7 Pa, e = 0.5, μ = 0.5, CDT μr = 0.2)
//! in a box under gravity: perfect index order, six (four) contacts, no rebuilds — the
//! best case, kept for comparison. Either is stepped `--settle` steps before the timed
//! `--steps` steps.

use crate::dem::Sim;
use crate::engines::{Engine, RunOptions};
use crate::error::{Error, Result};
use crate::math::{D2, D3, Dim};
use crate::scene::{InitialParticle, Scene, load_str};
use crate::studies::beds::{Composition, TILE, settled_tile, tiled_bed};
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: BenchWhat,
}

#[derive(Debug, clap::Subcommand)]
pub enum BenchWhat {
    /// Native DEM throughput on settled beds.
    Dem(DemBenchArgs),
    /// A pour (insertions, rebuilds, a growing heap) on native and LIGGGHTS, side by side.
    Pour(PourBenchArgs),
}

#[derive(Debug, clap::Args)]
pub struct PourBenchArgs {
    /// The pour scene: a file or a built-in name.
    #[arg(default_value = "bench-pour")]
    pub scene: String,
    /// Override scene keys, `KEY=VALUE`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Engines to run (native and/or liggghts; an engine that is not installed is skipped
    /// with a note).
    #[arg(long, value_delimiter = ',', default_value = "native,liggghts")]
    pub engines: Vec<Engine>,
    /// Native thread counts (LIGGGHTS always runs on 1 rank).
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub threads: Vec<usize>,
    /// Neighbour skins to try, as fractions of the smallest diameter (`run.skin`); each
    /// code is compared at its fastest.
    #[arg(long, value_delimiter = ',', default_value = "0.25")]
    pub skins: Vec<f64>,
    /// Repetitions; the engines alternate within each.
    #[arg(long, default_value_t = 3)]
    pub reps: usize,
    /// Simulated time, s (default: the scene's `run.duration`).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Also write every run as a row of `DIR/bench-pour.csv`.
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
}

/// The kind of bed `bench dem` measures on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Bed {
    /// A settled random bed (poured tile, repeated side by side).
    Random,
    /// A simple cubic (3D) / square (planar) stack of touching spheres.
    Lattice,
}

/// The particle sizes of a bed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mix {
    /// 2 mm spheres only.
    Mono,
    /// 2 mm and 0.667 mm (size ratio 3, the report's φ_d), 30 % fines by volume.
    Binary,
}

#[derive(Debug, clap::Args)]
pub struct DemBenchArgs {
    /// Bed sizes (particles), comma-separated (a random bed is built from whole tiles, so
    /// its count is near, not at, the size asked for).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1000,10000,100000,1000000"
    )]
    pub sizes: Vec<usize>,
    /// Beds, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "random")]
    pub beds: Vec<Bed>,
    /// Mixtures, comma-separated (random beds; a lattice is always monodisperse).
    #[arg(long, value_delimiter = ',', default_value = "mono,binary")]
    pub mixes: Vec<Mix>,
    /// Dimensions to run (3 and/or 2), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "3,2")]
    pub dims: Vec<u8>,
    /// Thread counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub threads: Vec<usize>,
    /// Timed steps per run. Every bed size is timed over the same steps after the same
    /// `--settle` steps (a restarted bed settles again at its seams and its contact count
    /// moves for a few thousand steps, so equal steps compare equal states); small beds
    /// repeat the run, from the same start, until about 4e6 particle-steps are timed.
    #[arg(long, default_value_t = 40)]
    pub steps: u64,
    /// Untimed settling steps before each measurement.
    #[arg(long, default_value_t = 200)]
    pub settle: u64,
}

pub fn run(args: BenchArgs) -> Result<()> {
    match args.what {
        BenchWhat::Dem(a) => dem(a),
        BenchWhat::Pour(a) => pour(a),
    }
}

const D: f64 = 0.002;

fn bed_scene(dim: u8, n: usize) -> Result<Scene> {
    // Lattice: side^dim ≥ n in a cube (3D) / square (2D), filled bottom up.
    let per = if dim == 3 {
        ((n as f64).cbrt().ceil() as usize).max(1)
    } else {
        ((n as f64).sqrt().ceil() as usize).max(1)
    };
    let side = per as f64 * D;
    let toml = format!(
        "name = \"bench-bed\"\ndimension = {dim}\n[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [{side}, {ymax}, {zmax}]\n\
         [[materials]]\nname = \"glass\"\ndensity = 2500.0\nyoungs_modulus = 1e7\npoisson_ratio = 0.25\n\
         [[pairs]]\nmaterials = [\"glass\", \"glass\"]\nrestitution = 0.5\nfriction = 0.5\nrolling_friction = 0.2\nrolling_model = \"cdt\"\n\
         [[species]]\nname = \"a\"\ndiameter = {D}\nmaterial = \"glass\"\n\
         [[walls]]\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\nmaterial = \"glass\"\n\
         [[walls]]\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [1.0, 0.0, 0.0]\nmaterial = \"glass\"\n\
         [[walls]]\nkind = \"plane\"\npoint = [{side}, 0.0, 0.0]\nnormal = [-1.0, 0.0, 0.0]\nmaterial = \"glass\"\n\
         [[particles]]\nspecies = \"a\"\nposition = [{r}, {ypos}, {r}]\n\
         [run]\ntime_step_fraction = 0.2\nduration = 1.0\n",
        r = 0.5 * D,
        ypos = if dim == 3 { 0.5 * D } else { D },
        ymax = if dim == 3 { side } else { 2.0 * D },
        zmax = 2.0 * side + D,
    );
    let mut scene = load_str(&toml, "bench bed", &[])?;
    if dim == 3 {
        for (p, n) in [
            ([0.0; 3], [0.0, 1.0, 0.0]),
            ([0.0, side, 0.0], [0.0, -1.0, 0.0]),
        ] {
            scene.walls.push(crate::scene::Wall::Plane {
                name: None,
                point: p,
                normal: n,
                material: "glass".into(),
                velocity: None,
            });
        }
    }
    let y_plane = scene.plane_y();
    let r = 0.5 * D;
    // Added after validation (its pairwise overlap check is O(N²)); the lattice touches
    // but does not overlap.
    scene.particles = (0..n)
        .map(|k| {
            let (ix, iy, iz) = if dim == 3 {
                (k % per, (k / per) % per, k / (per * per))
            } else {
                (k % per, 0, k / per)
            };
            InitialParticle {
                species: "a".into(),
                position: [
                    r + ix as f64 * D,
                    if dim == 3 { r + iy as f64 * D } else { y_plane },
                    r + iz as f64 * D,
                ],
                velocity: [0.0; 3],
                omega: [0.0; 3],
            }
        })
        .collect();
    Ok(scene)
}

/// A stage-time object (`Timers::as_json`) as "integrate 1.2, pairs 3.4".
fn stages_text(s: &serde_json::Value) -> String {
    s.as_object()
        .map(|o| {
            o.iter()
                .map(|(k, v)| {
                    format!(
                        "{} {:.2}",
                        k.trim_end_matches("_s"),
                        v.as_f64().unwrap_or(0.0)
                    )
                })
                .collect::<Vec<_>>()
                .join(", ")
        })
        .unwrap_or_default()
}

/// One measurement: particle-steps per second, bytes per particle, pairs in the list and
/// touching per particle, list rebuilds during the timed steps.
struct Measured {
    rate: f64,
    bytes: f64,
    pairs: f64,
    touching: f64,
    rebuilds: u64,
    stages: String,
}

fn measure<Dm: Dim>(
    scene: &Scene,
    threads: usize,
    settle: u64,
    steps: u64,
    reps: usize,
) -> Result<Measured> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Run(format!("thread pool: {e}")))?;
    pool.install(|| {
        let (mut wall, mut psteps, mut rebuilds) = (0.0, 0u64, 0u64);
        let mut last = None;
        for _ in 0..reps.max(1) {
            let mut sim = Sim::<Dm>::new(scene)?;
            sim.run_steps(settle)?;
            let (p0, r0) = (sim.particle_steps(), sim.rebuilds());
            sim.timers = Default::default();
            let t0 = Instant::now();
            sim.run_steps(steps)?;
            wall += t0.elapsed().as_secs_f64();
            psteps += sim.particle_steps() - p0;
            rebuilds += sim.rebuilds() - r0;
            last = Some(sim);
        }
        let sim = last.expect("at least one run");
        let n = sim.len().max(1) as f64;
        Ok(Measured {
            rate: psteps as f64 / wall,
            bytes: sim.bytes_per_particle(),
            pairs: sim.pair_count() as f64 / n,
            touching: sim.touching_count() as f64 / n,
            rebuilds,
            stages: stages_text(&sim.timers.as_json()),
        })
    })
}

fn dem(a: DemBenchArgs) -> Result<()> {
    if a.threads.is_empty() || a.threads.contains(&0) {
        return Err(Error::Input(
            "--threads: give one or more counts, each at least 1".into(),
        ));
    }
    if let Some(&d) = a.dims.iter().find(|&&d| d != 2 && d != 3) {
        return Err(Error::Input(format!("--dims {d}: must be 2 or 3")));
    }
    if a.sizes.contains(&0) {
        return Err(Error::Input("--sizes: each size must be at least 1".into()));
    }
    println!(
        "native DEM cost on settled beds (glass, E = 1e7 Pa; random: relative-ω CDT μr 0.3, lattice: CDT μr 0.2); {} logical CPUs",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    );
    println!(
        "bed      mix     dim  particles  threads  steps  µs/p-step  ratio-to-1st  pairs/p  touching/p  rebuilds  bytes/p  stages of the last run (s)"
    );
    for &bed in &a.beds {
        let mixes: &[Mix] = if bed == Bed::Lattice {
            &[Mix::Mono]
        } else {
            &a.mixes
        };
        for &mix in mixes {
            for &dim in &a.dims {
                let comp = match mix {
                    Mix::Mono => Composition::Mono,
                    Mix::Binary => Composition::Binary,
                };
                // One tile per (mix, dim), poured once and reused for every size.
                let tile = if bed == Bed::Random {
                    let largest = a.sizes.iter().copied().max().unwrap_or(TILE);
                    let t0 = Instant::now();
                    let t = settled_tile(dim, TILE.min(largest), comp, 1)?;
                    eprintln!(
                        "  tile ({dim}D, {mix:?}): {} particles, {:.1} × {:.1} mm, {:.1} mm high, settled in {:.2} s simulated (99 % slower than {:.1e} m/s), {:.0} s wall",
                        t.particles.len(),
                        1e3 * t.width[0],
                        1e3 * t.width[1],
                        1e3 * t.height,
                        t.settle_time,
                        t.v99,
                        t0.elapsed().as_secs_f64()
                    );
                    Some(t)
                } else {
                    None
                };
                let mut first = None;
                for &n in &a.sizes {
                    let scene = match &tile {
                        Some(t) if n < t.particles.len() => {
                            // A bed smaller than a tile is poured on its own.
                            let small = settled_tile(dim, n, comp, 1)?;
                            tiled_bed(dim, n, &small)?.0
                        }
                        Some(t) => tiled_bed(dim, n, t)?.0,
                        None => bed_scene(dim, n)?,
                    };
                    let count = scene.particles.len();
                    let steps = a.steps.max(1);
                    let reps = (4e6 / (count as f64 * steps as f64)).ceil().max(1.0) as usize;
                    for &t in &a.threads {
                        let m = if dim == 3 {
                            measure::<D3>(&scene, t, a.settle, steps, reps)?
                        } else {
                            measure::<D2>(&scene, t, a.settle, steps, reps)?
                        };
                        let us = 1e6 / m.rate;
                        let base = *first.get_or_insert(us);
                        println!(
                            "{:<8} {:<7} {dim:>3}  {count:>9}  {t:>7}  {:>5}  {us:>9.4}  {:>12.3}  {:>7.2}  {:>10.2}  {:>8}  {:>7.0}  {}",
                            format!("{bed:?}").to_lowercase(),
                            format!("{mix:?}").to_lowercase(),
                            format!("{reps}×{steps}"),
                            us / base,
                            m.pairs,
                            m.touching,
                            m.rebuilds,
                            m.bytes,
                            m.stages
                        );
                    }
                }
            }
        }
    }
    Ok(())
}

/// One timed pour.
#[derive(Debug, Clone)]
struct PourRun {
    rep: usize,
    engine: Engine,
    threads: usize,
    skin: f64,
    particles: usize,
    particle_steps: f64,
    wall_s: f64,
    us_per_particle_step: f64,
    bytes_per_particle: Option<f64>,
    bytes_parts: Option<serde_json::Value>,
    stages: Option<serde_json::Value>,
    rebuilds: Option<u64>,
    /// Cores kept busy by other processes during the run, and the host's steal fraction.
    others: Option<(f64, f64)>,
}

/// What the machine did during a run besides this process (Linux: `/proc/stat` and
/// `/proc/self/stat`, both in clock ticks): busy and stolen ticks of all CPUs, all ticks,
/// and this process's own CPU ticks, its waited-for children (the external codes)
/// included. The shared VMs heapseg is benchmarked on run other jobs and lose time to
/// their host (steal), so a speed figure states both.
#[derive(Debug, Clone, Copy, PartialEq)]
struct CpuTicks {
    busy: u64,
    steal: u64,
    total: u64,
    own: u64,
}

/// The first (`cpu`) line of `/proc/stat` and the fields of `/proc/self/stat`.
fn parse_cpu_ticks(stat: &str, self_stat: &str) -> Option<CpuTicks> {
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    let v: Vec<u64> = line
        .split_whitespace()
        .skip(1)
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    // user nice system idle iowait irq softirq steal (guest time is inside user)
    if v.len() < 8 {
        return None;
    }
    let (idle, iowait, steal) = (v[3], v[4], v[7]);
    let total: u64 = v[..8].iter().sum();
    let busy = total - idle - iowait - steal;
    // after the command name in parentheses (which may hold spaces): fields 3.. ; utime,
    // stime, cutime, cstime are fields 14–17
    let rest = &self_stat[self_stat.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |k: usize| f.get(k - 3)?.parse::<i64>().ok();
    let own = tick(14)? + tick(15)? + tick(16)? + tick(17)?;
    Some(CpuTicks {
        busy,
        steal,
        total,
        own: own.max(0) as u64,
    })
}

fn cpu_ticks() -> Option<CpuTicks> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let me = std::fs::read_to_string("/proc/self/stat").ok()?;
    parse_cpu_ticks(&stat, &me)
}

/// Between two samples on `cpus` CPUs: the cores that other processes kept busy on
/// average, and the fraction of all CPU time the host stole.
fn other_load(a: CpuTicks, b: CpuTicks, cpus: usize) -> Option<(f64, f64)> {
    let total = b.total.checked_sub(a.total)?;
    if total == 0 {
        return None;
    }
    let busy = b.busy.saturating_sub(a.busy);
    let own = b.own.saturating_sub(a.own);
    let others = busy.saturating_sub(own) as f64 / total as f64 * cpus as f64;
    let steal = b.steal.saturating_sub(a.steal) as f64 / total as f64;
    Some((others, steal))
}

/// Above these (other processes' cores, steal fraction) `bench pour` says the machine was
/// busy.
const BUSY_CORES: f64 = 0.25;
const BUSY_STEAL: f64 = 0.05;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn pour(a: PourBenchArgs) -> Result<()> {
    if a.threads.is_empty() || a.threads.contains(&0) {
        return Err(Error::Input(
            "--threads: give one or more counts, each at least 1".into(),
        ));
    }
    if a.reps == 0 {
        return Err(Error::Input("--reps: must be at least 1".into()));
    }
    if a.skins.is_empty() || a.skins.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(Error::Input(
            "--skins: give one or more positive fractions of the smallest diameter".into(),
        ));
    }
    let mut engines = Vec::new();
    for &e in &a.engines {
        if e == Engine::Yade {
            return Err(Error::Input(
                "--engines: bench pour compares native and liggghts (yade is a Python-driven code; its speed is not a like-for-like figure)".into(),
            ));
        }
        if !e.available() {
            println!("note: {} is not installed; skipped", e.name());
            continue;
        }
        if !engines.contains(&e) {
            engines.push(e);
        }
    }
    let ov = crate::scene::parse_overrides(&a.set)?;
    let base = crate::scene::load_any(&a.scene, &ov)?;
    let tmp = tempfile::tempdir().map_err(|e| Error::io(std::env::temp_dir(), e))?;
    let cpus = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    println!(
        "bench pour: scene {} ({cpus} logical CPUs); µs per particle-step, lower is faster; others: cores kept busy by other processes during the run, steal: CPU time the host took",
        base.name,
    );
    println!(
        "rep  engine    threads  skin   particles  particle-steps  wall_s   µs/p-step  bytes/p  rebuilds  others  steal  stages (s)"
    );
    let mut runs: Vec<PourRun> = Vec::new();
    for rep in 0..a.reps {
        for &skin in &a.skins {
            let mut scene = base.clone();
            scene.run.skin = Some(skin);
            if let Some(d) = a.duration {
                scene.run.duration = d;
            }
            for &engine in &engines {
                let threads: Vec<usize> = if engine == Engine::Native {
                    a.threads.clone()
                } else {
                    vec![1]
                };
                for t in threads {
                    let dir = tmp
                        .path()
                        .join(format!("{}-{rep}-{t}-{skin}", engine.name()));
                    let mut opts = RunOptions::new(&dir);
                    opts.vtk = false;
                    opts.threads = Some(t);
                    opts.ranks = Some(1);
                    let before = cpu_ticks();
                    let r = engine.run(&scene, &opts)?;
                    let others = before
                        .zip(cpu_ticks())
                        .and_then(|(b0, b1)| other_load(b0, b1, cpus));
                    let m = &r.metrics;
                    let ps = m.particle_steps_per_s * m.wall_time_s;
                    let run = PourRun {
                        rep,
                        engine,
                        threads: t,
                        skin,
                        particles: m.particles,
                        particle_steps: ps,
                        wall_s: m.wall_time_s,
                        us_per_particle_step: 1e6 / m.particle_steps_per_s.max(1e-30),
                        bytes_per_particle: m
                            .extra
                            .get("bytes_per_particle")
                            .and_then(|v| v.as_f64()),
                        bytes_parts: m.extra.get("bytes_per_particle_parts").cloned(),
                        stages: m.extra.get("stage_times").cloned(),
                        rebuilds: m.extra.get("rebuilds").and_then(|v| v.as_u64()),
                        others,
                    };
                    let stages = run.stages.as_ref().map(stages_text).unwrap_or_default();
                    let (others_text, steal_text) = match run.others {
                        Some((o, st)) => (format!("{o:.2}"), format!("{:.1}%", 100.0 * st)),
                        None => ("-".into(), "-".into()),
                    };
                    println!(
                        "{:>3}  {:<8}  {:>7}  {:<5}  {:>9}  {:>14.4e}  {:>7.2}  {:>9.4}  {:>7}  {:>8}  {:>6}  {:>5}  {}",
                        rep,
                        engine.name(),
                        t,
                        skin,
                        run.particles,
                        run.particle_steps,
                        run.wall_s,
                        run.us_per_particle_step,
                        run.bytes_per_particle
                            .map(|b| format!("{b:.0}"))
                            .unwrap_or_else(|| "-".into()),
                        run.rebuilds
                            .map(|b| b.to_string())
                            .unwrap_or_else(|| "-".into()),
                        others_text,
                        steal_text,
                        stages
                    );
                    runs.push(run);
                }
            }
        }
    }
    // Summary: each code at its fastest skin (median over repetitions), 1 thread / 1 rank.
    let best_skin = |engine: Engine, threads: usize| -> Option<(f64, f64)> {
        a.skins
            .iter()
            .filter_map(|&s| {
                let mut v: Vec<f64> = runs
                    .iter()
                    .filter(|r| r.engine == engine && r.threads == threads && r.skin == s)
                    .map(|r| r.us_per_particle_step)
                    .collect();
                (!v.is_empty()).then(|| (s, median(&mut v)))
            })
            .min_by(|x, y| x.1.total_cmp(&y.1))
    };
    let per_rep = |engine: Engine, threads: usize, skin: f64, rep: usize| {
        runs.iter()
            .find(|r| r.engine == engine && r.threads == threads && r.skin == skin && r.rep == rep)
            .map(|r| r.us_per_particle_step)
    };
    println!();
    let t1 = a.threads[0];
    let nat = best_skin(Engine::Native, t1);
    if let Some((s, us)) = nat {
        println!("native   {t1} thread(s): fastest skin {s}, median {us:.4} µs/particle-step");
    }
    let lig = best_skin(Engine::Liggghts, 1);
    if let Some((s, us)) = lig {
        println!("liggghts 1 rank:     fastest skin {s}, median {us:.4} µs/particle-step");
    }
    if let (Some((sn, _)), Some((sl, _))) = (nat, lig) {
        let mut ratios: Vec<f64> = (0..a.reps)
            .filter_map(|k| {
                Some(per_rep(Engine::Liggghts, 1, sl, k)? / per_rep(Engine::Native, t1, sn, k)?)
            })
            .collect();
        let (lo, hi) = (
            ratios.iter().copied().fold(f64::INFINITY, f64::min),
            ratios.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        println!(
            "speed ratio LIGGGHTS time / native time ({t1} thread vs 1 rank), per repetition: median {:.2}, range {:.2}–{:.2} ({} repetitions)",
            median(&mut ratios),
            lo,
            hi,
            a.reps
        );
    }
    // Where the native bytes go (the last native run: a full pour's final state).
    if let Some(parts) = runs
        .iter()
        .rev()
        .filter(|r| r.engine == Engine::Native)
        .find_map(|r| r.bytes_parts.as_ref()?.as_object())
    {
        let text: Vec<String> = parts
            .iter()
            .filter_map(|(k, v)| Some(format!("{k} {:.1}", v.as_f64()?)))
            .collect();
        println!("native bytes per particle by part: {}", text.join(", "));
    }
    if let (Some((sn, _)), Some(&t2)) = (nat, a.threads.get(1)) {
        let mut sp: Vec<f64> = (0..a.reps)
            .filter_map(|k| {
                Some(per_rep(Engine::Native, t1, sn, k)? / per_rep(Engine::Native, t2, sn, k)?)
            })
            .collect();
        println!(
            "native speed-up {t2} threads over {t1}: median {:.2} ({} repetitions, skin {sn})",
            median(&mut sp),
            a.reps
        );
    }
    let others: Vec<f64> = runs.iter().filter_map(|r| Some(r.others?.0)).collect();
    let steal: Vec<f64> = runs.iter().filter_map(|r| Some(r.others?.1)).collect();
    if !others.is_empty() {
        let hi = others.iter().copied().fold(0.0, f64::max);
        let st = steal.iter().copied().fold(0.0, f64::max);
        println!(
            "the machine besides this bench: other processes up to {hi:.2} cores, host steal up to {:.1} % of CPU time",
            100.0 * st
        );
        if hi > BUSY_CORES || st > BUSY_STEAL {
            println!(
                "note: the machine was busy during some runs; the ratios within a repetition still compare (its runs ran one after the other), the absolute µs per particle-step and the thread speed-up do not"
            );
        }
    }
    if let Some(dir) = &a.out {
        crate::output::ensure_dir(dir)?;
        let mut text = String::from(
            "rep,engine,threads,skin,particles,particle_steps,wall_s,us_per_particle_step,bytes_per_particle,rebuilds,other_cores,steal_fraction\n",
        );
        for r in &runs {
            text.push_str(&format!(
                "{},{},{},{},{},{:.6e},{:.4},{:.6},{},{},{},{}\n",
                r.rep,
                r.engine.name(),
                r.threads,
                r.skin,
                r.particles,
                r.particle_steps,
                r.wall_s,
                r.us_per_particle_step,
                r.bytes_per_particle
                    .map(|b| format!("{b:.1}"))
                    .unwrap_or_default(),
                r.rebuilds.map(|b| b.to_string()).unwrap_or_default(),
                r.others.map(|o| format!("{:.3}", o.0)).unwrap_or_default(),
                r.others.map(|o| format!("{:.4}", o.1)).unwrap_or_default()
            ));
        }
        crate::atomic::write_atomic(dir.join("bench-pour.csv"), text.as_bytes())?;
        println!("wrote {}", dir.join("bench-pour.csv").display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const STAT0: &str = "cpu  1000 10 500 8000 100 5 5 40 0 0\ncpu0 500 5 250 4000 50 2 3 20 0 0\n";
    const STAT1: &str = "cpu  1600 10 600 8200 100 5 5 80 0 0\ncpu0 800 5 300 4100 50 2 3 40 0 0\n";
    // pid (comm with spaces) state ppid ... utime stime cutime cstime at fields 14-17
    const SELF0: &str = "42 (heap seg) R 1 42 42 0 -1 4194304 100 0 0 0 200 50 30 20 20 0 3 0 1000";
    const SELF1: &str =
        "42 (heap seg) R 1 42 42 0 -1 4194304 100 0 0 0 500 100 30 20 20 0 3 0 1000";

    /// The ticks are read past a command name with spaces and parentheses, and the load
    /// of others is the busy time less this process's, in cores over the interval.
    #[test]
    fn other_processes_load_and_steal_come_from_proc() {
        let a = parse_cpu_ticks(STAT0, SELF0).unwrap();
        assert_eq!(a.total, 1000 + 10 + 500 + 8000 + 100 + 5 + 5 + 40);
        assert_eq!(a.busy, 1000 + 10 + 500 + 5 + 5);
        assert_eq!((a.steal, a.own), (40, 200 + 50 + 30 + 20));
        let b = parse_cpu_ticks(STAT1, SELF1).unwrap();
        // 940 ticks in all on 2 CPUs (470 ticks of wall each); busy 700, own 350
        let (others, steal) = other_load(a, b, 2).unwrap();
        assert!((others - 350.0 / 940.0 * 2.0).abs() < 1e-12, "{others}");
        assert!((steal - 40.0 / 940.0).abs() < 1e-12, "{steal}");
        // nothing elapsed, or garbage: no figure rather than a wrong one
        assert_eq!(other_load(a, a, 2), None);
        assert_eq!(parse_cpu_ticks("intr 5\n", SELF0), None);
        assert_eq!(parse_cpu_ticks(STAT0, "42 (x) R 1"), None);
    }

    /// On Linux the live reading works and this process's own time counts as its own.
    #[test]
    #[cfg(target_os = "linux")]
    fn the_live_reading_parses() {
        let a = cpu_ticks().expect("/proc/stat and /proc/self/stat");
        assert!(a.total > 0 && a.busy <= a.total);
    }
}
