//! Scene → LIGGGHTS 3.8 input deck (plus the STL meshes it reads).
//!
//! The deck holds only what the scene needs: rolling friction only when some pair has
//! μr > 0, gravity only when nonzero, `soft_particles`/`hard_particles` only when a
//! Young's modulus is below 5e6 / above 1e9 Pa, meshes only for walls that have no
//! primitive, the feed and its moving tank only when the scene has them.
//!
//! # Atom types
//! Species `i` (0-based) is atom type `i + 1`, so a dump's `type − 1` is the Frame's
//! species. Wall materials follow: the k-th distinct material used by walls is type
//! `n_species + k + 1`. Every type carries its material's E and ν; the pair tables
//! (`coefficientRestitution`, `coefficientFriction`, `coefficientRollingFriction`) come
//! from the scene's material pairs.
//!
//! # Mapping decisions
//! - **Planar scenes** (`dimension = 2`): LIGGGHTS' own `dimension 2` is the x–y plane
//!   with disc-like bookkeeping; heapseg's planar scenes are spheres with centres in the
//!   x–z plane y = `plane_y`. The deck stays 3D and adds `fix setforce NULL 0.0 NULL`
//!   (no force along y, so vy stays 0 and y stays put); with every centre in the plane
//!   all contact normals and tangential forces lie in it and torques are along y only.
//!   The feed region becomes a slab of ±1e-9·(domain y size) around the plane (a region
//!   of zero volume cannot be sampled) with `all_in no` and `volume_limit 1e-20`. Walls whose contact could pull a
//!   particle out of the plane (not mirror-symmetric about it) are refused.
//! - **Rolling**: `cdt-relative` → `rolling_friction cdt`, `epsd` → `rolling_friction
//!   epsd2`. LIGGGHTS uses one rolling model for all pairs, so pairs with different
//!   non-zero models are refused. The report's own-ω `cdt` has no LIGGGHTS equivalent:
//!   the deck uses `cdt` (relative ω, elastic Fn, R*) instead and says so in a warning.
//!   `cdt-explicit` and CDT pairs with `rolling_arm`, `rolling_load` or `rolling_omega`
//!   set to anything but exactly LIGGGHTS's own choices are refused.
//! - **Normal force**: `limitForce on` everywhere: LIGGGHTS' default lets the EDEM
//!   dashpot pull at the end of a contact; heapseg's native engine clamps F_n ≥ 0, and
//!   only with the clamp do the two codes integrate the same equation (e = 0.5 rebounds
//!   at 0.550 with the clamp, at exactly 0.5 without).
//! - **Restitution**: LIGGGHTS' β(e) is the EDEM form, so `restitution_mode = "edem"`
//!   passes e unchanged; `"effective"` passes the input whose β is the native engine's
//!   corrected β, read from the pair table ([`super::restitution::input_for_beta`]).
//! - **Walls**: axis-aligned planes → `primitive xplane|yplane|zplane`; axis-aligned
//!   cylinders spanning the whole domain → `primitive xcylinder|…`; everything else
//!   (cones, rectangles, bounded or tilted cylinders, tilted planes) → STL meshes that
//!   heapseg writes ([`super::mesh`]), a moving wall → mesh + `fix move/mesh linear`.
//! - **Feed**: `fix insert/rate/region` with a `particledistribution/discrete/numberbased`
//!   whose weights are the per-species number fractions of [`Feed::number_rates`], at
//!   the total number rate, inserted every few steps (at most a 5 % solid fraction of
//!   the region per batch, and no later than the time a particle needs to fall through
//!   the region), `all_in yes`, `overlapcheck yes`.
//! - **Tank**: LIGGGHTS cannot move an insertion region (`insert/rate/region` refuses
//!   dynamic regions), so the deck runs the feed in chunks of 0.01 s; after each chunk it
//!   measures the heap top (highest particle top under the insertion region — in its
//!   horizontal footprint, below its bottom — that moves slower than 0.1 m/s) and, when the gap is below `clearance_min` coarse diameters,
//!   deletes the insertion fix, moves the region up to `clearance_max` diameters above
//!   the heap top and starts a new insertion fix for the particles still to come.
//! - **Run control**: `run` to the settle start, then chunks with a kinetic-energy test
//!   (`c_ke + c_erot`, translational + rotational) that stops early; particles leaving
//!   the domain are dropped (`thermo_modify lost ignore`).
//! - **Processors**: chosen from geometry and feed, see [`processor_grid`].

use super::mesh::{self, fmt_f64};
use super::restitution;
use crate::error::{Error, Result};
use crate::model::{Model, PairTable};
use crate::scene::{Feed, Region, RestitutionMode, RollingModel, Scene, Tank, Wall};
use std::fmt::Write as _;

/// The deck file name inside the working directory.
pub const DECK_FILE: &str = "in.heapseg";
/// Final snapshot written by the deck (relative to the working directory).
pub const FINAL_DUMP: &str = "post/final.heapseg";
/// Pattern of the periodic snapshots.
pub const FRAME_DUMP_PREFIX: &str = "post/dump.";
/// Marker line the deck prints at the end.
pub const STOP_MARKER: &str = "heapseg: stop=";
/// Columns of every dump the deck writes.
pub const DUMP_COLUMNS: &str = "id type radius x y z vx vy vz omegax omegay omegaz";
/// Model keywords of `pair_style gran` and every `wall/gran`: the total normal force is
/// clamped at zero (never attractive), as in heapseg's native engine.
pub const MODEL_KEYWORDS: &str = "limitForce on";
const DUMP_FORMAT: &str = "%d %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g";

/// Options of deck generation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeckOptions {
    /// MPI ranks the deck is laid out for (a `processors` line when > 1).
    pub ranks: usize,
}

impl Default for DeckOptions {
    fn default() -> Self {
        Self { ranks: 1 }
    }
}

/// A generated deck: the input script, the meshes it reads, what it had to change.
#[derive(Debug, Clone, PartialEq)]
pub struct Deck {
    /// Text of [`DECK_FILE`].
    pub input: String,
    /// (relative path, contents) of every extra file (STL meshes).
    pub files: Vec<(String, String)>,
    /// Things the deck cannot express exactly (also written as comments in the deck).
    pub warnings: Vec<String>,
    /// (scene key, deck line) pairs, for the mapping table in the docs.
    pub mapping: Vec<(String, String)>,
    /// The processor grid (1 1 1 without MPI).
    pub processors: [usize; 3],
    /// Time step, s.
    pub dt: f64,
    /// Total steps of the run.
    pub steps: u64,
    /// Particles the feed inserts (`nparticles`), if the scene has a feed.
    pub feed_particles: Option<u64>,
}

impl Deck {
    /// Write the deck and its files under `dir` (atomically, creating folders).
    pub fn write_to(&self, dir: &std::path::Path) -> Result<()> {
        crate::output::ensure_dir(dir)?;
        crate::output::write_atomic(dir.join(DECK_FILE), self.input.as_bytes())?;
        for (rel, text) in &self.files {
            crate::output::write_atomic(dir.join(rel), text.as_bytes())?;
        }
        Ok(())
    }
}

fn f(x: f64) -> String {
    fmt_f64(x)
}

fn f3(v: [f64; 3]) -> String {
    format!("{} {} {}", f(v[0]), f(v[1]), f(v[2]))
}

/// Index of the first extra feed-template seed of species `si`: after the 8 seeds of the
/// deck's fixes, one per size class beyond the first of every earlier species (so
/// `extra_seeds_before(scene, n_species)` is the number of seeds a deck needs, 8 for a
/// monodisperse scene).
fn extra_seeds_before(scene: &Scene, si: usize) -> usize {
    8 + scene.species[..si]
        .iter()
        .map(|s| s.class_diameters().len() - 1)
        .sum::<usize>()
}

/// Deterministic primes > 10000 for the random seeds LIGGGHTS wants.
fn primes_from(seed: u64, count: usize) -> Vec<u64> {
    let is_prime = |n: u64| {
        if n < 2 {
            return false;
        }
        let mut d = 2u64;
        while d * d <= n {
            if n.is_multiple_of(d) {
                return false;
            }
            d += 1;
        }
        true
    };
    let mut n = 10_000 + (seed % 1_000_000) * 97;
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        n += 1;
        if is_prime(n) {
            out.push(n);
        }
    }
    out
}

fn sanitize(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// The single nonzero axis of `v`, if `v` is axis-aligned.
fn axis_of(v: [f64; 3]) -> Option<usize> {
    let nz: Vec<usize> = (0..3).filter(|&k| v[k] != 0.0).collect();
    if nz.len() == 1 { Some(nz[0]) } else { None }
}

/// The processor grid for `ranks` MPI ranks.
///
/// LIGGGHTS 3.8 has no load balancing, so a rank whose subdomain holds no particles
/// idles. The grid therefore splits only along horizontal axes where the particles are
/// spread from the start: an axis across which the feed region covers at least half the
/// domain (the thickness of a slot) takes any factor, as long as a subdomain stays at
/// least two largest diameters wide; an axis about whose middle the feed (and so the
/// heap) is symmetric takes a factor 2. Remaining factors go to the horizontal axis with
/// the widest feed coverage, and only then to the vertical (gravity) axis, which a heap
/// fills from the bottom. Without a feed, the longest horizontal axis is split.
pub fn processor_grid(scene: &Scene, ranks: usize) -> [usize; 3] {
    let mut grid = [1usize; 3];
    if ranks <= 1 {
        return grid;
    }
    let mut factors = Vec::new();
    let mut n = ranks;
    let mut d = 2;
    while n > 1 {
        while n.is_multiple_of(d) {
            factors.push(d);
            n /= d;
        }
        d += 1;
    }
    factors.reverse();
    let g = scene.gravity;
    let vertical = (0..3)
        .max_by(|&a, &b| g[a].abs().total_cmp(&g[b].abs()))
        .filter(|&k| g[k] != 0.0)
        .unwrap_or(2);
    let dmax = scene.diameter_range().1;
    let len = |k: usize| scene.domain.max[k] - scene.domain.min[k];
    let (coverage, symmetric): ([f64; 3], [bool; 3]) = match &scene.feed {
        Some(feed) => {
            let r = feed.region;
            let mut cov = [0.0; 3];
            let mut sym = [false; 3];
            for k in 0..3 {
                cov[k] = (r.max[k] - r.min[k]) / len(k);
                let mid_feed = 0.5 * (r.min[k] + r.max[k]);
                let mid_dom = 0.5 * (scene.domain.min[k] + scene.domain.max[k]);
                sym[k] = (mid_feed - mid_dom).abs() <= 0.05 * len(k);
            }
            (cov, sym)
        }
        None => ([0.0; 3], [false; 3]),
    };
    let horizontal: Vec<usize> = (0..3).filter(|&k| k != vertical).collect();
    for fac in factors {
        let room = |k: usize, grid: &[usize; 3]| len(k) / (grid[k] * fac) as f64 >= 2.0 * dmax;
        let pick = horizontal
            .iter()
            .copied()
            .filter(|&k| coverage[k] >= 0.5 && room(k, &grid))
            .max_by(|&a, &b| coverage[a].total_cmp(&coverage[b]))
            .or_else(|| {
                horizontal
                    .iter()
                    .copied()
                    .find(|&k| symmetric[k] && fac == 2 && grid[k] == 1 && room(k, &grid))
            })
            .or_else(|| {
                horizontal
                    .iter()
                    .copied()
                    .filter(|&k| room(k, &grid))
                    .max_by(|&a, &b| {
                        if scene.feed.is_some() {
                            coverage[a].total_cmp(&coverage[b])
                        } else {
                            len(a).total_cmp(&len(b))
                        }
                    })
            })
            .unwrap_or(vertical);
        grid[pick] *= fac;
    }
    grid
}

struct Types {
    /// material name of every atom type (index = type − 1)
    material: Vec<String>,
    /// label of every type for the legend
    label: Vec<String>,
    n_species: usize,
}

impl Types {
    fn new(scene: &Scene) -> Self {
        let mut material = Vec::new();
        let mut label = Vec::new();
        for s in &scene.species {
            material.push(s.material.clone());
            label.push(format!("species {} ({})", s.name, s.material));
        }
        for w in &scene.walls {
            let m = w.material();
            if !material[scene.species.len()..].iter().any(|x| x == m) {
                material.push(m.to_string());
                label.push(format!("wall material {m}"));
            }
        }
        Types {
            material,
            label,
            n_species: scene.species.len(),
        }
    }
    fn wall_type(&self, m: &str) -> usize {
        self.material[self.n_species..]
            .iter()
            .position(|x| x == m)
            .map(|k| self.n_species + k + 1)
            .unwrap_or(0)
    }
    fn n(&self) -> usize {
        self.material.len()
    }
}

/// The rolling model that all pairs share (refusing mixed models), and whether the own-ω
/// `cdt` had to be replaced.
fn rolling_of(scene: &Scene) -> Result<(RollingModel, bool)> {
    let mut used: Option<RollingModel> = None;
    for p in &scene.pairs {
        let m = p.effective_rolling();
        if m == RollingModel::None {
            continue;
        }
        refuse_cdt_variant(p)?;
        let lig = if m.is_cdt() {
            RollingModel::CdtRelative
        } else {
            m
        };
        match used {
            Some(u) if u != lig => {
                return Err(Error::Input(format!(
                    "pairs {}/{}: rolling_model = {}, but another pair uses {}; LIGGGHTS runs one rolling model for all pairs",
                    p.materials[0],
                    p.materials[1],
                    m.as_str(),
                    u.as_str()
                )));
            }
            _ => used = Some(lig),
        }
    }
    let own = scene
        .pairs
        .iter()
        .any(|p| p.effective_rolling() == RollingModel::Cdt && !p.cdt_switched());
    Ok((used.unwrap_or(RollingModel::None), own))
}

/// LIGGGHTS's `rolling_friction cdt` is `cdt-relative` (relative ω, elastic F_n, R*);
/// plain `cdt` is replaced by it with a warning, as before. `cdt-explicit` and switched
/// CDT ingredients (`rolling_arm`, `rolling_load`, `rolling_omega`) other than exactly
/// LIGGGHTS's own are refused, and so is `epsd` with the elastic load (`epsd2` caps
/// with the total normal force) or the reference stiffness (`epsd2`'s k_r follows the
/// current k_t).
fn refuse_cdt_variant(p: &crate::scene::Pair) -> Result<()> {
    let m = p.effective_rolling();
    let lig = crate::scene::CdtSwitches::defaults(RollingModel::CdtRelative);
    if p.epsd_load() == Some(crate::scene::RollingLoad::Elastic) {
        return Err(Error::Input(format!(
            "pairs {}/{}: rolling_model = \"epsd\" with rolling_load = \"elastic\" has no LIGGGHTS equivalent: `rolling_friction epsd2` caps the torque with the total normal force (remove rolling_load, or run this scene on the native engine)",
            p.materials[0], p.materials[1]
        )));
    }
    if p.epsd_stiffness() == Some(crate::scene::RollingStiffness::Reference) {
        return Err(Error::Input(format!(
            "pairs {}/{}: rolling_model = \"epsd\" with rolling_stiffness = \"reference\" has no LIGGGHTS equivalent: `rolling_friction epsd2` takes k_r from the current tangential stiffness (remove rolling_stiffness, or run this scene on the native engine or YADE)",
            p.materials[0], p.materials[1]
        )));
    }
    let what = if m == RollingModel::CdtExplicit {
        Some("rolling_model = \"cdt-explicit\" (Eq. 35 without limiter)".to_string())
    } else if m.is_cdt() && p.cdt_switched() && p.cdt_switches() != lig {
        let s = p.cdt_switches().expect("a CDT model");
        Some(format!(
            "rolling_model = \"{}\" with rolling_arm = {:?}, rolling_load = {:?}, rolling_omega = {:?}",
            m.as_str(),
            s.arm,
            s.load,
            s.omega
        ))
    } else {
        None
    };
    match what {
        Some(w) => Err(Error::Input(format!(
            "pairs {}/{}: {w} has no LIGGGHTS equivalent: `rolling_friction cdt` uses the relative ω, the elastic part of Fn and R* (heapseg's \"cdt-relative\"); run this scene on the native engine",
            p.materials[0], p.materials[1]
        ))),
        None => Ok(()),
    }
}

fn model_string(rolling: RollingModel) -> &'static str {
    match rolling {
        RollingModel::None => "model hertz tangential history",
        RollingModel::Cdt | RollingModel::CdtRelative | RollingModel::CdtExplicit => {
            "model hertz tangential history rolling_friction cdt"
        }
        RollingModel::Epsd => "model hertz tangential history rolling_friction epsd2",
    }
}

/// Number of coarse-diameter-free insertion steps etc. for the feed.
struct FeedPlan {
    rates: (f64, f64),
    total_rate: f64,
    nparticles: u64,
    insert_every: u64,
    start_step: u64,
    stop_step: u64,
}

fn plan_feed(scene: &Scene, feed: &Feed, dt: f64) -> Result<FeedPlan> {
    let r = feed.number_rates(scene).ok_or_else(|| {
        Error::Input("feed: cannot compute the per-species number rates (check feed.coarse/fine, mixing_ratio, volume_rate)".into())
    })?;
    let total_rate = r.coarse + r.fine;
    if total_rate.is_nan() || total_rate <= 0.0 {
        return Err(Error::Input("feed: the number rate is zero".into()));
    }
    let start = feed.start;
    let stop = feed.stop_time(&scene.run).min(scene.run.duration);
    // As many as the native engine and YADE insert: the feed plan's count. Each species
    // stream is scheduled on its own (t_k = start + (k + ½)/r_s < stop), so the count can
    // exceed round(r·T) of the total rate by one; a deck asking for round(r·T) made every
    // run of a scene like segregation case 1 (573 scheduled, 572 asked) fail verify's
    // particle accounting.
    let nparticles = crate::model::feed::plan(scene)?.insertions.len() as u64;
    let reg = feed.region;
    let vol_region: f64 = (0..3).map(|k| reg.max[k] - reg.min[k]).product();
    let coarse = scene.species_by_name(&feed.coarse);
    let fine = feed.fine.as_ref().and_then(|n| scene.species_by_name(n));
    let solid_rate = r.coarse * coarse.map(|s| s.volume()).unwrap_or(0.0)
        + r.fine * fine.map(|s| s.volume()).unwrap_or(0.0);
    // batch at most 5 % of the region's volume
    let t_fill = if solid_rate > 0.0 && vol_region > 0.0 {
        0.05 * vol_region / solid_rate
    } else {
        f64::INFINITY
    };
    // and no later than a particle needs to fall through the region
    let g = scene.gravity;
    let gmag = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    let ghat = if gmag > 0.0 {
        [g[0] / gmag, g[1] / gmag, g[2] / gmag]
    } else {
        [0.0, 0.0, -1.0]
    };
    let h: f64 = (0..3)
        .map(|k| (reg.max[k] - reg.min[k]) * ghat[k].abs())
        .sum();
    let v0: f64 = (0..3).map(|k| feed.velocity[k] * ghat[k]).sum();
    let t_fall = if gmag > 0.0 {
        // h = v0 t + g t²/2
        (-v0 + (v0 * v0 + 2.0 * gmag * h).sqrt()) / gmag
    } else if v0 > 0.0 {
        h / v0
    } else {
        f64::INFINITY
    };
    let mut t_ins = t_fill.min(t_fall);
    if !t_ins.is_finite() {
        t_ins = 0.01;
    }
    let insert_every = ((t_ins / dt).floor() as u64).max(1);
    Ok(FeedPlan {
        rates: (r.coarse, r.fine),
        total_rate,
        nparticles,
        insert_every,
        start_step: (start / dt).round() as u64,
        stop_step: (stop / dt).round() as u64,
    })
}

/// Check that a planar scene's walls keep particles in the plane.
fn check_planar_walls(scene: &Scene) -> Result<()> {
    let y = scene.plane_y();
    let rmax = scene
        .species
        .iter()
        .map(|s| s.radius())
        .fold(0.0f64, f64::max);
    for (i, w) in scene.walls.iter().enumerate() {
        let bad = match w {
            Wall::Plane { point, normal, .. } => {
                let n = mesh_norm(*normal);
                normal[1] != 0.0 && {
                    // distance of the plane y = plane_y line to the wall plane is only
                    // meaningful when the wall is parallel to the plane of motion
                    let parallel = normal[0] == 0.0 && normal[2] == 0.0;
                    !(parallel && ((point[1] - y).abs() > rmax)) && n > 0.0
                }
            }
            Wall::Rectangle { edge_a, edge_b, .. } => {
                let nrm = [
                    edge_a[1] * edge_b[2] - edge_a[2] * edge_b[1],
                    edge_a[2] * edge_b[0] - edge_a[0] * edge_b[2],
                    edge_a[0] * edge_b[1] - edge_a[1] * edge_b[0],
                ];
                nrm[1].abs() > 1e-12 * mesh_norm(nrm)
            }
            Wall::Cylinder { base, axis, .. } | Wall::Cone { base, axis, .. } => {
                let in_plane = axis[1] == 0.0 && base[1] == y;
                let along_y =
                    matches!(w, Wall::Cylinder { .. }) && axis[0] == 0.0 && axis[2] == 0.0;
                !(in_plane || along_y)
            }
        };
        if bad {
            return Err(Error::Input(format!(
                "walls[{i}] ({}{}): in a planar scene a wall must be mirror-symmetric about the plane y = {y} (or not touch it), otherwise its contacts push particles out of the plane; LIGGGHTS cannot run this scene as planar",
                w.kind(),
                w.name().map(|n| format!(" `{n}`")).unwrap_or_default()
            )));
        }
    }
    Ok(())
}

fn mesh_norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Generate the deck of `scene` (derives its [`Model`] first).
pub fn generate(scene: &Scene, opts: &DeckOptions) -> Result<Deck> {
    generate_with(scene, &Model::new(scene)?, opts)
}

/// Generate the deck of `scene` from its already derived `model` (run plan, pair table).
pub fn generate_with(scene: &Scene, model: &Model, opts: &DeckOptions) -> Result<Deck> {
    let mut b = DeckBuilder::new(scene, model, opts)?;
    let low = b.pair_tables().below_limit;
    if !low.is_empty() {
        return Err(Error::Input(format!(
            "{}: LIGGGHTS 3.8 refuses a coefficient of restitution at or below {LIGGGHTS_MIN_RESTITUTION} (\"0.05 < coefficientRestitution <= 1 required\") and this scene needs one: {}; raise it above {LIGGGHTS_MIN_RESTITUTION} or run the scene on the native engine or YADE",
            scene.name,
            low.join("; ")
        )));
    }
    b.write_header();
    b.write_setup();
    b.write_materials();
    b.write_pair_tables();
    b.write_timestep_and_gravity();
    b.write_walls()?;
    b.write_particles()?;
    let feed = b.write_feed()?;
    let output = b.write_output();
    b.write_run(feed.as_ref(), &output);
    Ok(b.finish(feed.as_ref()))
}

/// The feed as the deck sets it up: what the run section needs again.
struct FeedSetup {
    plan: FeedPlan,
    /// `fix feed … insert/rate/region` after `nparticles N`
    fix_line: String,
    /// The insertion region as written (planar scenes: the thin slab around the plane).
    region: Region,
}

/// Output cadence and the tank, as the output section chose them.
struct OutputPlan<'a> {
    /// Steps between frame dumps (0: no frame dumps).
    out_steps: u64,
    /// Steps between thermo lines.
    thermo_steps: u64,
    /// The feed and its tank, when the deck moves the insertion region.
    tank: Option<(&'a Feed, Tank)>,
}

/// The contact tables of the scene's pairs, indexed by atom type pair.
struct PairTables {
    restitution: Vec<Vec<f64>>,
    friction: Vec<Vec<f64>>,
    rolling_friction: Vec<Vec<f64>>,
    /// type pairs no scene pair covers ("i–j")
    unused: Vec<String>,
    /// notes on restitutions corrected for `restitution_mode = "effective"`
    corrected: Vec<String>,
    /// pairs whose LIGGGHTS e is at or below [`LIGGGHTS_MIN_RESTITUTION`]
    below_limit: Vec<String>,
}

/// LIGGGHTS 3.8 stops at startup on e ≤ 0.05 (its `hertz` normal model: "0.05 <
/// coefficientRestitution <= 1 required"); the deck generator refuses such a scene up
/// front, naming the pair, instead of handing LIGGGHTS a deck it will reject.
pub const LIGGGHTS_MIN_RESTITUTION: f64 = 0.05;

/// The deck under construction: the scene, what every section needs, and what they wrote.
struct DeckBuilder<'a> {
    scene: &'a Scene,
    opts: &'a DeckOptions,
    types: Types,
    rolling: RollingModel,
    model: &'static str,
    /// The scene's pair table: e, β, μ and μr of every material pair.
    pairs: &'a PairTable,
    dt: f64,
    steps: u64,
    /// Steps between frames (`None`: only the final dump).
    output_every: Option<u64>,
    procs: [usize; 3],
    /// random seeds (primes) for the feed's fixes
    seeds: Vec<u64>,
    /// text of the deck so far
    out: String,
    /// where the header's NOTE block (the warnings) goes
    warn_pos: usize,
    files: Vec<(String, String)>,
    warnings: Vec<String>,
    mapping: Vec<(String, String)>,
}

impl<'a> DeckBuilder<'a> {
    /// Check the scene and collect what every section needs (no deck text yet).
    fn new(scene: &'a Scene, model: &'a Model, opts: &'a DeckOptions) -> Result<Self> {
        // The shared run plan: the step the native engine takes, checked against the
        // critical one when the model was derived.
        let plan = &model.plan;
        let (dt, steps) = (plan.dt, plan.steps);
        let types = Types::new(scene);
        let (rolling, own_cdt) = rolling_of(scene)?;
        let mut warnings: Vec<String> = Vec::new();
        if own_cdt {
            warnings.push("rolling_model = \"cdt\" (the report's Eq. 35: own angular velocity, |Fn|, distance to the contact point) has no LIGGGHTS equivalent; this deck uses LIGGGHTS `rolling_friction cdt` (relative angular velocity, elastic part of Fn, effective radius R*), i.e. heapseg's \"cdt-relative\"".into());
        }
        if scene.dimension == 2 {
            check_planar_walls(scene)?;
        }
        let procs = processor_grid(scene, opts.ranks);
        Ok(DeckBuilder {
            scene,
            opts,
            types,
            rolling,
            model: model_string(rolling),
            pairs: &model.pairs,
            dt,
            steps,
            output_every: plan.output_every,
            procs,
            // 8 for the fixes, then one per extra size class of a polydisperse species
            // (a monodisperse scene asks for the same 8 as before size classes existed)
            seeds: primes_from(
                scene.run.seed,
                extra_seeds_before(scene, scene.species.len()),
            ),
            out: String::new(),
            warn_pos: 0,
            files: Vec::new(),
            warnings,
            mapping: Vec::new(),
        })
    }

    /// Write `line` and record it as the deck line of the scene key `key`.
    fn mapped(&mut self, key: impl Into<String>, line: String) {
        let _ = writeln!(self.out, "{line}");
        self.mapping.push((key.into(), line));
    }

    /// Young's modulus of every atom type's material.
    fn youngs(&self) -> Vec<f64> {
        self.types
            .material
            .iter()
            .map(|m| {
                self.scene
                    .material(m)
                    .map(|x| x.youngs())
                    .unwrap_or(f64::NAN)
            })
            .collect()
    }

    /// The smallest particle diameter (of any species and size class).
    fn dmin(&self) -> f64 {
        self.scene.diameter_range().0
    }

    /// The tail of a `region feed block` line (planar slabs need a lower volume limit).
    fn region_tail(&self) -> &'static str {
        // LIGGGHTS refuses insertion regions below 1e-10 m³ unless told otherwise
        if self.scene.dimension == 2 {
            " volume_limit 1e-20"
        } else {
            ""
        }
    }

    /// Header comments: scene name, hash, description, atom type legend, MPI hints.
    fn write_header(&mut self) {
        let scene = self.scene;
        let w = &mut self.out;
        let _ = writeln!(
            w,
            "# LIGGGHTS 3.8 input deck for the heapseg scene `{}`",
            scene.name
        );
        let _ = writeln!(
            w,
            "# generated by heapseg {} from the scene; do not edit (regenerate with `heapseg export liggghts`)",
            env!("CARGO_PKG_VERSION")
        );
        let _ = writeln!(w, "# scene content hash: {}", scene.content_hash());
        if !scene.description.is_empty() {
            let _ = writeln!(w, "# {}", scene.description);
        }
        self.warn_pos = w.len();
        let _ = writeln!(w, "#");
        let _ = writeln!(w, "# atom types:");
        for (k, l) in self.types.label.iter().enumerate() {
            let _ = writeln!(w, "#   {} = {l}", k + 1);
        }
        if self.opts.ranks <= 1 {
            for np in [2usize, 4] {
                let g = processor_grid(scene, np);
                let _ = writeln!(
                    w,
                    "# for mpirun -np {np}: processors {} {} {} (heapseg export liggghts --np {np})",
                    g[0], g[1], g[2]
                );
            }
        }
        let _ = writeln!(w);
    }

    /// Units, atom style, boundaries, processors, soft/hard particles, domain, neighbours.
    fn write_setup(&mut self) {
        let scene = self.scene;
        for line in [
            "units si",
            "atom_style granular",
            "atom_modify map array",
            "boundary f f f",
            "newton off",
            "communicate single vel yes",
        ] {
            let _ = writeln!(self.out, "{line}");
        }
        self.mapping.push((
            "dimension".into(),
            if scene.dimension == 2 {
                "3D deck + `fix planar all setforce NULL 0.0 NULL`".into()
            } else {
                "(3D is LIGGGHTS' default)".into()
            },
        ));
        if self.opts.ranks > 1 {
            let p = self.procs;
            self.mapped(
                "--np N (heapseg run)",
                format!("processors {} {} {}", p[0], p[1], p[2]),
            );
        }
        let youngs = self.youngs();
        if youngs.iter().any(|e| *e < 5e6) {
            self.mapped(
                "materials.youngs_modulus < 5e6",
                "soft_particles yes".into(),
            );
        }
        if youngs.iter().any(|e| *e > 1e9) {
            self.mapped(
                "materials.youngs_modulus > 1e9",
                "hard_particles yes".into(),
            );
        }
        let d = scene.domain;
        let line = format!(
            "region domain block {} {} {} {} {} {} units box",
            f(d.min[0]),
            f(d.max[0]),
            f(d.min[1]),
            f(d.max[1]),
            f(d.min[2]),
            f(d.max[2])
        );
        self.mapped("domain.min, domain.max", line);
        let _ = writeln!(self.out, "create_box {} domain", self.types.n());
        let skin = scene.run.skin.unwrap_or(0.1) * self.dmin();
        self.mapped("run.skin", format!("neighbor {} bin", f(skin)));
        let _ = writeln!(self.out, "neigh_modify delay 0");
        let _ = writeln!(self.out);
    }

    /// Per-type materials: `fix property/global` Young's modulus and Poisson ratio.
    fn write_materials(&mut self) {
        let _ = writeln!(
            self.out,
            "# materials (per atom type) and contact pairs (per type pair)"
        );
        let nus: Vec<f64> = self
            .types
            .material
            .iter()
            .map(|m| {
                self.scene
                    .material(m)
                    .map(|x| x.poisson_ratio)
                    .unwrap_or(f64::NAN)
            })
            .collect();
        let line = format!(
            "fix m_youngs all property/global youngsModulus peratomtype {}",
            self.youngs()
                .iter()
                .map(|x| f(*x))
                .collect::<Vec<_>>()
                .join(" ")
        );
        self.mapped("materials.youngs_modulus / shear_modulus", line);
        let line = format!(
            "fix m_poisson all property/global poissonsRatio peratomtype {}",
            nus.iter().map(|x| f(*x)).collect::<Vec<_>>().join(" ")
        );
        self.mapped("materials.poisson_ratio", line);
    }

    /// The per-type-pair restitution, friction and rolling friction tables.
    fn pair_tables(&self) -> PairTables {
        let nt = self.types.n();
        let mut t = PairTables {
            restitution: vec![vec![0.5; nt]; nt],
            friction: vec![vec![0.0; nt]; nt],
            rolling_friction: vec![vec![0.0; nt]; nt],
            unused: Vec::new(),
            corrected: Vec::new(),
            below_limit: Vec::new(),
        };
        for i in 0..nt {
            for j in 0..nt {
                match self
                    .pairs
                    .material(&self.types.material[i], &self.types.material[j])
                {
                    Some(p) => {
                        let e = match p.restitution_mode {
                            RestitutionMode::Edem => p.restitution,
                            RestitutionMode::Effective => {
                                // The e whose Eq. 22 gives the table's corrected β.
                                let e_in = restitution::input_for_beta(p.beta);
                                let note =
                                    format!("{}/{}: e = {} → {}", p.a, p.b, p.restitution, f(e_in));
                                if !t.corrected.contains(&note) {
                                    t.corrected.push(note);
                                }
                                e_in
                            }
                        };
                        if e <= LIGGGHTS_MIN_RESTITUTION {
                            let what = if e == p.restitution {
                                format!("pairs {}/{}: restitution = {}", p.a, p.b, p.restitution)
                            } else {
                                format!(
                                    "pairs {}/{}: restitution = {} (restitution_mode = \"effective\" gives LIGGGHTS e = {})",
                                    p.a,
                                    p.b,
                                    p.restitution,
                                    f(e)
                                )
                            };
                            if !t.below_limit.contains(&what) {
                                t.below_limit.push(what);
                            }
                        }
                        t.restitution[i][j] = e;
                        t.friction[i][j] = p.friction;
                        t.rolling_friction[i][j] = if p.rolling == RollingModel::None {
                            0.0
                        } else {
                            p.mu_r
                        };
                    }
                    None => {
                        if i <= j {
                            t.unused.push(format!("{}–{}", i + 1, j + 1));
                        }
                    }
                }
            }
        }
        t
    }

    /// Contact model: the `peratomtypepair` tables, `pair_style gran` and `pair_coeff`.
    fn write_pair_tables(&mut self) {
        let t = self.pair_tables();
        if !t.corrected.is_empty() {
            let _ = writeln!(
                self.out,
                "# restitution_mode = \"effective\": inputs corrected so the Hertz collision rebounds with e: {}",
                t.corrected.join("; ")
            );
        }
        if !t.unused.is_empty() {
            let _ = writeln!(
                self.out,
                "# type pairs {} never touch (no scene pair): placeholder e = 0.5, mu = 0, mu_r = 0",
                t.unused.join(", ")
            );
        }
        let mut tables = vec![
            (
                "pairs.restitution (+ restitution_mode)",
                property_table("coefficientRestitution", "m_restitution", &t.restitution),
            ),
            (
                "pairs.friction",
                property_table("coefficientFriction", "m_friction", &t.friction),
            ),
        ];
        if self.rolling != RollingModel::None {
            tables.push((
                "pairs.rolling_friction",
                property_table(
                    "coefficientRollingFriction",
                    "m_rolling",
                    &t.rolling_friction,
                ),
            ));
        }
        for (key, text) in tables {
            self.out.push_str(&text);
            self.mapping
                .push((key.into(), text.lines().next().unwrap_or("").to_string()));
        }
        let line = format!("pair_style gran {} {MODEL_KEYWORDS}", self.model);
        self.mapped("pairs.rolling_model", line);
        let _ = writeln!(self.out, "pair_coeff * *");
    }

    /// The `timestep` line and, when gravity is nonzero, `fix gravity`.
    fn write_timestep_and_gravity(&mut self) {
        self.mapped(
            "run.time_step / run.time_step_fraction",
            format!("timestep {}", f(self.dt)),
        );
        let g = self.scene.gravity;
        let gmag = mesh_norm(g);
        if gmag > 0.0 {
            let line = format!(
                "fix gravity all gravity {} vector {}",
                f(gmag),
                f3([g[0] / gmag, g[1] / gmag, g[2] / gmag])
            );
            self.mapped("gravity", line);
        }
        let _ = writeln!(self.out);
    }

    /// Walls: `wall/gran` primitives where possible, else STL meshes under one `wall/gran`.
    fn write_walls(&mut self) -> Result<()> {
        let scene = self.scene;
        if !scene.walls.is_empty() {
            let _ = writeln!(self.out, "# walls");
        }
        let mut meshes: Vec<String> = Vec::new();
        for (i, wall) in scene.walls.iter().enumerate() {
            let name = wall
                .name()
                .map(sanitize)
                .unwrap_or_else(|| format!("wall{i}"));
            let ty = self.types.wall_type(wall.material());
            let moving = wall.velocity() != [0.0; 3];
            let primitive = if moving {
                None
            } else {
                self.wall_primitive(wall, ty)
            };
            if let Some(p) = primitive {
                let line = format!(
                    "fix w_{name} all wall/gran {} {p} {MODEL_KEYWORDS}",
                    self.model
                );
                self.mapped(
                    format!("walls (kind = \"{}\", primitive)", wall.kind()),
                    line,
                );
                continue;
            }
            meshes.push(self.write_wall_mesh(i, wall, &name, ty)?);
        }
        if !meshes.is_empty() {
            let line = format!(
                "fix w_meshes all wall/gran {} mesh n_meshes {} meshes {} {MODEL_KEYWORDS}",
                self.model,
                meshes.len(),
                meshes.join(" ")
            );
            self.mapped("walls (meshes)", line);
        }
        if !scene.walls.is_empty() {
            let _ = writeln!(self.out);
        }
        Ok(())
    }

    /// The `primitive …` arguments for a wall of atom type `ty`, if LIGGGHTS has one.
    fn wall_primitive(&self, wall: &Wall, ty: usize) -> Option<String> {
        let d = self.scene.domain;
        match wall {
            Wall::Plane { point, normal, .. } => axis_of(*normal).map(|k| {
                format!(
                    "primitive type {ty} {}plane {}",
                    ["x", "y", "z"][k],
                    f(point[k])
                )
            }),
            Wall::Cylinder {
                base, axis, radius, ..
            } => axis_of(*axis).and_then(|k| {
                let (a, b) = (
                    base[k].min(base[k] + axis[k]),
                    base[k].max(base[k] + axis[k]),
                );
                if a <= d.min[k] && b >= d.max[k] {
                    let o: Vec<usize> = (0..3).filter(|&j| j != k).collect();
                    Some(format!(
                        "primitive type {ty} {}cylinder {} {} {}",
                        ["x", "y", "z"][k],
                        f(*radius),
                        f(base[o[0]]),
                        f(base[o[1]])
                    ))
                } else {
                    None
                }
            }),
            _ => None,
        }
    }

    /// A mesh wall: its STL file, `fix mesh/surface` and (moving walls) `fix move/mesh`;
    /// returns the mesh fix id.
    fn write_wall_mesh(&mut self, i: usize, wall: &Wall, name: &str, ty: usize) -> Result<String> {
        let stl = self.wall_stl(i, wall, name)?;
        let rel = format!("meshes/{name}.stl");
        self.files.push((rel.clone(), stl));
        let mid = format!("mesh_{name}");
        let line = format!("fix {mid} all mesh/surface file {rel} type {ty}");
        self.mapped(format!("walls (kind = \"{}\", mesh)", wall.kind()), line);
        let vel = wall.velocity();
        if vel != [0.0; 3] {
            let line = format!(
                "fix move_{name} all move/mesh mesh {mid} linear {}",
                f3(vel)
            );
            self.mapped("walls.velocity", line);
        }
        Ok(mid)
    }

    /// The STL text of a wall's mesh (planes clipped to the domain, 1 % of rmin tolerance).
    fn wall_stl(&self, i: usize, wall: &Wall, name: &str) -> Result<String> {
        let tris = crate::model::mesh::wall_triangles(self.scene, wall);
        if tris.is_empty() {
            return Err(Error::Input(format!(
                "walls[{i}] (`{name}`): the wall does not intersect the domain"
            )));
        }
        Ok(mesh::stl_ascii(name, &tris))
    }

    /// Initial particles: `create_atoms` + `set atom` per particle.
    fn write_particles(&mut self) -> Result<()> {
        let scene = self.scene;
        if scene.particles.is_empty() {
            return Ok(());
        }
        let w = &mut self.out;
        let _ = writeln!(w, "# particles at t = 0");
        for (k, p) in scene.particles.iter().enumerate() {
            let si = scene.species_index(&p.species).ok_or_else(|| {
                Error::Input(format!(
                    "particles[{k}].species = {}: no such species",
                    p.species
                ))
            })?;
            let sp = &scene.species[si];
            let rho = scene
                .material(&sp.material)
                .map(|m| m.density)
                .unwrap_or(f64::NAN);
            let _ = writeln!(
                w,
                "create_atoms {} single {} units box",
                si + 1,
                f3(p.position)
            );
            let _ = writeln!(
                w,
                "set atom {} diameter {} density {} vx {} vy {} vz {} omegax {} omegay {} omegaz {}",
                k + 1,
                f(sp.diameter),
                f(rho),
                f(p.velocity[0]),
                f(p.velocity[1]),
                f(p.velocity[2]),
                f(p.omega[0]),
                f(p.omega[1]),
                f(p.omega[2])
            );
        }
        self.mapping.push((
            "particles".into(),
            "create_atoms T single x y z units box + set atom N diameter d density ρ vx … omegaz …"
                .into(),
        ));
        let _ = writeln!(self.out);
        Ok(())
    }

    /// The feed: insertion region, particle templates, distribution, `insert/rate/region`.
    fn write_feed(&mut self) -> Result<Option<FeedSetup>> {
        let scene = self.scene;
        let Some(feed) = &scene.feed else {
            return Ok(None);
        };
        let plan = plan_feed(scene, feed, self.dt)?;
        let _ = writeln!(
            self.out,
            "# feed: {} coarse/s, {} fine/s",
            f(plan.rates.0),
            f(plan.rates.1)
        );
        let mut reg = feed.region;
        let mut all_in = "yes";
        if scene.dimension == 2 {
            let y = scene.plane_y();
            let d = scene.domain;
            let eps = 1e-9 * (d.max[1] - d.min[1]);
            reg.min[1] = y - eps;
            reg.max[1] = y + eps;
            all_in = "no";
        }
        let line = format!(
            "region feed block {} {} {} {} {} {} units box{}",
            f(reg.min[0]),
            f(reg.max[0]),
            f(reg.min[1]),
            f(reg.max[1]),
            f(reg.min[2]),
            f(reg.max[2]),
            self.region_tail()
        );
        self.mapped("feed.region", line);
        let mut templates = self.write_feed_templates(&feed.coarse, plan.rates.0, 0, &plan)?;
        if let Some(fine) = &feed.fine
            && plan.rates.1 > 0.0
        {
            templates.extend(self.write_feed_templates(fine, plan.rates.1, 1, &plan)?);
        }
        let line = format!(
            "fix feed_mix all particledistribution/discrete/numberbased {} {} {}",
            self.seeds[2],
            templates.len(),
            templates
                .iter()
                .map(|(id, wt)| format!("{id} {}", f(*wt)))
                .collect::<Vec<_>>()
                .join(" ")
        );
        self.mapped("feed.coarse, feed.fine, feed.mixing_ratio", line);
        let start = if plan.start_step > 0 {
            format!(" start {}", plan.start_step)
        } else {
            String::new()
        };
        let fix_line = format!(
            "distributiontemplate feed_mix particlerate {} insert_every {}{start} overlapcheck yes all_in {all_in} vel constant {} region feed",
            f(plan.total_rate),
            plan.insert_every,
            f3(feed.velocity)
        );
        let line = format!(
            "fix feed all insert/rate/region seed {} nparticles {} {fix_line}",
            self.seeds[3], plan.nparticles
        );
        self.mapped(
            "feed.volume_rate / feed.rates, feed.velocity, feed.start, feed.stop",
            line,
        );
        let _ = writeln!(self.out);
        Ok(Some(FeedSetup {
            plan,
            fix_line,
            region: reg,
        }))
    }

    /// One feed species' `particletemplate/sphere` (seed `seeds[k]`), or one per size class
    /// of a polydisperse species (the first with `seeds[k]`, the others with the extra
    /// seeds after the first 8, in species order), each with its share of the species'
    /// number fraction; returns (id, fraction) per template.
    fn write_feed_templates(
        &mut self,
        name: &str,
        rate: f64,
        k: usize,
        plan: &FeedPlan,
    ) -> Result<Vec<(String, f64)>> {
        let scene = self.scene;
        let si = scene
            .species_index(name)
            .ok_or_else(|| Error::Input(format!("feed: no species `{name}`")))?;
        let sp = &scene.species[si];
        let rho = scene
            .material(&sp.material)
            .map(|m| m.density)
            .unwrap_or(f64::NAN);
        let id = format!("tpl_{}", sanitize(&sp.name));
        if !sp.polydisperse() {
            let _ = writeln!(
                self.out,
                "fix {id} all particletemplate/sphere {} atom_type {} density constant {} radius constant {}",
                self.seeds[k],
                si + 1,
                f(rho),
                f(sp.radius())
            );
            return Ok(vec![(id, rate / plan.total_rate)]);
        }
        let classes = sp.class_diameters();
        let extra0 = extra_seeds_before(scene, si);
        let share = rate / plan.total_rate / classes.len() as f64;
        let mut out = Vec::with_capacity(classes.len());
        for (c, d) in classes.iter().enumerate() {
            let idc = format!("{id}_{c}");
            let seed = if c == 0 {
                self.seeds[k]
            } else {
                self.seeds[extra0 + c - 1]
            };
            let line = format!(
                "fix {idc} all particletemplate/sphere {seed} atom_type {} density constant {} radius constant {}",
                si + 1,
                f(rho),
                f(0.5 * d)
            );
            self.mapped(format!("species.{}.size_spread (class {c})", sp.name), line);
            out.push((idc, share));
        }
        Ok(out)
    }

    /// Integration and output: `nve/sphere`, planar `setforce`, energy computes, the tank's
    /// heap-top probe, thermo, the time-step check and frame dumps.
    fn write_output(&mut self) -> OutputPlan<'a> {
        let scene = self.scene;
        let _ = writeln!(self.out, "# integration and output");
        let _ = writeln!(self.out, "fix integrate all nve/sphere");
        if scene.dimension == 2 {
            let _ = writeln!(self.out, "fix planar all setforce NULL 0.0 NULL");
        }
        let out_steps = self.output_every.unwrap_or(0);
        let thermo_steps = if out_steps > 0 {
            out_steps.min((self.steps / 20).max(1))
        } else {
            (self.steps / 100).max(1)
        };
        let tank = self.movable_tank();
        let _ = writeln!(self.out, "compute ke all ke");
        let _ = writeln!(self.out, "compute erot all erotate/sphere");
        let _ = writeln!(self.out, "variable ke_total equal c_ke+c_erot");
        let mut thermo_cols = "step time atoms c_ke c_erot v_ke_total".to_string();
        if let Some((feed, _)) = tank {
            thermo_cols.push_str(" c_tank_top");
            self.write_tank_probe(feed);
        }
        self.mapped(
            "(thermo: kinetic energy)",
            format!("thermo_style custom {thermo_cols}"),
        );
        let _ = writeln!(self.out, "thermo {thermo_steps}");
        let _ = writeln!(
            self.out,
            "thermo_modify lost ignore norm no format float %.12g"
        );
        let dt_frac = scene
            .rayleigh_time()
            .map(|(t, _)| self.dt / t)
            .unwrap_or(0.2);
        let line = format!(
            "fix dt_check all check/timestep/gran {thermo_steps} {} 0.2",
            f((dt_frac * 1.01 * 1e6).round() / 1e6)
        );
        self.mapped("run.time_step_fraction (cross-check)", line);
        if out_steps > 0 {
            let line = format!(
                "dump frames all custom {out_steps} {FRAME_DUMP_PREFIX}*.heapseg {DUMP_COLUMNS}"
            );
            self.mapped("run.output_interval", line);
            let _ = writeln!(self.out, "dump_modify frames format \"{DUMP_FORMAT}\"");
        }
        let _ = writeln!(self.out);
        OutputPlan {
            out_steps,
            thermo_steps,
            tank,
        }
    }

    /// The feed and its tank if the deck can move it (gravity along −z), else a warning.
    fn movable_tank(&mut self) -> Option<(&'a Feed, Tank)> {
        let scene = self.scene;
        let g = scene.gravity;
        let gmag = mesh_norm(g);
        let tank = scene.feed.as_ref().and_then(|f| f.tank.map(|t| (f, t)));
        match tank {
            Some((feed, t)) if gmag > 0.0 && axis_of(g) == Some(2) && g[2] < 0.0 => Some((feed, t)),
            Some(_) => {
                self.warnings.push("feed.tank: the moving tank needs gravity along −z; the insertion region stays where it is".into());
                None
            }
            None => None,
        }
    }

    /// The tank's heap-top probe: `tank_zlo`, the per-atom `tank_h` and `compute tank_top`.
    fn write_tank_probe(&mut self, feed: &Feed) {
        let scene = self.scene;
        let d = scene.domain;
        let w = &mut self.out;
        let rmax = scene
            .species
            .iter()
            .map(|s| s.radius())
            .fold(0.0f64, f64::max);
        let _ = writeln!(
            w,
            "# the feed tank: heap top = highest particle top under the insertion region (its footprint, below its bottom) moving slower than 0.1 m/s"
        );
        let _ = writeln!(w, "variable tank_zlo equal {}", f(feed.region.min[2]));
        // within the region's horizontal footprint, as the native engine's tank
        let r = feed.region;
        let mut footprint = format!("(x>={})*(x<={})", f(r.min[0]), f(r.max[0]));
        if scene.dimension == 3 {
            footprint.push_str(&format!("*(y>={})*(y<={})", f(r.min[1]), f(r.max[1])));
        }
        let _ = writeln!(
            w,
            "variable tank_h atom \"(z+{}-({}))*((vx*vx+vy*vy+vz*vz)<0.01)*(z<v_tank_zlo)*{footprint}\"",
            f(rmax),
            f(d.min[2])
        );
        let _ = writeln!(w, "compute tank_top all reduce max v_tank_h");
    }

    /// Run control: the tank's feed chunks, the settle test or a plain `run`, the final
    /// dump and the stop marker.
    fn write_run(&mut self, feed: Option<&FeedSetup>, output: &OutputPlan<'a>) {
        let (dt, steps) = (self.dt, self.steps);
        let _ = writeln!(self.out, "# run: {} steps of {} s", steps, f(dt));
        let _ = writeln!(self.out, "variable heapseg_stop string duration");
        let feed_stop_step = feed.map(|fs| fs.plan.stop_step).unwrap_or(0).min(steps);
        let mut cur: u64 = 0;
        if let (Some((feed, tk)), Some(fs)) = (output.tank, feed)
            && feed_stop_step / ((0.01 / dt).round() as u64).max(1) > 0
        {
            cur = self.write_tank_loop(feed, tk, fs, feed_stop_step);
        }
        self.write_settle(cur, output);
        let line = format!(
            "write_dump all custom {FINAL_DUMP} {DUMP_COLUMNS} modify format \"{DUMP_FORMAT}\""
        );
        self.mapped("(final frame)", line);
        let _ = writeln!(self.out, "print \"{STOP_MARKER}${{heapseg_stop}}\"");
    }

    /// The tank: the feed runs in 0.01 s chunks, moving the insertion region up when the
    /// heap comes close; returns the step reached.
    fn write_tank_loop(
        &mut self,
        feed: &Feed,
        tk: Tank,
        fs: &FeedSetup,
        feed_stop_step: u64,
    ) -> u64 {
        let scene = self.scene;
        let d = scene.domain;
        let (plan, reg) = (&fs.plan, fs.region);
        let region_tail = self.region_tail();
        let chunk = ((0.01 / self.dt).round() as u64).max(1);
        let n_chunks = feed_stop_step / chunk;
        let coarse_d = scene
            .species_by_name(&feed.coarse)
            .map(|s| s.diameter)
            .unwrap_or(0.0);
        let h = feed.region.max[2] - feed.region.min[2];
        let zmax_allowed = d.max[2] - h;
        let w = &mut self.out;
        let _ = writeln!(
            w,
            "# the tank: every {chunk} steps, if the heap top is closer than {} coarse diameters below the insertion region, move the region to {} diameters above it",
            f(tk.clearance_min),
            f(tk.clearance_max)
        );
        let _ = writeln!(w, "variable tank_done equal 0");
        let _ = writeln!(w, "variable tank_i loop {n_chunks}");
        let _ = writeln!(w, "label tank_loop");
        let _ = writeln!(w, "run {chunk}");
        let _ = writeln!(
            w,
            "variable tank_gap equal v_tank_zlo-({}+c_tank_top)",
            f(d.min[2])
        );
        let _ = writeln!(
            w,
            "if \"${{tank_gap}} >= {}\" then \"jump SELF tank_next\"",
            f(tk.clearance_min * coarse_d)
        );
        let _ = writeln!(w, "variable tank_sum equal ${{tank_done}}+f_feed[1]");
        let _ = writeln!(w, "variable tank_done equal ${{tank_sum}}");
        let _ = writeln!(w, "unfix feed");
        // min(a, b) spelled out: LAMMPS reads min() as a reduction over a vector
        let a = format!(
            "({}+c_tank_top+{})",
            f(d.min[2]),
            f(tk.clearance_max * coarse_d)
        );
        let b = f(zmax_allowed);
        let _ = writeln!(w, "variable tank_new equal {a}*({a}<={b})+{b}*({a}>{b})");
        let _ = writeln!(w, "variable tank_zlo equal ${{tank_new}}");
        let _ = writeln!(w, "variable tank_zhi equal ${{tank_zlo}}+{}", f(h));
        let _ = writeln!(w, "region feed delete");
        let _ = writeln!(
            w,
            "region feed block {} {} {} {} ${{tank_zlo}} ${{tank_zhi}} units box{region_tail}",
            f(reg.min[0]),
            f(reg.max[0]),
            f(reg.min[1]),
            f(reg.max[1]),
        );
        let _ = writeln!(
            w,
            "variable tank_left equal {}-${{tank_done}}",
            plan.nparticles
        );
        let _ = writeln!(
            w,
            "print \"heapseg: tank z=${{tank_zlo}} left=${{tank_left}}\""
        );
        let _ = writeln!(w, "if \"${{tank_left}} < 1\" then \"jump SELF tank_next\"");
        let _ = writeln!(
            w,
            "fix feed all insert/rate/region seed {} nparticles ${{tank_left}} {}",
            self.seeds[4],
            fs.fix_line
                .replace(&format!(" start {}", plan.start_step), "")
        );
        let _ = writeln!(w, "label tank_next");
        let _ = writeln!(w, "next tank_i");
        let _ = writeln!(w, "jump SELF tank_loop");
        self.mapping.push((
            "feed.tank".into(),
            "run in chunks; `unfix feed` + `region feed delete` + new region/insert fix when the gap is below clearance_min".into(),
        ));
        n_chunks * chunk
    }

    /// From step `cur` to the end: chunks with the kinetic-energy settle test, or one `run`.
    fn write_settle(&mut self, mut cur: u64, output: &OutputPlan<'a>) {
        let scene = self.scene;
        let (dt, steps) = (self.dt, self.steps);
        let Some(st) = scene.run.settle else {
            self.mapped("run.duration", format!("run {steps} upto"));
            return;
        };
        let t = st.after.unwrap_or_else(|| {
            scene
                .feed
                .as_ref()
                .map(|f| f.stop_time(&scene.run))
                .unwrap_or(0.0)
        });
        let after = ((t / dt).round() as u64).min(steps).max(cur);
        let w = &mut self.out;
        if after > cur {
            let _ = writeln!(w, "run {after} upto");
            cur = after;
        }
        let chunk = if output.out_steps > 0 {
            output.out_steps
        } else {
            output.thermo_steps
        }
        .max(1);
        let n_chunks = (steps - cur) / chunk;
        let line = format!(
            "if \"${{ke_total}} < {}\" then \"variable heapseg_stop string settled\" \"jump SELF heapseg_done\"",
            f(st.kinetic_energy)
        );
        self.mapping.push(("run.settle".into(), line.clone()));
        if n_chunks > 0 {
            let _ = writeln!(w, "variable heapseg_i loop {n_chunks}");
            let _ = writeln!(w, "label heapseg_settle");
            let _ = writeln!(w, "run {chunk}");
            let _ = writeln!(w, "{line}");
            let _ = writeln!(w, "next heapseg_i");
            let _ = writeln!(w, "jump SELF heapseg_settle");
        }
        if steps > cur + n_chunks * chunk || cur == 0 {
            let _ = writeln!(w, "run {steps} upto");
        }
        let _ = writeln!(w, "label heapseg_done");
    }

    /// The finished deck: the warnings go into the header as a NOTE block.
    fn finish(mut self, feed: Option<&FeedSetup>) -> Deck {
        if !self.warnings.is_empty() {
            let mut head = String::from("#\n# NOTE: what this deck cannot express exactly:\n");
            for x in &self.warnings {
                let _ = writeln!(head, "#   - {x}");
            }
            self.out.insert_str(self.warn_pos, &head);
        }
        Deck {
            input: self.out,
            files: self.files,
            warnings: self.warnings,
            mapping: self.mapping,
            processors: self.procs,
            dt: self.dt,
            steps: self.steps,
            feed_particles: feed.map(|fs| fs.plan.nparticles),
        }
    }
}

/// A `fix property/global … peratomtypepair` table (one row per line).
fn property_table(name: &str, id: &str, t: &[Vec<f64>]) -> String {
    let nt = t.len();
    let mut out = format!("fix {id} all property/global {name} peratomtypepair {nt} &\n");
    for (i, row) in t.iter().enumerate() {
        let vals: Vec<String> = row.iter().map(|x| f(*x)).collect();
        let _ = write!(
            out,
            "    {}{}",
            vals.join(" "),
            if i + 1 < nt { " &\n" } else { "\n" }
        );
    }
    out
}
