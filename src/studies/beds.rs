//! Settled random beds for `heapseg bench dem` (issue 13: "cost per particle-step flat
//! from 1e3 to 1e6 particles, settled random beds, not lattices").
//!
//! A lattice has no rebuilds, perfect index order and exactly six (3D) or four (planar)
//! contacts per particle; a heap has none of that. A bed here is built in two steps:
//!
//! 1. **A tile is poured.** Spheres (2 mm, or 2 mm and 0.667 mm at 30 % fines by volume —
//!    the report's size ratio φ_d = 3) are placed at random without overlap (random
//!    sequential addition, largest first) in a square column (3D) or a strip (planar)
//!    about twice as tall as the settled bed, then fall under gravity in a box of glass
//!    walls until 99 % of the spheres move slower than 5 mm/s (a few fines rattle in the
//!    pores of a binary bed long after) or 1 s has passed. The
//!    footprint is chosen so that the settled bed is about as high as it is wide.
//! 2. **Tiles are laid side by side** (a k_x × k_y grid in 3D, a row in the planar model)
//!    to reach the size asked for, inside one box. Each tile's spheres rested against the
//!    tile's walls, at least a radius from them, so neighbouring tiles touch across the
//!    seam without overlapping. A bed of k tiles has k × (tile count) particles; tiles
//!    hold `TILE` particles (fewer for a smaller bed), so the sizes are near, not at, the
//!    ones asked for.
//!
//! The contact model is the pour benchmark's (`bench-pour`): glass, E = 1e7 Pa, e = 0.5,
//! μ = 0.5, relative-ω CDT with μr = 0.3, time step 0.2 of the critical one. Positions
//! are a function of the seed only, so a bed is the same on every machine and thread count.

use crate::dem::Sim;
use crate::error::{Error, Result};
use crate::math::{D2, D3, Dim};
use crate::scene::{InitialParticle, Scene, load_str};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Particles per tile.
pub const TILE: usize = 2500;
/// Coarse diameter, m.
pub const D_COARSE: f64 = 0.002;
/// Fine diameter, m (size ratio 3).
pub const D_FINE: f64 = D_COARSE / 3.0;
/// Fines' share of the solid volume in a binary bed.
pub const FINE_VOLUME: f64 = 0.3;

/// A bed's composition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Composition {
    Mono,
    Binary,
}

/// A settled tile: its particles (species 0 coarse, 1 fine; 3D positions) and its
/// footprint (x width, y width; the planar y width is the scene's).
#[derive(Debug, Clone)]
pub struct Tile {
    pub particles: Vec<(u32, [f64; 3])>,
    pub width: [f64; 2],
    pub height: f64,
    /// Simulated time the pour took to settle, s, and the 99th percentile of the speeds
    /// left, m/s.
    pub settle_time: f64,
    pub v99: f64,
}

fn box_toml(dim: u8, lx: f64, ly: f64, lz: f64) -> String {
    let mut walls = vec![
        ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
        ([lx, 0.0, 0.0], [-1.0, 0.0, 0.0]),
    ];
    if dim == 3 {
        walls.push(([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]));
        walls.push(([0.0, ly, 0.0], [0.0, -1.0, 0.0]));
    }
    let mut t = format!(
        "name = \"bench-bed\"\ndimension = {dim}\n[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [{lx}, {ly}, {lz}]\n\
         [[materials]]\nname = \"glass\"\ndensity = 2500.0\nyoungs_modulus = 1e7\npoisson_ratio = 0.25\n\
         [[pairs]]\nmaterials = [\"glass\", \"glass\"]\nrestitution = 0.5\nfriction = 0.5\nrolling_friction = 0.3\nrolling_model = \"cdt-relative\"\n\
         [[species]]\nname = \"coarse\"\ndiameter = {D_COARSE}\nmaterial = \"glass\"\n\
         [[species]]\nname = \"fine\"\ndiameter = {D_FINE}\nmaterial = \"glass\"\n"
    );
    for (p, n) in walls {
        t += &format!(
            "[[walls]]\nkind = \"plane\"\npoint = [{}, {}, {}]\nnormal = [{}, {}, {}]\nmaterial = \"glass\"\n",
            p[0], p[1], p[2], n[0], n[1], n[2]
        );
    }
    // One placeholder particle: validation wants something to simulate; the bed's
    // particles are set after validation (its pairwise overlap check is O(N²)).
    t += &format!(
        "[[particles]]\nspecies = \"coarse\"\nposition = [{r}, {y}, {r}]\n[run]\ntime_step_fraction = 0.2\nduration = 1.0\n",
        r = 0.5 * D_COARSE,
        y = if dim == 3 { 0.5 * D_COARSE } else { 0.5 * ly },
    );
    t
}

/// The box scene of a bed `lx × ly × lz` holding `particles`.
pub fn bed_scene(
    dim: u8,
    lx: f64,
    ly: f64,
    lz: f64,
    particles: &[(u32, [f64; 3])],
) -> Result<Scene> {
    if dim != 2 && dim != 3 {
        return Err(Error::Input(format!("bed dimension {dim}: must be 2 or 3")));
    }
    let mut scene = load_str(&box_toml(dim, lx, ly, lz), "bench bed", &[])?;
    scene.particles = particles
        .iter()
        .map(|&(s, x)| InitialParticle {
            species: if s == 0 { "coarse" } else { "fine" }.into(),
            position: x,
            velocity: [0.0; 3],
            omega: [0.0; 3],
        })
        .collect();
    Ok(scene)
}

/// Numbers of (coarse, fine) spheres in a bed of about `n`.
pub fn counts(n: usize, comp: Composition) -> (usize, usize) {
    match comp {
        Composition::Mono => (n, 0),
        Composition::Binary => {
            // n_f / n_c = (φ / (1 − φ)) (d_c / d_f)³.
            let ratio = FINE_VOLUME / (1.0 - FINE_VOLUME) * 27.0;
            let nc = ((n as f64 / (1.0 + ratio)).round() as usize).max(1);
            (nc, n.saturating_sub(nc))
        }
    }
}

/// Random sequential addition of spheres (largest first) in `[0, w0] × [0, w1] × [0, h]`
/// (planar: `w1` unused, centres at `y`), none overlapping another or a wall.
fn place(
    dim: u8,
    n: (usize, usize),
    w: [f64; 2],
    h: f64,
    y_plane: f64,
    rng: &mut ChaCha8Rng,
) -> Option<Vec<(u32, [f64; 3])>> {
    let cell = D_COARSE;
    let nx = (w[0] / cell).ceil() as usize + 1;
    let ny = if dim == 3 {
        (w[1] / cell).ceil() as usize + 1
    } else {
        1
    };
    let nz = (h / cell).ceil() as usize + 1;
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); nx * ny * nz];
    let at = |x: &[f64; 3]| -> [usize; 3] {
        [
            ((x[0] / cell) as usize).min(nx - 1),
            if dim == 3 {
                ((x[1] / cell) as usize).min(ny - 1)
            } else {
                0
            },
            ((x[2] / cell) as usize).min(nz - 1),
        ]
    };
    let mut out: Vec<(u32, [f64; 3])> = Vec::with_capacity(n.0 + n.1);
    for (species, count, d) in [(0u32, n.0, D_COARSE), (1, n.1, D_FINE)] {
        let r = 0.5 * d;
        for _ in 0..count {
            let mut placed = false;
            for _attempt in 0..2000 {
                let x = [
                    rng.random_range(r..w[0] - r),
                    if dim == 3 {
                        rng.random_range(r..w[1] - r)
                    } else {
                        y_plane
                    },
                    rng.random_range(r..h - r),
                ];
                let c = at(&x);
                let mut free = true;
                'search: for cx in c[0].saturating_sub(1)..=(c[0] + 1).min(nx - 1) {
                    for cy in c[1].saturating_sub(1)..=(c[1] + 1).min(ny - 1) {
                        for cz in c[2].saturating_sub(1)..=(c[2] + 1).min(nz - 1) {
                            for &k in &grid[(cx * ny + cy) * nz + cz] {
                                let (s2, y) = out[k as usize];
                                let r2 = if s2 == 0 {
                                    0.5 * D_COARSE
                                } else {
                                    0.5 * D_FINE
                                };
                                let d2: f64 = (0..3).map(|a| (x[a] - y[a]).powi(2)).sum();
                                if d2 < (r + r2) * (r + r2) {
                                    free = false;
                                    break 'search;
                                }
                            }
                        }
                    }
                }
                if free {
                    grid[(c[0] * ny + c[1]) * nz + c[2]].push(out.len() as u32);
                    out.push((species, x));
                    placed = true;
                    break;
                }
            }
            if !placed {
                return None;
            }
        }
    }
    Some(out)
}

/// Pour and settle one tile of `n` particles (see the module docs).
pub fn settled_tile(dim: u8, n: usize, comp: Composition, seed: u64) -> Result<Tile> {
    let (nc, nf) = counts(n, comp);
    let vol = |d: f64| {
        if dim == 3 {
            std::f64::consts::PI / 6.0 * d * d * d
        } else {
            std::f64::consts::PI / 4.0 * d * d
        }
    };
    let solid = nc as f64 * vol(D_COARSE) + nf as f64 * vol(D_FINE);
    // Settled: ~0.6 of space filled (3D), ~0.8 of the plane (planar discs' cross-sections).
    let (settled, loose) = if dim == 3 { (0.6, 0.3) } else { (0.8, 0.45) };
    let (w, ly) = if dim == 3 {
        let side = (solid / settled).cbrt().max(4.0 * D_COARSE);
        ([side, side], side)
    } else {
        let side = (solid / settled).sqrt().max(4.0 * D_COARSE);
        ([side, 0.0], 2.0 * D_COARSE)
    };
    let footprint = if dim == 3 { w[0] * w[1] } else { w[0] };
    let mut h = solid / (loose * footprint);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let y_plane = 0.5 * ly;
    let particles = loop {
        if let Some(p) = place(dim, (nc, nf), w, h, y_plane, &mut rng) {
            break p;
        }
        h *= 1.25;
    };
    let top = h + D_COARSE;
    let scene = bed_scene(dim, w[0], ly, top, &particles)?;
    let (frame, settle_time, v_max) = if dim == 3 {
        settle::<D3>(&scene)?
    } else {
        settle::<D2>(&scene)?
    };
    let height = frame
        .particles
        .iter()
        .map(|p| p.position[2] + p.radius)
        .fold(0.0, f64::max);
    Ok(Tile {
        particles: frame
            .particles
            .iter()
            .map(|p| (p.species, p.position))
            .collect(),
        width: [w[0], ly],
        height,
        settle_time,
        v99: v_max,
    })
}

fn settle<Dm: Dim>(scene: &Scene) -> Result<(crate::frame::Frame, f64, f64)> {
    let mut sim = Sim::<Dm>::new(scene)?;
    // The speed below which 99 % of the spheres move (a few fines rattle in the pores
    // of a binary bed long after the rest has stopped).
    let v99 = |sim: &Sim<Dm>| {
        let mut v: Vec<f64> = sim
            .frame()
            .particles
            .iter()
            .map(|p| p.velocity.iter().map(|v| v * v).sum::<f64>().sqrt())
            .collect();
        v.sort_by(f64::total_cmp);
        v.get((v.len() * 99) / 100).copied().unwrap_or(0.0)
    };
    // Settled: 99 % of the spheres slower than 5 mm/s after the first 0.1 s, or 1 s.
    loop {
        let t = sim.time() + 0.02;
        sim.run_until(t)?;
        let v = v99(&sim);
        if (sim.time() > 0.1 && v < 5e-3) || sim.time() >= 1.0 {
            return Ok((sim.frame(), sim.time(), v));
        }
    }
}

/// A bed of about `n` particles: `tile` laid `k` times side by side (module docs). Returns
/// the scene and the number of tiles.
pub fn tiled_bed(dim: u8, n: usize, tile: &Tile) -> Result<(Scene, usize)> {
    let per = tile.particles.len().max(1);
    let k = ((n as f64 / per as f64).round() as usize).max(1);
    let (kx, ky) = if dim == 3 {
        let ky = (k as f64).sqrt().floor().max(1.0) as usize;
        (k.div_ceil(ky), ky)
    } else {
        (k, 1)
    };
    let mut all = Vec::with_capacity(kx * ky * per);
    for ix in 0..kx {
        for iy in 0..ky {
            if all.len() >= k * per {
                break;
            }
            for &(s, x) in &tile.particles {
                let y = if dim == 3 {
                    x[1] + iy as f64 * tile.width[1]
                } else {
                    x[1]
                };
                all.push((s, [x[0] + ix as f64 * tile.width[0], y, x[2]]));
            }
        }
    }
    let ly = if dim == 3 {
        ky as f64 * tile.width[1]
    } else {
        tile.width[1]
    };
    let scene = bed_scene(
        dim,
        kx as f64 * tile.width[0],
        ly,
        tile.height + 2.0 * D_COARSE,
        &all,
    )?;
    Ok((scene, k))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binary_counts_hold_the_fine_volume_fraction() {
        let (nc, nf) = counts(12_570, Composition::Binary);
        let v = nf as f64 / 27.0 / (nf as f64 / 27.0 + nc as f64);
        assert!((v - FINE_VOLUME).abs() < 0.01, "fine volume fraction {v}");
        assert_eq!(counts(10, Composition::Mono), (10, 0));
    }

    #[test]
    fn placement_leaves_no_overlap() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let w = [0.012, 0.012];
        let p = place(3, (60, 400), w, 0.03, 0.0, &mut rng).expect("room enough");
        for (a, &(sa, xa)) in p.iter().enumerate() {
            let ra = if sa == 0 {
                0.5 * D_COARSE
            } else {
                0.5 * D_FINE
            };
            for d in 0..2 {
                assert!(xa[d] >= ra && xa[d] <= w[d] - ra);
            }
            for &(sb, xb) in &p[a + 1..] {
                let rb = if sb == 0 {
                    0.5 * D_COARSE
                } else {
                    0.5 * D_FINE
                };
                let d2: f64 = (0..3).map(|k| (xa[k] - xb[k]).powi(2)).sum();
                assert!(d2 >= (ra + rb) * (ra + rb));
            }
        }
    }
}
