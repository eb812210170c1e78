//! `heapseg bench dem`: native DEM throughput (particle-steps per second) on settled beds,
//! 3D and planar, at several thread counts, with the ratios and the bytes per particle.
//! Prints figures; asserts nothing about time.
//!
//! A bed is a lattice of touching glass spheres (E = 1e7 Pa, e = 0.5, μ = 0.5, CDT
//! μr = 0.2) in a box under gravity — a simple cubic stack in 3D, a square stack in the
//! planar model — settled for `--settle` steps before the timed `--steps` steps, so it has
//! about the coordination of a resting bed (six contacts in 3D, four in 2D).

use crate::dem::Sim;
use crate::error::{Error, Result};
use crate::math::{D2, D3, Dim};
use crate::scene::{InitialParticle, Scene, load_str};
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
}

#[derive(Debug, clap::Args)]
pub struct DemBenchArgs {
    /// Bed sizes (particles), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "10000,100000")]
    pub sizes: Vec<usize>,
    /// Dimensions to run (3 and/or 2), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "3,2")]
    pub dims: Vec<u8>,
    /// Thread counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub threads: Vec<usize>,
    /// Timed steps per measurement (default: about 2e7 particle-steps, at least 20).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Untimed settling steps before each measurement.
    #[arg(long, default_value_t = 200)]
    pub settle: u64,
}

pub fn run(args: BenchArgs) -> Result<()> {
    match args.what {
        BenchWhat::Dem(a) => dem(a),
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

fn measure<Dm: Dim>(scene: &Scene, threads: usize, settle: u64, steps: u64) -> Result<(f64, f64)> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Run(format!("thread pool: {e}")))?;
    pool.install(|| {
        let mut sim = Sim::<Dm>::new(scene)?;
        for _ in 0..settle {
            sim.step()?;
        }
        let p0 = sim.particle_steps();
        let t0 = Instant::now();
        for _ in 0..steps {
            sim.step()?;
        }
        let wall = t0.elapsed().as_secs_f64();
        Ok((
            (sim.particle_steps() - p0) as f64 / wall,
            sim.bytes_per_particle(),
        ))
    })
}

fn dem(a: DemBenchArgs) -> Result<()> {
    if a.threads.contains(&0) {
        return Err(Error::Input(
            "--threads: each count must be at least 1".into(),
        ));
    }
    println!(
        "native DEM throughput on settled lattice beds (d = 2 mm glass, E = 1e7 Pa, CDT); {} logical CPUs",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    );
    println!("dim  particles  threads  steps  particle-steps/s  ratio-to-1st  bytes/particle");
    for &dim in &a.dims {
        if dim != 2 && dim != 3 {
            return Err(Error::Input(format!("--dims {dim}: must be 2 or 3")));
        }
        for &n in &a.sizes {
            let scene = bed_scene(dim, n)?;
            let steps = a.steps.unwrap_or(((2e7 / n as f64) as u64).max(20));
            let mut first = None;
            for &t in &a.threads {
                let (rate, bytes) = if dim == 3 {
                    measure::<D3>(&scene, t, a.settle, steps)?
                } else {
                    measure::<D2>(&scene, t, a.settle, steps)?
                };
                let base = *first.get_or_insert(rate);
                println!(
                    "{dim:>3}  {n:>9}  {t:>7}  {steps:>5}  {rate:>16.4e}  {:>12.3}  {bytes:>14.0}",
                    rate / base
                );
            }
        }
    }
    Ok(())
}
