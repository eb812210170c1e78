//! The pair table: every quantity a contact needs that depends only on the two bodies'
//! species and materials, derived once from a validated scene (report Eqs. 14–38).
//!
//! - Per **material pair** in use ([`MaterialPair`]): E* (Eq. 19), G* (Mindlin), the
//!   friction μ (Eq. 34), μr and the rolling model that runs (Eq. 35; none when μr = 0),
//!   the input restitution and the β both dashpots use (Eq. 22, or the corrected β of
//!   `restitution_mode = "effective"`, see [`super::hertz`]). The LIGGGHTS and YADE
//!   generators write these.
//! - Per **species pair** and per **(species, wall)** ([`PairParams`]): R* (Eq. 18, missing
//!   from the report: R_i R_j / (R_i + R_j); R_i at a wall), m* (Eq. 21; m_i at a wall),
//!   the reduced moment of inertia I* (I_i at a wall) and the material pair's values. The
//!   native engine builds its contact laws from these; the critical steps
//!   ([`super::plan`]) read them.
//!
//! **Polydisperse species** (`size_spread`): the "species" rows and columns of the table
//! are size classes ([`crate::scene::Scene::size_classes`]), each with its own R*, m*
//! and I*; without a spread anywhere, classes and species coincide index for index.
//!
//! **Planar scenes** are spheres with centres in a plane (the report's "2D" is a slot one
//! particle wide, not discs), so their masses, moments of inertia (2/5 m R²) and contact
//! parameters are those of 3D spheres: the same table serves both dimensions. Only the
//! kinematics differ (in-plane motion, rotation about the plane normal), which is the
//! engines' business ([`crate::math::Dim`]).

use super::hertz::{beta_for, effective_shear, effective_youngs};
use crate::error::{Error, Result};
use crate::scene::{
    CdtSwitches, Material, RestitutionMode, RollingLoad, RollingModel, RollingStiffness, Scene,
    SizeClass,
};

/// Contact properties of one pair of materials.
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialPair {
    /// Material names as the scene's pair lists them.
    pub a: String,
    pub b: String,
    /// E* of Eq. 19.
    pub e_star: f64,
    /// G* = 1 / ((2 − ν_a)/G_a + (2 − ν_b)/G_b).
    pub g_star: f64,
    /// Sliding friction μ.
    pub friction: f64,
    /// Rolling friction μr.
    pub mu_r: f64,
    /// The rolling model that runs (`None` when μr = 0).
    pub rolling: RollingModel,
    /// Its resolved CDT switches (`rolling_arm`, `rolling_load`, `rolling_omega`; `None`
    /// unless a CDT model runs).
    pub cdt: Option<CdtSwitches>,
    /// The load of the `epsd` cap (`None` unless `epsd` runs).
    pub epsd_load: Option<RollingLoad>,
    /// The stiffness of the `epsd` spring (`None` unless `epsd` runs).
    pub epsd_stiffness: Option<RollingStiffness>,
    /// Input restitution and its mode.
    pub restitution: f64,
    pub restitution_mode: RestitutionMode,
    /// β of both dashpots (≤ 0).
    pub beta: f64,
}

impl MaterialPair {
    /// True for the pair of materials `x`, `y` in either order.
    pub fn matches(&self, x: &str, y: &str) -> bool {
        (self.a == x && self.b == y) || (self.a == y && self.b == x)
    }
}

/// Contact parameters of two bodies (species–species or species–wall).
#[derive(Debug, Clone, PartialEq)]
pub struct PairParams {
    /// R* (Eq. 18; R_i at a wall).
    pub r_star: f64,
    /// m* (Eq. 21; m_i at a wall).
    pub m_star: f64,
    /// Reduced moment of inertia I_i I_j / (I_i + I_j) (I_i at a wall).
    pub i_star: f64,
    /// Index into [`PairTable::materials`]: E*, G*, μ, μr, the rolling model, e and β
    /// live there once per material pair ([`PairTable::material_of`]).
    pub material_pair: usize,
    /// δ_ref: the Hertz overlap under the weight of the lighter body (the sphere's at a
    /// wall), (m g / (4/3 E* √R*))^(2/3); 10⁻³ R* without gravity. The overlap of the
    /// `epsd` spring's stiffness with `rolling_stiffness = "reference"`.
    pub delta_ref: f64,
}

/// Every pair of the scene, derived once.
#[derive(Debug, Clone, PartialEq)]
pub struct PairTable {
    /// Number of size classes (= species without `size_spread`) and of walls.
    pub n_species: usize,
    pub n_walls: usize,
    /// Mass of one particle of each size class (density × sphere volume), kg.
    pub species_mass: Vec<f64>,
    /// Material pairs: first those in use (species–species and species–wall), in scene
    /// order of first use, then the scene's other `pairs` entries (no two bodies of the
    /// scene touch with them, but the LIGGGHTS and YADE coefficient tables list every
    /// pair of their materials, so the generators read those entries here too).
    pub materials: Vec<MaterialPair>,
    /// `materials[..in_use]` are the pairs some two bodies of the scene touch with.
    pub in_use: usize,
    /// Size-class pairs: index i · n_species + j.
    species: Vec<PairParams>,
    /// Size-class–wall pairs: index s · n_walls + w.
    walls: Vec<PairParams>,
}

fn material<'a>(scene: &'a Scene, name: &str) -> Result<&'a Material> {
    scene
        .material(name)
        .ok_or_else(|| Error::Input(format!("material \"{name}\" is not defined")))
}

impl PairTable {
    /// Derive the table; a species or wall whose materials have no `pairs` entry is an
    /// input error naming the two materials.
    pub fn new(scene: &Scene) -> Result<Self> {
        let mut materials: Vec<MaterialPair> = Vec::new();
        let mut material_pair = |a: &str, b: &str| -> Result<usize> {
            if let Some(k) = materials.iter().position(|m| m.matches(a, b)) {
                return Ok(k);
            }
            let pair = scene.pair(a, b).ok_or_else(|| {
                Error::Input(format!("pairs: no entry for materials [\"{a}\", \"{b}\"]"))
            })?;
            let (ma, mb) = (material(scene, a)?, material(scene, b)?);
            // β of the "effective" mode costs a bisection over an ODE: reuse it.
            let beta = materials
                .iter()
                .find(|m| {
                    m.restitution == pair.restitution && m.restitution_mode == pair.restitution_mode
                })
                .map(|m| m.beta)
                .unwrap_or_else(|| beta_for(pair.restitution, pair.restitution_mode));
            materials.push(MaterialPair {
                a: pair.materials[0].clone(),
                b: pair.materials[1].clone(),
                e_star: effective_youngs(
                    ma.youngs(),
                    ma.poisson_ratio,
                    mb.youngs(),
                    mb.poisson_ratio,
                ),
                g_star: effective_shear(ma.shear(), ma.poisson_ratio, mb.shear(), mb.poisson_ratio),
                friction: pair.friction,
                mu_r: pair.rolling_friction,
                rolling: pair.effective_rolling(),
                cdt: pair.cdt_switches(),
                epsd_load: pair.epsd_load(),
                epsd_stiffness: pair.epsd_stiffness(),
                restitution: pair.restitution,
                restitution_mode: pair.restitution_mode,
                beta,
            });
            Ok(materials.len() - 1)
        };
        let classes = scene.size_classes();
        let material_of = |c: &SizeClass| scene.species[c.species].material.as_str();
        let mut species_mass = Vec::with_capacity(classes.len());
        for c in &classes {
            let sp = &scene.species[c.species];
            let volume = if sp.polydisperse() {
                crate::scene::sphere_volume(c.diameter)
            } else {
                sp.volume()
            };
            species_mass.push(material(scene, &sp.material)?.density * volume);
        }
        let mut pair_index = Vec::new();
        for ci in &classes {
            for cj in &classes {
                pair_index.push(material_pair(material_of(ci), material_of(cj))?);
            }
        }
        let mut wall_index = Vec::new();
        for ci in &classes {
            for w in &scene.walls {
                wall_index.push(material_pair(material_of(ci), w.material())?);
            }
        }
        let in_use = pair_index
            .iter()
            .chain(&wall_index)
            .map(|&k| k + 1)
            .max()
            .unwrap_or(0);
        for p in &scene.pairs {
            material_pair(&p.materials[0], &p.materials[1])?;
        }
        let g = super::mesh::norm(scene.gravity);
        let entry = |k: usize, r_star: f64, m_star, i_star, m_light: f64| PairParams {
            r_star,
            m_star,
            i_star,
            material_pair: k,
            delta_ref: if g > 0.0 {
                (m_light * g / (4.0 / 3.0 * materials[k].e_star * r_star.sqrt())).powf(2.0 / 3.0)
            } else {
                1e-3 * r_star
            },
        };
        let ns = classes.len();
        let nw = scene.walls.len();
        let radius = |c: &SizeClass| 0.5 * c.diameter;
        let mut species = Vec::with_capacity(ns * ns);
        for (i, si) in classes.iter().enumerate() {
            let (ri, mi) = (radius(si), species_mass[i]);
            let ii = 0.4 * mi * ri * ri;
            for (j, sj) in classes.iter().enumerate() {
                let (rj, mj) = (radius(sj), species_mass[j]);
                let ij = 0.4 * mj * rj * rj;
                species.push(entry(
                    pair_index[i * ns + j],
                    ri * rj / (ri + rj),
                    mi * mj / (mi + mj),
                    ii * ij / (ii + ij),
                    mi.min(mj),
                ));
            }
        }
        let mut walls = Vec::with_capacity(ns * nw);
        for (i, si) in classes.iter().enumerate() {
            let (ri, mi) = (radius(si), species_mass[i]);
            for w in 0..nw {
                walls.push(entry(
                    wall_index[i * nw + w],
                    ri,
                    mi,
                    0.4 * mi * ri * ri,
                    mi,
                ));
            }
        }
        Ok(Self {
            n_species: ns,
            n_walls: nw,
            species_mass,
            materials,
            in_use,
            species,
            walls,
        })
    }

    /// Size class i with size class j (species i with j without `size_spread`).
    pub fn species(&self, i: usize, j: usize) -> &PairParams {
        &self.species[i * self.n_species + j]
    }

    /// Size class s with wall w.
    pub fn wall(&self, s: usize, w: usize) -> &PairParams {
        &self.walls[s * self.n_walls + w]
    }

    /// The material pair of a species or wall entry.
    pub fn material_of(&self, p: &PairParams) -> &MaterialPair {
        &self.materials[p.material_pair]
    }

    /// The material pair `x`, `y` (either order), if the scene uses it.
    pub fn material(&self, x: &str, y: &str) -> Option<&MaterialPair> {
        self.materials.iter().find(|m| m.matches(x, y))
    }

    /// The rolling models that run in some pair in use (no duplicates, `None` excluded).
    pub fn rolling_models(&self) -> Vec<RollingModel> {
        let mut v: Vec<RollingModel> = Vec::new();
        for m in &self.materials[..self.in_use] {
            if m.rolling != RollingModel::None && !v.contains(&m.rolling) {
                v.push(m.rolling);
            }
        }
        v
    }
}
