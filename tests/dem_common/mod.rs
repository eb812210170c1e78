//! Shared helpers of the DEM tests: small scenes written as TOML.
#![allow(dead_code)]

use heapseg::scene::{Scene, load_str};

/// A glass-like material softened to E = `youngs` Pa (ν = 0.25, ρ = 2500).
pub struct Mat {
    pub youngs: f64,
    pub poisson: f64,
    pub density: f64,
}

pub const SOFT: Mat = Mat {
    youngs: 1e7,
    poisson: 0.25,
    density: 2500.0,
};

/// Contact properties of the single pair.
#[derive(Clone)]
pub struct PairSpec {
    pub e: f64,
    pub mode: &'static str,
    pub mu: f64,
    pub mu_r: f64,
    pub model: &'static str,
}

impl PairSpec {
    pub fn restitution(e: f64) -> Self {
        Self {
            e,
            mode: "edem",
            mu: 0.0,
            mu_r: 0.0,
            model: "none",
        }
    }
}

/// A scene with one material ("m", also used by the walls), the given species
/// (name, diameter), walls (TOML snippets), particles (TOML snippets), gravity, time step
/// and duration.
#[allow(clippy::too_many_arguments)]
pub fn scene(
    dim: u8,
    mat: &Mat,
    pair: &PairSpec,
    species: &[(&str, f64)],
    walls: &[String],
    particles: &[String],
    gravity: [f64; 3],
    dt: f64,
    duration: f64,
    extra: &str,
) -> Scene {
    let mut s = format!(
        "name = \"t\"\ndimension = {dim}\ngravity = [{}, {}, {}]\n[domain]\nmin = [-1.0, -1.0, -1.0]\nmax = [1.0, 1.0, 1.0]\n\
         [[materials]]\nname = \"m\"\ndensity = {}\nyoungs_modulus = {:e}\npoisson_ratio = {}\n\
         [[pairs]]\nmaterials = [\"m\", \"m\"]\nrestitution = {}\nrestitution_mode = \"{}\"\nfriction = {}\nrolling_friction = {}\nrolling_model = \"{}\"\n",
        gravity[0],
        gravity[1],
        gravity[2],
        mat.density,
        mat.youngs,
        mat.poisson,
        pair.e,
        pair.mode,
        pair.mu,
        pair.mu_r,
        pair.model
    );
    for (n, d) in species {
        s += &format!("[[species]]\nname = \"{n}\"\ndiameter = {d:e}\nmaterial = \"m\"\n");
    }
    for w in walls {
        s += "[[walls]]\n";
        s += w;
        s += "\nmaterial = \"m\"\n";
    }
    for p in particles {
        s += "[[particles]]\n";
        s += p;
        s += "\n";
    }
    s += &format!("[run]\ntime_step = {dt:e}\nduration = {duration:e}\n{extra}\n");
    load_str(&s, "test scene", &[]).unwrap_or_else(|e| panic!("{e}\n{s}"))
}

pub fn particle(species: &str, pos: [f64; 3], vel: [f64; 3], omega: [f64; 3]) -> String {
    format!(
        "species = \"{species}\"\nposition = [{:e}, {:e}, {:e}]\nvelocity = [{:e}, {:e}, {:e}]\nomega = [{:e}, {:e}, {:e}]",
        pos[0], pos[1], pos[2], vel[0], vel[1], vel[2], omega[0], omega[1], omega[2]
    )
}

pub fn plane(point: [f64; 3], normal: [f64; 3]) -> String {
    format!(
        "kind = \"plane\"\npoint = [{:e}, {:e}, {:e}]\nnormal = [{:e}, {:e}, {:e}]",
        point[0], point[1], point[2], normal[0], normal[1], normal[2]
    )
}

/// E* of two equal materials, R* and m* of two equal spheres / a sphere and a wall.
pub fn e_star(m: &Mat) -> f64 {
    m.youngs / (2.0 * (1.0 - m.poisson * m.poisson))
}
pub fn e_star_wall(m: &Mat) -> f64 {
    e_star(m)
}
pub fn mass(m: &Mat, d: f64) -> f64 {
    m.density * std::f64::consts::PI * d * d * d / 6.0
}
