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
//! - **Normal force**: `limitForce on` everywhere: LIGGGHTS' default lets the EDEM
//!   dashpot pull at the end of a contact; heapseg's native engine clamps F_n ≥ 0, and
//!   only with the clamp do the two codes integrate the same equation (e = 0.5 rebounds
//!   at 0.550 with the clamp, at exactly 0.5 without).
//! - **Restitution**: LIGGGHTS' β(e) is the EDEM form, so `restitution_mode = "edem"`
//!   passes e unchanged; `"effective"` passes the input whose β is the native engine's
//!   corrected β ([`super::restitution::deck_restitution`]).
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
use crate::scene::{Feed, RestitutionMode, RollingModel, Scene, Wall};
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
    let dmax = scene
        .species
        .iter()
        .map(|s| s.diameter)
        .fold(0.0f64, f64::max);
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
        let lig = if m == RollingModel::Cdt {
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
        .any(|p| p.effective_rolling() == RollingModel::Cdt);
    Ok((used.unwrap_or(RollingModel::None), own))
}

fn model_string(rolling: RollingModel) -> &'static str {
    match rolling {
        RollingModel::None => "model hertz tangential history",
        RollingModel::Cdt | RollingModel::CdtRelative => {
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
    let nparticles = (total_rate * (stop - start).max(0.0)).round() as u64;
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

/// Generate the deck of `scene`.
pub fn generate(scene: &Scene, opts: &DeckOptions) -> Result<Deck> {
    let dt = scene
        .time_step()
        .filter(|d| *d > 0.0 && d.is_finite())
        .ok_or_else(|| Error::Input("run: the scene has no usable time step".into()))?;
    let steps = (scene.run.duration / dt).round() as u64;
    let types = Types::new(scene);
    let nt = types.n();
    let (rolling, own_cdt) = rolling_of(scene)?;
    let model = model_string(rolling);
    let mut warnings: Vec<String> = Vec::new();
    let mut mapping: Vec<(String, String)> = Vec::new();
    let mut files: Vec<(String, String)> = Vec::new();
    if own_cdt {
        warnings.push("rolling_model = \"cdt\" (the report's Eq. 35: own angular velocity, |Fn|, distance to the contact point) has no LIGGGHTS equivalent; this deck uses LIGGGHTS `rolling_friction cdt` (relative angular velocity, elastic part of Fn, effective radius R*), i.e. heapseg's \"cdt-relative\"".into());
    }
    if scene.dimension == 2 {
        check_planar_walls(scene)?;
    }
    let procs = processor_grid(scene, opts.ranks);

    let mut s = String::new();
    let w = &mut s;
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
    let deck_warn_pos = w.len();
    let _ = writeln!(w, "#");
    let _ = writeln!(w, "# atom types:");
    for (k, l) in types.label.iter().enumerate() {
        let _ = writeln!(w, "#   {} = {l}", k + 1);
    }
    if opts.ranks <= 1 {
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
    let _ = writeln!(w, "units si");
    let _ = writeln!(w, "atom_style granular");
    let _ = writeln!(w, "atom_modify map array");
    let _ = writeln!(w, "boundary f f f");
    let _ = writeln!(w, "newton off");
    let _ = writeln!(w, "communicate single vel yes");
    mapping.push((
        "dimension".into(),
        if scene.dimension == 2 {
            "3D deck + `fix planar all setforce NULL 0.0 NULL`".into()
        } else {
            "(3D is LIGGGHTS' default)".into()
        },
    ));
    if opts.ranks > 1 {
        let line = format!("processors {} {} {}", procs[0], procs[1], procs[2]);
        let _ = writeln!(w, "{line}");
        mapping.push(("--np N (heapseg run)".into(), line));
    }
    let youngs: Vec<f64> = types
        .material
        .iter()
        .map(|m| scene.material(m).map(|x| x.youngs()).unwrap_or(f64::NAN))
        .collect();
    if youngs.iter().any(|e| *e < 5e6) {
        let _ = writeln!(w, "soft_particles yes");
        mapping.push((
            "materials.youngs_modulus < 5e6".into(),
            "soft_particles yes".into(),
        ));
    }
    if youngs.iter().any(|e| *e > 1e9) {
        let _ = writeln!(w, "hard_particles yes");
        mapping.push((
            "materials.youngs_modulus > 1e9".into(),
            "hard_particles yes".into(),
        ));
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
    let _ = writeln!(w, "{line}");
    mapping.push(("domain.min, domain.max".into(), line));
    let _ = writeln!(w, "create_box {nt} domain");
    let dmin = scene
        .species
        .iter()
        .map(|s| s.diameter)
        .fold(f64::INFINITY, f64::min);
    let skin = scene.run.skin.unwrap_or(0.1) * dmin;
    let line = format!("neighbor {} bin", f(skin));
    let _ = writeln!(w, "{line}");
    mapping.push(("run.skin".into(), line));
    let _ = writeln!(w, "neigh_modify delay 0");
    let _ = writeln!(w);

    // Materials.
    let _ = writeln!(
        w,
        "# materials (per atom type) and contact pairs (per type pair)"
    );
    let nus: Vec<f64> = types
        .material
        .iter()
        .map(|m| {
            scene
                .material(m)
                .map(|x| x.poisson_ratio)
                .unwrap_or(f64::NAN)
        })
        .collect();
    let line = format!(
        "fix m_youngs all property/global youngsModulus peratomtype {}",
        youngs.iter().map(|x| f(*x)).collect::<Vec<_>>().join(" ")
    );
    let _ = writeln!(w, "{line}");
    mapping.push(("materials.youngs_modulus / shear_modulus".into(), line));
    let line = format!(
        "fix m_poisson all property/global poissonsRatio peratomtype {}",
        nus.iter().map(|x| f(*x)).collect::<Vec<_>>().join(" ")
    );
    let _ = writeln!(w, "{line}");
    mapping.push(("materials.poisson_ratio".into(), line));
    // pair tables
    let mut e_tab = vec![vec![0.5; nt]; nt];
    let mut mu_tab = vec![vec![0.0; nt]; nt];
    let mut mur_tab = vec![vec![0.0; nt]; nt];
    let mut unused: Vec<String> = Vec::new();
    let mut corrected: Vec<String> = Vec::new();
    for i in 0..nt {
        for j in 0..nt {
            match scene.pair(&types.material[i], &types.material[j]) {
                Some(p) => {
                    let e = match p.restitution_mode {
                        RestitutionMode::Edem => p.restitution,
                        RestitutionMode::Effective => {
                            let e_in = restitution::deck_restitution(
                                p.restitution,
                                RestitutionMode::Effective,
                            );
                            let note = format!(
                                "{}/{}: e = {} → {}",
                                p.materials[0],
                                p.materials[1],
                                p.restitution,
                                f(e_in)
                            );
                            if !corrected.contains(&note) {
                                corrected.push(note);
                            }
                            e_in
                        }
                    };
                    e_tab[i][j] = e;
                    mu_tab[i][j] = p.friction;
                    mur_tab[i][j] = if p.effective_rolling() == RollingModel::None {
                        0.0
                    } else {
                        p.rolling_friction
                    };
                }
                None => {
                    if i <= j {
                        unused.push(format!("{}–{}", i + 1, j + 1));
                    }
                }
            }
        }
    }
    if !corrected.is_empty() {
        let _ = writeln!(
            w,
            "# restitution_mode = \"effective\": inputs corrected so the Hertz collision rebounds with e: {}",
            corrected.join("; ")
        );
    }
    if !unused.is_empty() {
        let _ = writeln!(
            w,
            "# type pairs {} never touch (no scene pair): placeholder e = 0.5, mu = 0, mu_r = 0",
            unused.join(", ")
        );
    }
    let table = |name: &str, id: &str, t: &Vec<Vec<f64>>| {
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
    };
    let t = table("coefficientRestitution", "m_restitution", &e_tab);
    w.push_str(&t);
    mapping.push((
        "pairs.restitution (+ restitution_mode)".into(),
        t.lines().next().unwrap_or("").to_string(),
    ));
    let t = table("coefficientFriction", "m_friction", &mu_tab);
    w.push_str(&t);
    mapping.push((
        "pairs.friction".into(),
        t.lines().next().unwrap_or("").to_string(),
    ));
    if rolling != RollingModel::None {
        let t = table("coefficientRollingFriction", "m_rolling", &mur_tab);
        w.push_str(&t);
        mapping.push((
            "pairs.rolling_friction".into(),
            t.lines().next().unwrap_or("").to_string(),
        ));
    }
    let line = format!("pair_style gran {model} {MODEL_KEYWORDS}");
    let _ = writeln!(w, "{line}");
    mapping.push(("pairs.rolling_model".into(), line));
    let _ = writeln!(w, "pair_coeff * *");
    let line = format!("timestep {}", f(dt));
    let _ = writeln!(w, "{line}");
    mapping.push(("run.time_step / run.time_step_fraction".into(), line));
    let g = scene.gravity;
    let gmag = mesh_norm(g);
    if gmag > 0.0 {
        let line = format!(
            "fix gravity all gravity {} vector {}",
            f(gmag),
            f3([g[0] / gmag, g[1] / gmag, g[2] / gmag])
        );
        let _ = writeln!(w, "{line}");
        mapping.push(("gravity".into(), line));
    }
    let _ = writeln!(w);

    // Walls.
    if !scene.walls.is_empty() {
        let _ = writeln!(w, "# walls");
    }
    let rmin = 0.5 * dmin;
    let mut meshes: Vec<String> = Vec::new();
    for (i, wall) in scene.walls.iter().enumerate() {
        let name = wall
            .name()
            .map(sanitize)
            .unwrap_or_else(|| format!("wall{i}"));
        let ty = types.wall_type(wall.material());
        let vel = wall.velocity();
        let moving = vel != [0.0; 3];
        let fixid = format!("w_{name}");
        // primitive?
        let primitive = if moving {
            None
        } else {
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
        };
        if let Some(p) = primitive {
            let line = format!("fix {fixid} all wall/gran {model} {p} {MODEL_KEYWORDS}");
            let _ = writeln!(w, "{line}");
            mapping.push((
                format!("walls (kind = \"{}\", primitive)", wall.kind()),
                line,
            ));
            continue;
        }
        let tol = 0.01 * rmin;
        let tris = match wall {
            Wall::Plane { point, normal, .. } => mesh::plane_in_box(*point, *normal, d.min, d.max),
            Wall::Rectangle {
                corner,
                edge_a,
                edge_b,
                ..
            } => mesh::parallelogram(*corner, *edge_a, *edge_b),
            Wall::Cylinder {
                base, axis, radius, ..
            } => mesh::frustum(
                *base,
                *axis,
                *radius,
                *radius,
                mesh::segments_for(*radius, tol),
            ),
            Wall::Cone {
                base,
                axis,
                radius_base,
                radius_top,
                ..
            } => mesh::frustum(
                *base,
                *axis,
                *radius_base,
                *radius_top,
                mesh::segments_for(radius_base.max(*radius_top), tol),
            ),
        };
        if tris.is_empty() {
            return Err(Error::Input(format!(
                "walls[{i}] (`{name}`): the wall does not intersect the domain"
            )));
        }
        let rel = format!("meshes/{name}.stl");
        files.push((rel.clone(), mesh::stl_ascii(&name, &tris)));
        let mid = format!("mesh_{name}");
        let line = format!("fix {mid} all mesh/surface file {rel} type {ty}");
        let _ = writeln!(w, "{line}");
        mapping.push((format!("walls (kind = \"{}\", mesh)", wall.kind()), line));
        if moving {
            let line = format!(
                "fix move_{name} all move/mesh mesh {mid} linear {}",
                f3(vel)
            );
            let _ = writeln!(w, "{line}");
            mapping.push(("walls.velocity".into(), line));
        }
        meshes.push(mid);
    }
    if !meshes.is_empty() {
        let line = format!(
            "fix w_meshes all wall/gran {model} mesh n_meshes {} meshes {} {MODEL_KEYWORDS}",
            meshes.len(),
            meshes.join(" ")
        );
        let _ = writeln!(w, "{line}");
        mapping.push(("walls (meshes)".into(), line));
    }
    if !scene.walls.is_empty() {
        let _ = writeln!(w);
    }

    // Initial particles.
    if !scene.particles.is_empty() {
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
        mapping.push((
            "particles".into(),
            "create_atoms T single x y z units box + set atom N diameter d density ρ vx … omegaz …"
                .into(),
        ));
        let _ = writeln!(w);
    }

    // Feed.
    let seeds = primes_from(scene.run.seed, 8);
    let mut feed_plan: Option<FeedPlan> = None;
    let mut feed_fix_line = String::new();
    let mut feed_reg = None;
    if let Some(feed) = &scene.feed {
        let plan = plan_feed(scene, feed, dt)?;
        let _ = writeln!(
            w,
            "# feed: {} coarse/s, {} fine/s",
            f(plan.rates.0),
            f(plan.rates.1)
        );
        let mut reg = feed.region;
        let mut all_in = "yes";
        if scene.dimension == 2 {
            let y = scene.plane_y();
            let eps = 1e-9 * (d.max[1] - d.min[1]);
            reg.min[1] = y - eps;
            reg.max[1] = y + eps;
            all_in = "no";
        }
        // LIGGGHTS refuses insertion regions below 1e-10 m³ unless told otherwise
        let region_tail = if scene.dimension == 2 {
            " volume_limit 1e-20"
        } else {
            ""
        };
        let line = format!(
            "region feed block {} {} {} {} {} {} units box{region_tail}",
            f(reg.min[0]),
            f(reg.max[0]),
            f(reg.min[1]),
            f(reg.max[1]),
            f(reg.min[2]),
            f(reg.max[2])
        );
        let _ = writeln!(w, "{line}");
        mapping.push(("feed.region".into(), line));
        let mut templates: Vec<(String, f64)> = Vec::new();
        let mut add_template = |name: &str, rate: f64, k: usize, w: &mut String| -> Result<()> {
            let si = scene
                .species_index(name)
                .ok_or_else(|| Error::Input(format!("feed: no species `{name}`")))?;
            let sp = &scene.species[si];
            let rho = scene
                .material(&sp.material)
                .map(|m| m.density)
                .unwrap_or(f64::NAN);
            let id = format!("tpl_{}", sanitize(&sp.name));
            let _ = writeln!(
                w,
                "fix {id} all particletemplate/sphere {} atom_type {} density constant {} radius constant {}",
                seeds[k],
                si + 1,
                f(rho),
                f(sp.radius())
            );
            templates.push((id, rate / plan.total_rate));
            Ok(())
        };
        add_template(&feed.coarse, plan.rates.0, 0, w)?;
        if let Some(fine) = &feed.fine
            && plan.rates.1 > 0.0
        {
            add_template(fine, plan.rates.1, 1, w)?;
        }
        let line = format!(
            "fix feed_mix all particledistribution/discrete/numberbased {} {} {}",
            seeds[2],
            templates.len(),
            templates
                .iter()
                .map(|(id, wt)| format!("{id} {}", f(*wt)))
                .collect::<Vec<_>>()
                .join(" ")
        );
        let _ = writeln!(w, "{line}");
        mapping.push(("feed.coarse, feed.fine, feed.mixing_ratio".into(), line));
        let start = if plan.start_step > 0 {
            format!(" start {}", plan.start_step)
        } else {
            String::new()
        };
        feed_fix_line = format!(
            "distributiontemplate feed_mix particlerate {} insert_every {}{start} overlapcheck yes all_in {all_in} vel constant {} region feed",
            f(plan.total_rate),
            plan.insert_every,
            f3(feed.velocity)
        );
        let line = format!(
            "fix feed all insert/rate/region seed {} nparticles {} {feed_fix_line}",
            seeds[3], plan.nparticles
        );
        let _ = writeln!(w, "{line}");
        mapping.push((
            "feed.volume_rate / feed.rates, feed.velocity, feed.start, feed.stop".into(),
            line,
        ));
        feed_plan = Some(plan);
        feed_reg = Some(reg);
        let _ = writeln!(w);
    }

    // Integration and output.
    let _ = writeln!(w, "# integration and output");
    let _ = writeln!(w, "fix integrate all nve/sphere");
    if scene.dimension == 2 {
        let _ = writeln!(w, "fix planar all setforce NULL 0.0 NULL");
    }
    let out_steps = if scene.run.output_interval > 0.0 {
        ((scene.run.output_interval / dt).round() as u64).max(1)
    } else {
        0
    };
    let thermo_steps = if out_steps > 0 {
        out_steps.min((steps / 20).max(1))
    } else {
        (steps / 100).max(1)
    };
    let tank = scene.feed.as_ref().and_then(|f| f.tank.map(|t| (f, t)));
    let tank = match tank {
        Some((feed, t)) if gmag > 0.0 && axis_of(g) == Some(2) && g[2] < 0.0 => Some((feed, t)),
        Some(_) => {
            warnings.push("feed.tank: the moving tank needs gravity along −z; the insertion region stays where it is".into());
            None
        }
        None => None,
    };
    let _ = writeln!(w, "compute ke all ke");
    let _ = writeln!(w, "compute erot all erotate/sphere");
    let _ = writeln!(w, "variable ke_total equal c_ke+c_erot");
    let mut thermo_cols = "step time atoms c_ke c_erot v_ke_total".to_string();
    if tank.is_some() {
        thermo_cols.push_str(" c_tank_top");
    }
    if let Some((feed, _)) = tank {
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
    let line = format!("thermo_style custom {thermo_cols}");
    let _ = writeln!(w, "{line}");
    mapping.push(("(thermo: kinetic energy)".into(), line));
    let _ = writeln!(w, "thermo {thermo_steps}");
    let _ = writeln!(w, "thermo_modify lost ignore norm no format float %.12g");
    let dt_frac = scene.rayleigh_time().map(|(t, _)| dt / t).unwrap_or(0.2);
    let line = format!(
        "fix dt_check all check/timestep/gran {thermo_steps} {} 0.2",
        f((dt_frac * 1.01 * 1e6).round() / 1e6)
    );
    let _ = writeln!(w, "{line}");
    mapping.push(("run.time_step_fraction (cross-check)".into(), line));
    if out_steps > 0 {
        let line = format!(
            "dump frames all custom {out_steps} {FRAME_DUMP_PREFIX}*.heapseg {DUMP_COLUMNS}"
        );
        let _ = writeln!(w, "{line}");
        mapping.push(("run.output_interval".into(), line));
        let _ = writeln!(w, "dump_modify frames format \"{DUMP_FORMAT}\"");
    }
    let _ = writeln!(w);

    // Run.
    let _ = writeln!(w, "# run: {} steps of {} s", steps, f(dt));
    let _ = writeln!(w, "variable heapseg_stop string duration");
    let feed_stop_step = feed_plan
        .as_ref()
        .map(|p| p.stop_step)
        .unwrap_or(0)
        .min(steps);
    let mut cur: u64 = 0;
    if let (Some((feed, tk)), Some(plan), Some(reg)) = (tank, &feed_plan, feed_reg)
        && feed_stop_step / ((0.01 / dt).round() as u64).max(1) > 0
    {
        let chunk = ((0.01 / dt).round() as u64).max(1);
        let n_chunks = feed_stop_step / chunk;
        let coarse_d = scene
            .species_by_name(&feed.coarse)
            .map(|s| s.diameter)
            .unwrap_or(0.0);
        let h = feed.region.max[2] - feed.region.min[2];
        let zmax_allowed = d.max[2] - h;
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
            "region feed block {} {} {} {} ${{tank_zlo}} ${{tank_zhi}} units box{}",
            f(reg.min[0]),
            f(reg.max[0]),
            f(reg.min[1]),
            f(reg.max[1]),
            if scene.dimension == 2 {
                " volume_limit 1e-20"
            } else {
                ""
            }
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
            seeds[4],
            feed_fix_line.replace(&format!(" start {}", plan.start_step), "")
        );
        let _ = writeln!(w, "label tank_next");
        let _ = writeln!(w, "next tank_i");
        let _ = writeln!(w, "jump SELF tank_loop");
        cur = n_chunks * chunk;
        mapping.push((
            "feed.tank".into(),
            "run in chunks; `unfix feed` + `region feed delete` + new region/insert fix when the gap is below clearance_min".into(),
        ));
    }
    let settle_after_step = scene.run.settle.map(|st| {
        let t = st.after.unwrap_or_else(|| {
            scene
                .feed
                .as_ref()
                .map(|f| f.stop_time(&scene.run))
                .unwrap_or(0.0)
        });
        ((t / dt).round() as u64).min(steps)
    });
    match scene.run.settle {
        Some(st) => {
            let after = settle_after_step.unwrap_or(0).max(cur);
            if after > cur {
                let _ = writeln!(w, "run {after} upto");
                cur = after;
            }
            let chunk = if out_steps > 0 {
                out_steps
            } else {
                thermo_steps
            }
            .max(1);
            let n_chunks = (steps - cur) / chunk;
            let line = format!(
                "if \"${{ke_total}} < {}\" then \"variable heapseg_stop string settled\" \"jump SELF heapseg_done\"",
                f(st.kinetic_energy)
            );
            mapping.push(("run.settle".into(), line.clone()));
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
        None => {
            let line = format!("run {steps} upto");
            let _ = writeln!(w, "{line}");
            mapping.push(("run.duration".into(), line));
        }
    }
    let line = format!(
        "write_dump all custom {FINAL_DUMP} {DUMP_COLUMNS} modify format \"{DUMP_FORMAT}\""
    );
    let _ = writeln!(w, "{line}");
    mapping.push(("(final frame)".into(), line));
    let _ = writeln!(w, "print \"{STOP_MARKER}${{heapseg_stop}}\"");

    // header warnings
    if !warnings.is_empty() {
        let mut head = String::from("#\n# NOTE: what this deck cannot express exactly:\n");
        for x in &warnings {
            let _ = writeln!(head, "#   - {x}");
        }
        s.insert_str(deck_warn_pos, &head);
    }
    Ok(Deck {
        input: s,
        files,
        warnings,
        mapping,
        processors: procs,
        dt,
        steps,
        feed_particles: feed_plan.as_ref().map(|p| p.nparticles),
    })
}
