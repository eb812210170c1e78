//! The Scene: one validated description (SI units) that every engine runs.
//!
//! A scene file is TOML. [`load`] parses it, applies `--set key=value` overrides,
//! refuses unknown keys (suggesting the nearest valid one) and runs [`validate`],
//! which collects *every* problem with its key path, value and the valid range.
//!
//! # Decisions where the report is unclear
//! - **Table 2 "Shear modulus" 7e10 Pa (glass), 2e11 Pa (steel)**: these are Young's
//!   moduli. Soda-lime glass has E ≈ 63–72 GPa and G ≈ 26–30 GPa; steel E ≈ 200 GPa,
//!   G ≈ 79 GPa. With the table's Poisson ratios, G = E / (2(1 + ν)) gives 28 GPa and
//!   78 GPa, the textbook shear moduli. A material therefore takes either
//!   `youngs_modulus` or `shear_modulus` (exactly one) plus `poisson_ratio`, and the
//!   reference scenes give the Table 2 values as `youngs_modulus`.
//! - **Eq. 18 (missing)**: R* = R_i R_j / (R_i + R_j); a wall is a sphere of infinite
//!   radius, so R* = R_i at a wall.
//! - **Eq. 91/92 mixing ratio**: M_i is a *mass* fraction of fines (Eq. 91); with equal
//!   densities it equals the solid-volume fraction (Eq. 92). The feed's per-species
//!   number rates follow from M_i and the net (solid) volume rate; see
//!   [`Feed::number_rates`].
//! - **Eq. 93 names x_f**: it is M_i. From N_c/N_f = (1 − M_i)/(M_i φ³) (Eq. 92),
//!   N_f/N_t = M_i φ³ / (M_i(φ³ − 1) + 1), which is Eq. 93 with x_f = M_i.
//! - **Planar scenes (`dimension = 2`)**: sphere centres stay in the plane
//!   y = `plane_y` (default: the middle of the domain), gravity must lie in that plane,
//!   and only ω_y rotates. "z is up" holds in both dimensions, so a slot scene turns
//!   planar by changing `dimension` alone.

pub mod cost;
mod load;
mod presets;
mod validate;

pub use load::{Override, load, load_str, parse_overrides};
pub use presets::{PRESETS, preset, preset_names};
pub use validate::validate;

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A complete scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short identifier (used in output file names and reference folders).
    pub name: String,
    /// Free text: what the scene is for, where its numbers come from.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// 3: spheres in space; 2: sphere centres in a plane (see module docs).
    pub dimension: u8,
    /// Planar scenes: the y coordinate of the plane (default: middle of the domain).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plane_y: Option<f64>,
    /// Simulation box; particles leaving it are removed (and counted).
    pub domain: Domain,
    /// Gravitational acceleration, m/s².
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    pub materials: Vec<Material>,
    /// Contact properties per pair of materials (order within a pair is irrelevant).
    pub pairs: Vec<Pair>,
    pub species: Vec<Species>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub walls: Vec<Wall>,
    /// Particles present at t = 0 (for single-contact tests and pre-built beds).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub particles: Vec<InitialParticle>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feed: Option<Feed>,
    pub run: RunControl,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub analysis: Option<Analysis>,
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// Axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Domain {
    pub fn contains(&self, p: [f64; 3]) -> bool {
        (0..3).all(|k| p[k] >= self.min[k] && p[k] <= self.max[k])
    }
}

/// An isotropic elastic material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    pub name: String,
    /// kg/m³.
    pub density: f64,
    /// Pa. Exactly one of `youngs_modulus` and `shear_modulus`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub youngs_modulus: Option<f64>,
    /// Pa.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shear_modulus: Option<f64>,
    pub poisson_ratio: f64,
}

impl Material {
    /// Young's modulus E (given, or E = 2G(1 + ν)).
    pub fn youngs(&self) -> f64 {
        match (self.youngs_modulus, self.shear_modulus) {
            (Some(e), _) => e,
            (None, Some(g)) => 2.0 * g * (1.0 + self.poisson_ratio),
            (None, None) => f64::NAN,
        }
    }
    /// Shear modulus G (given, or G = E / (2(1 + ν))).
    pub fn shear(&self) -> f64 {
        match (self.shear_modulus, self.youngs_modulus) {
            (Some(g), _) => g,
            (None, Some(e)) => e / (2.0 * (1.0 + self.poisson_ratio)),
            (None, None) => f64::NAN,
        }
    }
}

/// Rolling resistance model of a pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RollingModel {
    /// No rolling resistance.
    #[default]
    None,
    /// The report's Eq. 35 (EDEM's standard CDT): τ = −μr |Fn| L_i ω̂_i, with the
    /// particle's own angular velocity and the distance to the contact point.
    Cdt,
    /// LIGGGHTS 3.8 `rolling_friction cdt`: relative angular velocity, elastic part of
    /// Fn, effective radius R*.
    CdtRelative,
    /// Elastic–plastic spring–dashpot: k_r = k_t R*², torque capped at μr |Fn| R*
    /// (LIGGGHTS `epsd2`, YADE Mindlin `includeMoment`).
    Epsd,
    /// Eq. 35 taken literally as an explicit force law (issue 14, experiment 6): per
    /// contact τ_i = −μr |Fn| L_i ω̂_i with the particle's own half-step ω, no limiter, so
    /// a (nearly) stopped particle's ω flips sign every step. For the Δt-convergence
    /// study against `cdt`'s set-valued form, not for production runs.
    CdtExplicit,
}

impl RollingModel {
    pub fn as_str(self) -> &'static str {
        match self {
            RollingModel::None => "none",
            RollingModel::Cdt => "cdt",
            RollingModel::CdtRelative => "cdt-relative",
            RollingModel::Epsd => "epsd",
            RollingModel::CdtExplicit => "cdt-explicit",
        }
    }
    /// The models of constant directional torque (the ones `rolling_arm`, `rolling_load`
    /// and `rolling_omega` act on).
    pub fn is_cdt(self) -> bool {
        matches!(
            self,
            RollingModel::Cdt | RollingModel::CdtRelative | RollingModel::CdtExplicit
        )
    }
}

/// Lever arm of a CDT torque (`rolling_arm`, issue 14 experiment 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RollingArm {
    /// L_i, the distance from the centre to the contact point (`cdt`'s choice, Eq. 35).
    Contact,
    /// The effective radius R* (R_i at a wall; `cdt-relative`'s choice, LIGGGHTS).
    RStar,
}

/// Normal load of a CDT torque or of the `epsd` cap (`rolling_load`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RollingLoad {
    /// |F_n| with the normal dashpot (`cdt`'s choice, Eq. 35).
    Total,
    /// The elastic (Hertz) part k_n δ^{3/2} only (`cdt-relative`'s choice, LIGGGHTS; for
    /// `epsd`, heapseg's cap before 2026-12-18).
    Elastic,
}

/// Stiffness of the `epsd` rolling spring (`rolling_stiffness`), k_r = k_t(δ) R*².
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RollingStiffness {
    /// k_t at the contact's current overlap δ, so k_r grows with √δ (LIGGGHTS `epsd2`).
    #[default]
    Overlap,
    /// k_t at a fixed reference overlap δ_ref, the Hertz overlap under the weight of the
    /// lighter body (10⁻³ R* without gravity): what YADE's Mindlin law holds, a `kr` set
    /// once per contact (heapseg's YADE script sets it so). A model of the codes, for
    /// measuring what that difference does; the report's model is Eq. 35.
    Reference,
}

/// Angular velocity a CDT torque opposes (`rolling_omega`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RollingOmega {
    /// The particle's own ω, set-valued limiter per particle (`cdt`'s choice, Eq. 35).
    Own,
    /// ω_i − ω_j per contact with the per-contact cap I*|ω_r|/Δt and the torsion part
    /// removed (`cdt-relative`'s choice, LIGGGHTS).
    Relative,
}

/// The three CDT switches of a pair, each resolved to its value (the model's own choice
/// where the scene leaves it unset).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CdtSwitches {
    pub arm: RollingArm,
    pub load: RollingLoad,
    pub omega: RollingOmega,
}

impl CdtSwitches {
    /// Each model's own choices: `cdt` and `cdt-explicit` (contact, total, own),
    /// `cdt-relative` (r-star, elastic, relative); `None` for the non-CDT models.
    pub fn defaults(m: RollingModel) -> Option<Self> {
        use {RollingArm as A, RollingLoad as L, RollingOmega as O};
        match m {
            RollingModel::Cdt | RollingModel::CdtExplicit => Some(Self {
                arm: A::Contact,
                load: L::Total,
                omega: O::Own,
            }),
            RollingModel::CdtRelative => Some(Self {
                arm: A::RStar,
                load: L::Elastic,
                omega: O::Relative,
            }),
            RollingModel::None | RollingModel::Epsd => None,
        }
    }
}

/// How the pair's `restitution` is turned into a damping coefficient.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RestitutionMode {
    /// The EDEM/LIGGGHTS form, Eqs. 20–23: β = ln e / √(ln² e + π²). With a Hertz
    /// spring the rebound ratio is then *not* e (e = 0.5 gives about 0.55).
    #[default]
    Edem,
    /// The damping coefficient is corrected so that a head-on impact rebounds with
    /// exactly the given `restitution`.
    Effective,
}

/// Contact properties of one pair of materials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pair {
    /// The two material names (may be equal).
    pub materials: [String; 2],
    /// Coefficient of restitution e, in (0, 1].
    pub restitution: f64,
    #[serde(default, skip_serializing_if = "is_default")]
    pub restitution_mode: RestitutionMode,
    /// Coefficient of sliding (static) friction μ ≥ 0.
    pub friction: f64,
    /// Coefficient of rolling friction μr ≥ 0.
    #[serde(default)]
    pub rolling_friction: f64,
    #[serde(default, skip_serializing_if = "is_default")]
    pub rolling_model: RollingModel,
    /// CDT switches (issue 14, experiment 5), each unset = the model's own choice; only
    /// the CDT models read them (see [`CdtSwitches::defaults`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rolling_arm: Option<RollingArm>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rolling_load: Option<RollingLoad>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rolling_omega: Option<RollingOmega>,
    /// The `epsd` spring's stiffness (unset: [`RollingStiffness::Overlap`]); only `epsd`
    /// reads it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rolling_stiffness: Option<RollingStiffness>,
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

impl Pair {
    /// The rolling model that actually runs: none when μr = 0, whatever the scene says.
    pub fn effective_rolling(&self) -> RollingModel {
        if self.rolling_friction == 0.0 {
            RollingModel::None
        } else {
            self.rolling_model
        }
    }
    /// The resolved CDT switches of the model that runs (`None` unless it is a CDT
    /// model).
    pub fn cdt_switches(&self) -> Option<CdtSwitches> {
        let d = CdtSwitches::defaults(self.effective_rolling())?;
        Some(CdtSwitches {
            arm: self.rolling_arm.unwrap_or(d.arm),
            load: self.rolling_load.unwrap_or(d.load),
            omega: self.rolling_omega.unwrap_or(d.omega),
        })
    }
    /// The normal load of the `epsd` torque cap when `epsd` runs (`None` otherwise):
    /// `rolling_load`, unset = the total normal force (LIGGGHTS `epsd2` and YADE's
    /// `includeMoment` both cap with the total, clamped ≥ 0; see `dem::contact::rolling`).
    pub fn epsd_load(&self) -> Option<RollingLoad> {
        (self.effective_rolling() == RollingModel::Epsd)
            .then(|| self.rolling_load.unwrap_or(RollingLoad::Total))
    }
    /// The stiffness of the `epsd` spring when `epsd` runs (`None` otherwise).
    pub fn epsd_stiffness(&self) -> Option<RollingStiffness> {
        (self.effective_rolling() == RollingModel::Epsd)
            .then(|| self.rolling_stiffness.unwrap_or_default())
    }
    /// True when some CDT switch differs from the model's own choice.
    pub fn cdt_switched(&self) -> bool {
        self.cdt_switches() != CdtSwitches::defaults(self.effective_rolling())
    }
    pub fn matches(&self, a: &str, b: &str) -> bool {
        (self.materials[0] == a && self.materials[1] == b)
            || (self.materials[0] == b && self.materials[1] == a)
    }
}

/// A particle kind: a sphere of one diameter and material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Species {
    pub name: String,
    /// m (the mean diameter of a polydisperse species).
    pub diameter: f64,
    pub material: String,
    /// Polydispersity: the relative half-width s of a uniform number distribution of
    /// diameters from d(1 − s) to d(1 + s) (e.g. 0.1 for ±10 %), in (0, 0.5). Absent:
    /// every particle has `diameter`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size_spread: Option<f64>,
    /// Number of equal-width size classes the spread runs as (2–64, default
    /// [`Species::DEFAULT_SIZE_CLASSES`]); only with `size_spread`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size_classes: Option<usize>,
}

impl Species {
    /// Size classes of a polydisperse species without `size_classes`.
    pub const DEFAULT_SIZE_CLASSES: usize = 7;
    /// Largest `size_spread`: beyond it the smallest class would be under half the mean.
    pub const MAX_SIZE_SPREAD: f64 = 0.5;
    /// Most size classes (each class is a row and column of the pair table).
    pub const MAX_SIZE_CLASSES: usize = 64;

    pub fn radius(&self) -> f64 {
        0.5 * self.diameter
    }
    /// Whether the species has more than one diameter.
    pub fn polydisperse(&self) -> bool {
        self.size_spread.is_some_and(|s| s > 0.0)
    }
    /// The diameters its particles take, smallest first: `diameter` alone, or, with
    /// `size_spread` s and K classes, the midpoints of K equal-width bins of
    /// [d(1 − s), d(1 + s)], d_k = d (1 − s + s (2k + 1)/K), fed in equal numbers (a
    /// uniform number distribution, discretised; the mean diameter is d).
    pub fn class_diameters(&self) -> Vec<f64> {
        match self.size_spread {
            Some(s) if s > 0.0 => {
                let k = self
                    .size_classes
                    .unwrap_or(Self::DEFAULT_SIZE_CLASSES)
                    .max(1);
                (0..k)
                    .map(|i| self.diameter * (1.0 - s + s * (2 * i + 1) as f64 / k as f64))
                    .collect()
            }
            _ => vec![self.diameter],
        }
    }
    /// Smallest and largest diameter of its particles.
    pub fn diameter_range(&self) -> (f64, f64) {
        let c = self.class_diameters();
        (c[0], c[c.len() - 1])
    }
    /// Mean sphere volume of one particle, m³ (over the size classes by number).
    pub fn volume(&self) -> f64 {
        if !self.polydisperse() {
            return sphere_volume(self.diameter);
        }
        let c = self.class_diameters();
        c.iter().map(|&d| sphere_volume(d)).sum::<f64>() / c.len() as f64
    }
}

/// Volume of a sphere of diameter `d`, π d³/6 (m³).
pub fn sphere_volume(d: f64) -> f64 {
    PI * d.powi(3) / 6.0
}

/// One size class of a species: what the native engine's pair table and particle kinds
/// are indexed by. A monodisperse species is one class, so without `size_spread`
/// anywhere classes and species coincide, index for index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SizeClass {
    /// Index of its species in the scene.
    pub species: usize,
    /// Index of the class within the species (0 = smallest).
    pub class: usize,
    /// m.
    pub diameter: f64,
}

/// A wall. All walls are rigid; `velocity` moves them (translation, m/s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Wall {
    /// Infinite plane through `point`; particles live on the side `normal` points to.
    Plane {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        name: Option<String>,
        point: [f64; 3],
        normal: [f64; 3],
        material: String,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        velocity: Option<[f64; 3]>,
    },
    /// Parallelogram `corner + s·edge_a + t·edge_b`, s, t ∈ [0, 1]; contact on both faces
    /// and at its edges.
    Rectangle {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        name: Option<String>,
        corner: [f64; 3],
        edge_a: [f64; 3],
        edge_b: [f64; 3],
        material: String,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        velocity: Option<[f64; 3]>,
    },
    /// Cylinder of `radius` around the segment `base` → `base + axis`; particles inside.
    Cylinder {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        name: Option<String>,
        base: [f64; 3],
        axis: [f64; 3],
        radius: f64,
        material: String,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        velocity: Option<[f64; 3]>,
    },
    /// Cone frustum around the segment `base` → `base + axis`, radius `radius_base` at
    /// `base` and `radius_top` at the other end; particles inside (a conical hopper has
    /// `radius_base` < `radius_top` with `axis` pointing up).
    Cone {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        name: Option<String>,
        base: [f64; 3],
        axis: [f64; 3],
        radius_base: f64,
        radius_top: f64,
        material: String,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        velocity: Option<[f64; 3]>,
    },
}

impl Wall {
    pub fn material(&self) -> &str {
        match self {
            Wall::Plane { material, .. }
            | Wall::Rectangle { material, .. }
            | Wall::Cylinder { material, .. }
            | Wall::Cone { material, .. } => material,
        }
    }
    pub fn velocity(&self) -> [f64; 3] {
        match self {
            Wall::Plane { velocity, .. }
            | Wall::Rectangle { velocity, .. }
            | Wall::Cylinder { velocity, .. }
            | Wall::Cone { velocity, .. } => velocity.unwrap_or([0.0; 3]),
        }
    }
    pub fn name(&self) -> Option<&str> {
        match self {
            Wall::Plane { name, .. }
            | Wall::Rectangle { name, .. }
            | Wall::Cylinder { name, .. }
            | Wall::Cone { name, .. } => name.as_deref(),
        }
    }
    pub fn kind(&self) -> &'static str {
        match self {
            Wall::Plane { .. } => "plane",
            Wall::Rectangle { .. } => "rectangle",
            Wall::Cylinder { .. } => "cylinder",
            Wall::Cone { .. } => "cone",
        }
    }
}

/// A particle present at t = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialParticle {
    pub species: String,
    pub position: [f64; 3],
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub omega: [f64; 3],
}

/// An axis-aligned insertion box (the report's virtual feed plate inside the tank).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

/// Per-species number rates, particles per second (Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rates {
    pub coarse: f64,
    #[serde(default)]
    pub fine: f64,
}

/// The feed tank that moves up with the heap (Fig. 9).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tank {
    /// Lowest allowed gap between the insertion region's bottom and the heap top, in
    /// coarse diameters (report: 2).
    #[serde(default = "default_clear_min")]
    pub clearance_min: f64,
    /// Gap the tank moves back to when it has to rise, in coarse diameters (report: 5).
    #[serde(default = "default_clear_max")]
    pub clearance_max: f64,
}

fn default_clear_min() -> f64 {
    2.0
}
fn default_clear_max() -> f64 {
    5.0
}

/// The feed of a (binary) mixture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Feed {
    pub region: Region,
    /// Species name of the coarse (framing) component; a monodisperse feed has only this.
    pub coarse: String,
    /// Species name of the fine (segregating) component.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fine: Option<String>,
    /// M_i, mass fraction of fines (Eq. 91), in (0, 1). Needed with `volume_rate` when
    /// `fine` is set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mixing_ratio: Option<f64>,
    /// Net (solid) volume rate, m³/s. Exactly one of `volume_rate` and `rates`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub volume_rate: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rates: Option<Rates>,
    /// Initial velocity of inserted particles, m/s.
    #[serde(default)]
    pub velocity: [f64; 3],
    /// Insertion start, s.
    #[serde(default)]
    pub start: f64,
    /// Insertion stop, s (default: the run's duration).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tank: Option<Tank>,
}

/// Number rates of a feed, per second.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NumberRates {
    pub coarse: f64,
    pub fine: f64,
}

impl Feed {
    /// The per-species number rates (1/s): either as given, or from the net volume rate
    /// F and the mass mixing ratio M_i (Eq. 91): the fine solid-volume rate is
    /// F · (M_i/ρ_f) / (M_i/ρ_f + (1 − M_i)/ρ_c), divided by one fine sphere's volume;
    /// the rest is coarse. With equal densities this is Eq. 92 solved for N_f/N_c.
    pub fn number_rates(&self, scene: &Scene) -> Option<NumberRates> {
        if let Some(r) = self.rates {
            return Some(NumberRates {
                coarse: r.coarse,
                fine: r.fine,
            });
        }
        let f = self.volume_rate?;
        let coarse = scene.species_by_name(&self.coarse)?;
        let rho_c = scene.material(&coarse.material)?.density;
        let Some(fine_name) = &self.fine else {
            return Some(NumberRates {
                coarse: f / coarse.volume(),
                fine: 0.0,
            });
        };
        let fine = scene.species_by_name(fine_name)?;
        let rho_f = scene.material(&fine.material)?.density;
        let m = self.mixing_ratio?;
        let vf = m / rho_f;
        let vc = (1.0 - m) / rho_c;
        let fine_vol = f * vf / (vf + vc);
        Some(NumberRates {
            coarse: (f - fine_vol) / coarse.volume(),
            fine: fine_vol / fine.volume(),
        })
    }

    /// When insertion stops (s).
    pub fn stop_time(&self, run: &RunControl) -> f64 {
        self.stop.unwrap_or(run.duration)
    }
}

/// Stop early once settled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settle {
    /// Total kinetic energy threshold, J.
    pub kinetic_energy: f64,
    /// Never stop before this time (default: when the feed stops).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub after: Option<f64>,
}

/// Run control.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunControl {
    /// Time step in seconds. Exactly one of `time_step` and `time_step_fraction`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_step: Option<f64>,
    /// Time step as a fraction of the Rayleigh time of the smallest species.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_step_fraction: Option<f64>,
    /// Run with a time step above the critical one anyway (for stability studies).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub force_time_step: bool,
    /// Run a scene whose estimated cost (steps × particles, or particles) is above the
    /// limits of [`crate::model::plan`] anyway.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub force_cost: bool,
    /// Simulated time, s.
    pub duration: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settle: Option<Settle>,
    /// Random seed of the feed.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Frame output interval, s (0: only the final frame).
    #[serde(default)]
    pub output_interval: f64,
    /// Neighbour-list skin as a fraction of the smallest diameter (default 0.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skin: Option<f64>,
    /// Native engine: the largest neighbour-list allowance of a fast particle, as a
    /// multiple of the one every particle has (skin/2); 1 gives every particle the same
    /// skin (the classic Verlet list). Default 7. A particle gets the allowance that
    /// covers 48 steps of flight at its speed at the list build, so a falling feed stream
    /// does not rebuild the list every few steps (see [`crate::dem::neighbor`]). Changes
    /// the cost, not what the list finds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skin_max: Option<u8>,
    /// Native engine: write a checkpoint every this many simulated seconds (default: one
    /// every 10 minutes of wall time). Changes nothing in the results, so it is left out
    /// of the hash a checkpoint is checked against (see [`crate::dem::checkpoint`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint_interval: Option<f64>,
}

fn default_seed() -> u64 {
    1
}

/// The heap line of Fig. 10: from the heap centre along the free surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeapLine {
    /// A point on the heap's vertical axis (centre of a full heap; the wall of a half
    /// heap), at any height.
    pub origin: [f64; 3],
    /// Horizontal direction from the centre towards the toe (normalised on use).
    pub direction: [f64; 3],
    /// Horizontal distance of the heap top from `origin`, m (default: found from the
    /// free surface).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top: Option<f64>,
    /// Horizontal distance of the heap toe from `origin`, m (default: found).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub toe: Option<f64>,
}

/// Sampling boxes along the heap line (Fig. 10).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Boxes {
    /// Number of equal intervals from heap top to toe (report: 10).
    #[serde(default = "default_box_count")]
    pub count: usize,
    /// Slice width across the heap line, m (report: 10 mm).
    #[serde(default = "default_box_width")]
    pub width: f64,
    /// Depth below the free surface, m (report: 6 mm).
    #[serde(default = "default_box_depth")]
    pub depth: f64,
}

impl Default for Boxes {
    fn default() -> Self {
        Self {
            count: default_box_count(),
            width: default_box_width(),
            depth: default_box_depth(),
        }
    }
}

fn default_box_count() -> usize {
    10
}
fn default_box_width() -> f64 {
    0.010
}
fn default_box_depth() -> f64 {
    0.006
}

/// What to measure on the final frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Analysis {
    pub heap_line: HeapLine,
    #[serde(default)]
    pub boxes: Boxes,
}

/// Rayleigh time of a sphere of radius `r` (m), density `rho`, shear modulus `g`,
/// Poisson ratio `nu`: T_R = π R √(ρ/G) / (0.1631 ν + 0.8766).
pub fn rayleigh_time(r: f64, rho: f64, g: f64, nu: f64) -> f64 {
    PI * r * (rho / g).sqrt() / (0.1631 * nu + 0.8766)
}

impl Scene {
    pub fn material(&self, name: &str) -> Option<&Material> {
        self.materials.iter().find(|m| m.name == name)
    }
    pub fn material_index(&self, name: &str) -> Option<usize> {
        self.materials.iter().position(|m| m.name == name)
    }
    pub fn species_by_name(&self, name: &str) -> Option<&Species> {
        self.species.iter().find(|s| s.name == name)
    }
    pub fn species_index(&self, name: &str) -> Option<usize> {
        self.species.iter().position(|s| s.name == name)
    }
    /// Contact properties of materials `a` and `b`.
    pub fn pair(&self, a: &str, b: &str) -> Option<&Pair> {
        self.pairs.iter().find(|p| p.matches(a, b))
    }
    /// Every size class of every species, in species order ([`SizeClass`]).
    pub fn size_classes(&self) -> Vec<SizeClass> {
        let mut v = Vec::new();
        for (i, sp) in self.species.iter().enumerate() {
            for (k, d) in sp.class_diameters().into_iter().enumerate() {
                v.push(SizeClass {
                    species: i,
                    class: k,
                    diameter: d,
                });
            }
        }
        v
    }
    /// Smallest and largest particle diameter over all species and size classes, m.
    pub fn diameter_range(&self) -> (f64, f64) {
        self.species
            .iter()
            .map(|s| s.diameter_range())
            .fold((f64::INFINITY, 0.0), |(a, b), (lo, hi)| {
                (a.min(lo), b.max(hi))
            })
    }
    /// Rayleigh time of one species (of its smallest size class).
    pub fn species_rayleigh_time(&self, s: &Species) -> Option<f64> {
        let m = self.material(&s.material)?;
        Some(rayleigh_time(
            0.5 * s.diameter_range().0,
            m.density,
            m.shear(),
            m.poisson_ratio,
        ))
    }
    /// The smallest Rayleigh time over all species (s), and that species' name.
    pub fn rayleigh_time(&self) -> Option<(f64, &str)> {
        self.species
            .iter()
            .filter_map(|s| self.species_rayleigh_time(s).map(|t| (t, s.name.as_str())))
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }
    /// The time step the scene asks for, s.
    pub fn time_step(&self) -> Option<f64> {
        match (self.run.time_step, self.run.time_step_fraction) {
            (Some(dt), _) => Some(dt),
            (None, Some(f)) => self.rayleigh_time().map(|(t, _)| f * t),
            (None, None) => None,
        }
    }
    /// True when any pair of materials actually in use has rolling friction.
    pub fn uses_rolling(&self) -> bool {
        self.pairs
            .iter()
            .any(|p| p.effective_rolling() != RollingModel::None)
    }
    /// Materials of species and walls, each once, in scene order.
    pub fn materials_in_use(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for m in self
            .species
            .iter()
            .map(|s| s.material.as_str())
            .chain(self.walls.iter().map(|w| w.material()))
        {
            if !out.contains(&m) {
                out.push(m);
            }
        }
        out
    }
    /// Material pairs that can touch: species–species and species–wall.
    pub fn pairs_in_use(&self) -> Vec<(String, String)> {
        let mut out: Vec<(String, String)> = Vec::new();
        let mut add = |a: &str, b: &str| {
            let (a, b) = if a <= b { (a, b) } else { (b, a) };
            if !out.iter().any(|(x, y)| x == a && y == b) {
                out.push((a.to_string(), b.to_string()));
            }
        };
        for (i, s) in self.species.iter().enumerate() {
            for t in &self.species[i..] {
                add(&s.material, &t.material);
            }
            for w in &self.walls {
                add(&s.material, w.material());
            }
        }
        out
    }
    /// The plane of a planar scene.
    pub fn plane_y(&self) -> f64 {
        self.plane_y
            .unwrap_or(0.5 * (self.domain.min[1] + self.domain.max[1]))
    }
    /// Serialize back to TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot serialize: {e}\n"))
    }
    /// A stable hash of the scene's content (hex SHA-256 of its canonical TOML), for
    /// reference provenance.
    pub fn content_hash(&self) -> String {
        use sha2::{Digest, Sha256};
        let digest = Sha256::digest(self.to_toml().as_bytes());
        digest.iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// Load a scene given as a file path or a built-in preset name (a path wins when both
/// exist), with overrides applied.
pub fn load_any(spec: &str, overrides: &[Override]) -> crate::error::Result<Scene> {
    let path = std::path::Path::new(spec);
    if path.exists() {
        return load(path, overrides);
    }
    match preset(spec) {
        Some(text) => load_str(text, &format!("preset {spec}"), overrides),
        None => Err(crate::error::Error::Input(format!(
            "{spec}: no such file, and not a built-in scene; built-in scenes: {}",
            preset_names().join(", ")
        ))),
    }
}
