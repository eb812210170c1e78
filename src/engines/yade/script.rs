//! Scene → YADE 2023.02a Python script (plus the feed schedule it reads).
//!
//! The script holds only what the scene needs: the moment law and its fix-up runner only
//! when some pair has μr > 0, facets only for walls `utils.wall` cannot express, the feed
//! runner only with a feed, a `VTKRecorder` only when asked for.
//!
//! # Mapping decisions (each checked against the installed YADE 2023.02a; see
//! `docs/yade-mapping.md`)
//! - **Force law**: `Ip2_FrictMat_FrictMat_MindlinPhys` + `Law2_ScGeom_MindlinPhys_Mindlin`.
//!   YADE's k_n = 4/3 E* √R* and k_s = 8 G* √R* with G* = 1/((2 − ν_a)/G_a + (2 − ν_b)/G_b)
//!   — the same effective moduli as the native engine (probed: `phys.kso` of a
//!   1e7/0.25 – 2e7/0.35 contact equals 8 G* √R* to the last digit; the arithmetic
//!   average of G and ν of older YADE versions is *not* what 2023.02a does).
//! - **Damping**: YADE's dashpot is c = 2 β_Y √(m* k) with k = 3/2 k_n √δ = S_n (and
//!   S_t for the shear), EDEM's is 2 √(5/6) |β| √(m* S). So `betan = betas = √(5/6)·|β|`
//!   with β from [`crate::dem::contact::normal::beta_for`] (EDEM form or the corrected
//!   "effective" β), per material pair through a `MatchMaker`. YADE's `en` goes through
//!   Thornton's fit instead (rebound = e, independent of the EDEM form); with
//!   [`ScriptOptions::damping_via_en`] the script passes `en` for `effective` pairs.
//! - **Walls**: YADE's sphere–wall contact takes R* = R/2 (`utils.wall`, refR = R on both
//!   sides) and a facet contact R* = 2R/3 (facet refR = 2R); heapseg (and LIGGGHTS) use
//!   R* = R. Each wall material gets a compensating copy per geometry kind whose E and ν
//!   make YADE's E* and G* larger by 1/√c (c = 1/2 or 2/3), so k_n, k_s (and the damping,
//!   which follows k) equal heapseg's. For equal materials this is E_w = E/(√2 − 1) at a
//!   `utils.wall`. When no positive modulus can do it (a wall much stiffer than the
//!   particles), a near-rigid wall is used and a warning says how far off k_n stays.
//! - **Rolling** (`epsd`): `includeMoment = True`; YADE caps the bending moment at
//!   `maxBendPl·|Fn|` with `maxBendPl = eta·(R_a + R_b)/2` set once by the single Ip2
//!   functor, and a constant `krot`. A `PyRunner` right after the interaction loop sets,
//!   on every interaction made real since its last call, `maxBendPl = μr·R*` and
//!   `kr = 8 G* √(R* δ_ref) R*²` of its own pair (μr = 0: `kr = 0`, no moment), so the cap
//!   is right for particle pairs of any sizes and at walls. δ_ref is the Hertz overlap of
//!   the pair under the lighter particle's weight (heapseg's k_r grows with √δ; YADE's is
//!   fixed per contact). `cdt` and `cdt-relative` have no YADE equivalent
//!   (`Law2_ScGeom_ViscElPhys_Basic` with `mRtype = 1` does not normalise ω, so its torque
//!   grows with spin): the script runs `epsd` instead and says so in a warning.
//! - **Planar scenes**: YADE has no planar mode; every sphere gets
//!   `state.blockedDOFs = 'yXZ'` (no y motion, rotation about y only).
//! - **Feed**: exactly [`crate::dem::feed::schedule`], written to [`FEED_FILE`]; a
//!   `PyRunner` at the head of the engine list inserts each particle at the first step at
//!   or after its time, advanced in free flight, shifted by the tank offset (the same
//!   rule as the native engine: heap top = highest particle within the region's footprint
//!   that is in contact now and slower than √(g d_c) — without the speed filter, fines
//!   colliding in the dense case-3 stream lifted the tank 0.55 m and 3523 of 3996
//!   particles left the domain), retried next step while it would overlap.
//! - **Output**: the script's own full-precision (`%.17g`) writer, see
//!   [`super::output`]; particles leaving the domain are deleted after each chunk.

use crate::dem::contact::normal::{beta_for, effective_youngs};
use crate::engines::liggghts::mesh;
use crate::error::{Error, Result};
use crate::scene::{RestitutionMode, RollingModel, Scene, Wall};
use std::fmt::Write as _;

/// The script file name inside the working directory.
pub const SCRIPT_FILE: &str = "heapseg.py";
/// The feed schedule the script reads (only written when the scene has a feed).
pub const FEED_FILE: &str = "feed.txt";
/// Final frame written by the script (relative to the working directory).
pub const FINAL_FRAME: &str = "post/final.txt";
/// Folder of the periodic frames (`frame_00001.txt`, …).
pub const FRAME_DIR: &str = "post";
/// Prefix of the script's progress lines.
pub const PROGRESS_PREFIX: &str = "heapseg: step=";
/// Marker of the stop reason.
pub const STOP_MARKER: &str = "heapseg: stop=";
/// Marker of the YADE version line.
pub const VERSION_MARKER: &str = "heapseg: yade-version=";

/// Options of script generation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ScriptOptions {
    /// Add a YADE `VTKRecorder` (spheres, velocities) at the output interval.
    pub vtk: bool,
    /// For `restitution_mode = "effective"` pairs, pass `en = e` (YADE's own Thornton
    /// rule) instead of `betan` from heapseg's corrected β.
    pub damping_via_en: bool,
}

/// A generated script.
#[derive(Debug, Clone, PartialEq)]
pub struct Script {
    /// Text of [`SCRIPT_FILE`].
    pub text: String,
    /// (relative path, contents) of the extra files (the feed schedule).
    pub files: Vec<(String, String)>,
    /// What the script cannot express exactly (also comments in the script).
    pub warnings: Vec<String>,
    /// (scene key, script line) pairs for the mapping table.
    pub mapping: Vec<(String, String)>,
    pub dt: f64,
    pub steps: u64,
    /// Particles the feed will insert.
    pub feed_count: usize,
}

impl Script {
    /// Write the script and its files under `dir`.
    pub fn write_to(&self, dir: &std::path::Path) -> Result<()> {
        crate::output::ensure_dir(dir)?;
        crate::output::write_atomic(dir.join(SCRIPT_FILE), self.text.as_bytes())?;
        for (rel, text) in &self.files {
            crate::output::write_atomic(dir.join(rel), text.as_bytes())?;
        }
        Ok(())
    }
}

/// Full-precision float literal for Python (shortest round-trip form).
pub fn py(x: f64) -> String {
    if x.is_nan() {
        return "float('nan')".into();
    }
    if x.is_infinite() {
        return if x > 0.0 {
            "float('inf')".into()
        } else {
            "-float('inf')".into()
        };
    }
    let s = mesh::fmt_f64(x);
    if s.contains('.') || s.contains('e') || s.contains("inf") {
        s
    } else {
        format!("{s}.0")
    }
}

fn py3(v: [f64; 3]) -> String {
    format!("({}, {}, {})", py(v[0]), py(v[1]), py(v[2]))
}

fn py_str(s: &str) -> String {
    let mut o = String::from("'");
    for c in s.chars() {
        match c {
            '\\' => o.push_str("\\\\"),
            '\'' => o.push_str("\\'"),
            c if c.is_ascii_graphic() || c == ' ' => o.push(c),
            c => {
                let _ = write!(o, "\\u{:04x}", c as u32);
            }
        }
    }
    o.push('\'');
    o
}

/// How YADE's effective radius at a wall relates to heapseg's (R* = c·R).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WallGeom {
    /// `utils.wall`: R* = R/2.
    Wall,
    /// `utils.facet`: R* = 2R/3.
    Facet,
}

impl WallGeom {
    pub fn radius_factor(self) -> f64 {
        match self {
            WallGeom::Wall => 0.5,
            WallGeom::Facet => 2.0 / 3.0,
        }
    }
    fn tag(self) -> &'static str {
        match self {
            WallGeom::Wall => "wall",
            WallGeom::Facet => "facet",
        }
    }
}

/// The compensated wall modulus and Poisson ratio so that YADE's contact of a particle
/// (E_p, ν_p) with a wall of geometry `geom` has heapseg's k_n and k_s for a wall
/// (E_w, ν_w). Returns (E', ν', note) with a note when only an approximation exists.
pub fn compensated_wall(
    ep: f64,
    nup: f64,
    ew: f64,
    nuw: f64,
    geom: WallGeom,
) -> (f64, f64, Option<String>) {
    let sc = geom.radius_factor().sqrt();
    let gp = ep / (2.0 * (1.0 + nup));
    let gw = ew / (2.0 * (1.0 + nuw));
    let ap = (1.0 - nup * nup) / ep;
    let aw = (1.0 - nuw * nuw) / ew;
    let bp = (2.0 - nup) / gp;
    let bw = (2.0 - nuw) / gw;
    // needed wall parts of 1/E* and 1/G*
    let a_need = sc * (ap + aw) - ap;
    let b_need = sc * (bp + bw) - bp;
    if a_need > 0.0 && b_need > 0.0 {
        let k = b_need / a_need;
        if (k - 2.0).abs() > 1e-12 {
            let nu = (k - 4.0) / (k - 2.0);
            if nu > -0.999 && nu <= 0.5 {
                return (((1.0 - nu * nu) / a_need), nu, None);
            }
        }
        let e = (1.0 - nuw * nuw) / a_need;
        let gy = 1.0 / (bp + 2.0 * (2.0 - nuw) * (1.0 + nuw) / e);
        let gh = 1.0 / (bp + bw);
        let ratio = gy * sc / gh;
        return (
            e,
            nuw,
            Some(format!(
                "k_n matched; k_s off by a factor {ratio:.4} (no Poisson ratio matches both)"
            )),
        );
    }
    // no positive modulus works: near-rigid wall
    let e = 1e3 * ep.max(ew);
    let ey = effective_youngs(ep, nup, e, nuw);
    let eh = effective_youngs(ep, nup, ew, nuw);
    (
        e,
        nuw,
        Some(format!(
            "no wall modulus compensates YADE's R* = {}R (the wall is too stiff relative to the particles); a near-rigid wall (E = {e:.3e} Pa) gives k_n = {:.4} of heapseg's",
            geom.radius_factor(),
            ey * sc / eh
        )),
    )
}

/// Damping ratio YADE's Mindlin law needs to reproduce heapseg's dashpot of β (≤ 0).
pub fn yade_beta(beta: f64) -> f64 {
    (5.0f64 / 6.0).sqrt() * beta.abs()
}

struct Mat {
    label: String,
    /// scene material index
    scene: usize,
    young: f64,
    poisson: f64,
    density: f64,
    /// geometry kind for wall copies
    geom: Option<WallGeom>,
}

fn axis_of(v: [f64; 3]) -> Option<usize> {
    let nz: Vec<usize> = (0..3).filter(|&k| v[k] != 0.0).collect();
    if nz.len() == 1 { Some(nz[0]) } else { None }
}

fn wall_geom(w: &Wall) -> WallGeom {
    match w {
        Wall::Plane { normal, .. } if axis_of(*normal).is_some() => WallGeom::Wall,
        _ => WallGeom::Facet,
    }
}

fn sanitize(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// Generate the YADE script of `scene`.
pub fn generate(scene: &Scene, opts: &ScriptOptions) -> Result<Script> {
    let dt = scene
        .time_step()
        .filter(|d| *d > 0.0 && d.is_finite())
        .ok_or_else(|| Error::Input("run: the scene has no usable time step".into()))?;
    let steps = (scene.run.duration / dt).round() as u64;
    let mut warnings: Vec<String> = Vec::new();
    let mut mapping: Vec<(String, String)> = Vec::new();
    let mut files: Vec<(String, String)> = Vec::new();

    // Rolling models.
    let rolling_pairs: Vec<_> = scene
        .pairs
        .iter()
        .filter(|p| p.effective_rolling() != RollingModel::None)
        .collect();
    for p in &rolling_pairs {
        let m = p.effective_rolling();
        if m == RollingModel::Cdt || m == RollingModel::CdtRelative {
            let w = format!(
                "pairs {}/{}: rolling_model = \"{}\" has no YADE equivalent (Law2_ScGeom_MindlinPhys_Mindlin offers only the elastic-plastic moment of includeMoment; Law2_ScGeom_ViscElPhys_Basic with mRtype = 1 does not normalise the angular velocity, so its torque grows with spin); this script runs \"epsd\" (k_r = k_t R*^2, cap mu_r R* |Fn|) instead",
                p.materials[0],
                p.materials[1],
                m.as_str()
            );
            if !warnings.contains(&w) {
                warnings.push(w);
            }
        }
    }
    let rolling = !rolling_pairs.is_empty();

    // Materials: one per scene material used by species, one compensated copy per
    // (wall material, geometry kind).
    let species_mats: Vec<usize> = {
        let mut v: Vec<usize> = Vec::new();
        for s in &scene.species {
            let k = scene.material_index(&s.material).ok_or_else(|| {
                Error::Input(format!(
                    "species {}: material `{}` does not exist",
                    s.name, s.material
                ))
            })?;
            if !v.contains(&k) {
                v.push(k);
            }
        }
        v
    };
    let mut mats: Vec<Mat> = Vec::new();
    for &k in &species_mats {
        let m = &scene.materials[k];
        mats.push(Mat {
            label: sanitize(&m.name),
            scene: k,
            young: m.youngs(),
            poisson: m.poisson_ratio,
            density: m.density,
            geom: None,
        });
    }
    let mut wall_mat_index: Vec<usize> = Vec::new();
    for (wi, w) in scene.walls.iter().enumerate() {
        let k = scene.material_index(w.material()).ok_or_else(|| {
            Error::Input(format!(
                "walls[{wi}]: material `{}` does not exist",
                w.material()
            ))
        })?;
        let geom = wall_geom(w);
        if let Some(i) = mats
            .iter()
            .position(|m| m.geom == Some(geom) && m.scene == k)
        {
            wall_mat_index.push(i);
            continue;
        }
        let wm = &scene.materials[k];
        // compensate against the particle materials touching it
        let mut comp: Option<(f64, f64)> = None;
        for &pk in &species_mats {
            let pm = &scene.materials[pk];
            let (e, nu, note) = compensated_wall(
                pm.youngs(),
                pm.poisson_ratio,
                wm.youngs(),
                wm.poisson_ratio,
                geom,
            );
            if let Some(n) = note {
                warnings.push(format!(
                    "wall material {} ({}) against particles of {}: {n}",
                    wm.name,
                    geom.tag(),
                    pm.name
                ));
            }
            match comp {
                None => comp = Some((e, nu)),
                Some((e0, nu0)) => {
                    if (e0 - e).abs() > 1e-9 * e0 || (nu0 - nu).abs() > 1e-12 {
                        warnings.push(format!(
                            "wall material {} ({}): particles of several materials touch it; the compensating modulus is exact only for {}",
                            wm.name,
                            geom.tag(),
                            scene.materials[species_mats[0]].name
                        ));
                    }
                }
            }
        }
        let (e, nu) = comp.unwrap_or((wm.youngs(), wm.poisson_ratio));
        mats.push(Mat {
            label: format!("{}__{}", sanitize(&wm.name), geom.tag()),
            scene: k,
            young: e,
            poisson: nu,
            density: wm.density,
            geom: Some(geom),
        });
        wall_mat_index.push(mats.len() - 1);
    }

    // Pair tables over YADE material ids.
    let nm = mats.len();
    let mut betan_rows: Vec<(usize, usize, f64)> = Vec::new();
    let mut en_rows: Vec<(usize, usize, f64)> = Vec::new();
    let mut fric_rows: Vec<(usize, usize, f64)> = Vec::new();
    for i in 0..nm {
        for j in i..nm {
            if mats[i].geom.is_some() && mats[j].geom.is_some() {
                continue; // walls never touch walls
            }
            let (a, b) = (
                &scene.materials[mats[i].scene].name,
                &scene.materials[mats[j].scene].name,
            );
            let Some(p) = scene.pair(a, b) else {
                continue;
            };
            fric_rows.push((i, j, p.friction.atan()));
            if opts.damping_via_en && p.restitution_mode == RestitutionMode::Effective {
                en_rows.push((i, j, p.restitution));
            } else {
                betan_rows.push((i, j, yade_beta(beta_for(p.restitution, p.restitution_mode))));
            }
        }
    }
    if !en_rows.is_empty() && !betan_rows.is_empty() {
        return Err(Error::Input(
            "YADE's Ip2_FrictMat_FrictMat_MindlinPhys takes either en or betan for all pairs: with damping_via_en every pair needs restitution_mode = \"effective\"".into(),
        ));
    }

    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "# YADE 2023.02a script for the heapseg scene `{}`",
        scene.name
    );
    let _ = writeln!(
        w,
        "# generated by heapseg {} from the scene; do not edit (regenerate with `heapseg export yade`)",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(w, "# run: yade -n -x {SCRIPT_FILE}   (-j N for threads)");
    let _ = writeln!(w, "# scene content hash: {}", scene.content_hash());
    if !scene.description.is_empty() {
        let _ = writeln!(w, "# {}", scene.description);
    }
    let warn_pos = w.len();
    let _ = writeln!(w);
    let _ = writeln!(w, "import math, os, sys");
    let _ = writeln!(w, "import yade");
    let _ = writeln!(w, "from yade import utils");
    let _ = writeln!(w);
    let _ = writeln!(
        w,
        "print({}, yade.config.version, flush=True)",
        py_str(VERSION_MARKER)
    );
    let _ = writeln!(w, "DT = {}", py(dt));
    let _ = writeln!(w, "STEPS = {steps}");
    let _ = writeln!(w, "DOMAIN_MIN = {}", py3(scene.domain.min));
    let _ = writeln!(w, "DOMAIN_MAX = {}", py3(scene.domain.max));
    let _ = writeln!(w, "GRAVITY = {}", py3(scene.gravity));
    let planar = scene.dimension == 2;
    let _ = writeln!(w, "PLANAR = {}", if planar { "True" } else { "False" });
    mapping.push((
        "dimension".into(),
        if planar {
            "3D + `state.blockedDOFs = 'yXZ'` on every sphere".into()
        } else {
            "(3D)".into()
        },
    ));
    let _ = writeln!(w, "O.dt = DT");
    mapping.push((
        "run.time_step / time_step_fraction".into(),
        format!("O.dt = {}", py(dt)),
    ));
    let _ = writeln!(w, "os.makedirs({}, exist_ok=True)", py_str(FRAME_DIR));
    let _ = writeln!(w);

    // Materials.
    let _ = writeln!(
        w,
        "# materials: the scene's particle materials, then one compensated copy per wall material and geometry kind"
    );
    for (i, m) in mats.iter().enumerate() {
        let _ = writeln!(
            w,
            "O.materials.append(FrictMat(label={}, young={}, poisson={}, density={}, frictionAngle=0.0))  # id {i}",
            py_str(&m.label),
            py(m.young),
            py(m.poisson),
            py(m.density)
        );
    }
    mapping.push((
        "materials (species)".into(),
        "FrictMat(young=E, poisson=ν, density=ρ)".into(),
    ));
    mapping.push((
        "materials (walls)".into(),
        "FrictMat with compensated young/poisson per geometry kind (R* = R/2 at utils.wall, 2R/3 at facets)".into(),
    ));
    let _ = writeln!(w);

    // Species.
    let _ = writeln!(w, "# species: (radius, YADE material id)");
    let _ = writeln!(w, "SPECIES = [");
    for sp in &scene.species {
        let k = scene.material_index(&sp.material).unwrap_or(0);
        let mid = mats
            .iter()
            .position(|m| m.geom.is_none() && m.scene == k)
            .unwrap_or(0);
        let _ = writeln!(w, "    ({}, {mid}),  # {}", py(sp.radius()), sp.name);
    }
    let _ = writeln!(w, "]");
    let _ = writeln!(w);

    // Contact law.
    let mm = |rows: &[(usize, usize, f64)]| -> String {
        let inner: Vec<String> = rows
            .iter()
            .map(|(i, j, v)| format!("({i}, {j}, {})", py(*v)))
            .collect();
        format!("MatchMaker(matches=({},), algo='val')", inner.join(", "))
    };
    let _ = writeln!(
        w,
        "# contact law: Hertz-Mindlin with heapseg's dashpot (betan = betas = sqrt(5/6)|beta|), friction angle per pair"
    );
    let mut ip2_args = vec![format!("frictAngle={}", mm(&fric_rows))];
    if !en_rows.is_empty() {
        ip2_args.push(format!("en={}", mm(&en_rows)));
        mapping.push((
            "pairs.restitution (effective, damping_via_en)".into(),
            "Ip2 en=MatchMaker(e)".into(),
        ));
    } else if !betan_rows.is_empty() {
        ip2_args.push(format!("betan={}", mm(&betan_rows)));
        ip2_args.push(format!("betas={}", mm(&betan_rows)));
        mapping.push((
            "pairs.restitution, restitution_mode".into(),
            "Ip2 betan = betas = MatchMaker(sqrt(5/6)·|β(e, mode)|)".into(),
        ));
    }
    mapping.push((
        "pairs.friction".into(),
        "Ip2 frictAngle = MatchMaker(atan μ)".into(),
    ));
    // rolling defaults (overridden per contact by the fix-up runner)
    let g = scene.gravity;
    let gmag = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    // Monodisperse scenes: the Ip2 defaults are exact for every sphere pair (equal
    // spheres: eta = μr R*/R_mean = μr/2), so the fix-up only visits wall contacts.
    let mut walls_only = false;
    if rolling {
        let (mut krot0, mut eta0) = (0.0, 0.0);
        if let [sp] = scene.species.as_slice()
            && let (Some(m), Some(p)) = (
                scene.material(&sp.material),
                scene.pair(&sp.material, &sp.material),
            )
        {
            walls_only = true;
            if p.effective_rolling() != RollingModel::None {
                let r = sp.radius();
                let rs = 0.5 * r;
                let es = effective_youngs(m.youngs(), m.poisson_ratio, m.youngs(), m.poisson_ratio);
                let gs = crate::dem::contact::normal::effective_shear(
                    m.shear(),
                    m.poisson_ratio,
                    m.shear(),
                    m.poisson_ratio,
                );
                let mass = m.density * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
                let kn = 4.0 / 3.0 * es * rs.sqrt();
                let d = if gmag > 0.0 {
                    (mass * gmag / kn).powf(2.0 / 3.0)
                } else {
                    1e-3 * rs
                };
                krot0 = 8.0 * gs * (rs * d).sqrt() * rs * rs;
                eta0 = 0.5 * p.rolling_friction;
            }
        }
        ip2_args.push(format!("krot={}", py(krot0)));
        ip2_args.push("ktwist=0.0".into());
        ip2_args.push(format!("eta={}", py(eta0)));
    }
    let _ = writeln!(
        w,
        "ip2 = Ip2_FrictMat_FrictMat_MindlinPhys({})",
        ip2_args.join(", ")
    );
    let _ = writeln!(
        w,
        "law = Law2_ScGeom_MindlinPhys_Mindlin(includeMoment={})",
        if rolling { "True" } else { "False" }
    );
    mapping.push((
        "pairs.rolling_friction (epsd; cdt/cdt-relative run as epsd)".into(),
        if rolling {
            "includeMoment=True + per-contact maxBendPl = μr R*, kr = k_t(δ_ref) R*² (fix-up PyRunner)".into()
        } else {
            "includeMoment=False (no pair has μr > 0)".into()
        },
    ));
    let _ = writeln!(w);

    // Body bookkeeping.
    let _ = writeln!(
        w,
        "# heapseg bookkeeping per body id: kind ('s' sphere, 'w' wall), radius, YADE material id, heapseg particle id, species"
    );
    let _ = writeln!(w, "KIND = {{}}");
    let _ = writeln!(w, "RAD = {{}}");
    let _ = writeln!(w, "MAT = {{}}");
    let _ = writeln!(w, "PID = {{}}");
    let _ = writeln!(w, "SPC = {{}}");
    let _ = writeln!(w, "SPHERES = []");
    let _ = writeln!(w, "WALLS = []");
    let _ = writeln!(w, "NEXT_PID = [0]");
    let _ = writeln!(w);
    let _ = writeln!(w, "def add_sphere(sp, pos, vel, angvel):");
    let _ = writeln!(w, "    r, mid = SPECIES[sp]");
    let _ = writeln!(w, "    b = utils.sphere(pos, r, material=mid)");
    let _ = writeln!(w, "    b.state.vel = vel");
    let _ = writeln!(w, "    b.state.angVel = angvel");
    let _ = writeln!(w, "    if PLANAR:");
    let _ = writeln!(w, "        b.state.blockedDOFs = 'yXZ'");
    let _ = writeln!(w, "    i = O.bodies.append(b)");
    let _ = writeln!(
        w,
        "    KIND[i] = 's'; RAD[i] = r; MAT[i] = mid; PID[i] = NEXT_PID[0]; SPC[i] = sp"
    );
    let _ = writeln!(w, "    NEXT_PID[0] += 1");
    let _ = writeln!(w, "    SPHERES.append(i)");
    let _ = writeln!(w, "    return i");
    let _ = writeln!(w);
    let _ = writeln!(w, "def add_wall(b, mid, vel):");
    let _ = writeln!(w, "    b.state.vel = vel");
    let _ = writeln!(w, "    i = O.bodies.append(b)");
    let _ = writeln!(w, "    KIND[i] = 'w'; RAD[i] = 0.0; MAT[i] = mid");
    let _ = writeln!(w, "    WALLS.append(i)");
    let _ = writeln!(w, "    return i");
    let _ = writeln!(w);

    // Walls.
    let rmin = scene
        .species
        .iter()
        .map(|s| s.radius())
        .fold(f64::INFINITY, f64::min);
    let mut any_facet = false;
    let mut any_wall = false;
    if !scene.walls.is_empty() {
        let _ = writeln!(w, "# walls");
    }
    for (wi, wall) in scene.walls.iter().enumerate() {
        let mid = wall_mat_index[wi];
        let vel = py3(wall.velocity());
        let label = wall
            .name()
            .map(|n| format!("walls[{wi}] `{n}` ({})", wall.kind()))
            .unwrap_or_else(|| format!("walls[{wi}] ({})", wall.kind()));
        let tris: Vec<mesh::Triangle> = match wall {
            Wall::Plane { point, normal, .. } => {
                if let Some(k) = axis_of(*normal) {
                    let sense = if normal[k] > 0.0 { 1 } else { -1 };
                    let _ = writeln!(
                        w,
                        "add_wall(utils.wall({}, axis={k}, sense={sense}, material={mid}), {mid}, {vel})  # {label}",
                        py(point[k])
                    );
                    any_wall = true;
                    mapping.push((
                        "walls (kind = \"plane\", axis-aligned)".into(),
                        "utils.wall(position, axis, sense = sign of the normal)".into(),
                    ));
                    continue;
                }
                mapping.push((
                    "walls (kind = \"plane\", tilted)".into(),
                    "facets of the plane clipped to the domain".into(),
                ));
                mesh::plane_in_box(*point, *normal, scene.domain.min, scene.domain.max)
            }
            Wall::Rectangle {
                corner,
                edge_a,
                edge_b,
                ..
            } => {
                mapping.push(("walls (kind = \"rectangle\")".into(), "2 facets".into()));
                mesh::parallelogram(*corner, *edge_a, *edge_b)
            }
            Wall::Cylinder {
                base, axis, radius, ..
            } => {
                let n = mesh::segments_for(*radius, 0.01 * rmin);
                mapping.push((
                    "walls (kind = \"cylinder\")".into(),
                    "facets (vertex radius r·2/(1+cos(π/n)), faceting error ≤ 1 % of the smallest radius)".into(),
                ));
                mesh::frustum(*base, *axis, *radius, *radius, n)
            }
            Wall::Cone {
                base,
                axis,
                radius_base,
                radius_top,
                ..
            } => {
                let n = mesh::segments_for(radius_base.max(*radius_top), 0.01 * rmin);
                mapping.push((
                    "walls (kind = \"cone\")".into(),
                    "facets (vertex radius r·2/(1+cos(π/n)), faceting error ≤ 1 % of the smallest radius)".into(),
                ));
                mesh::frustum(*base, *axis, *radius_base, *radius_top, n)
            }
        };
        if tris.is_empty() {
            warnings.push(format!("{label}: does not cut the domain; left out"));
            continue;
        }
        any_facet = true;
        let _ = writeln!(w, "# {label}: {} facets", tris.len());
        let _ = writeln!(w, "for v in [");
        for t in &tris {
            let _ = writeln!(w, "    ({}, {}, {}),", py3(t[0]), py3(t[1]), py3(t[2]));
        }
        let _ = writeln!(w, "]:");
        let _ = writeln!(
            w,
            "    add_wall(utils.facet(v, material={mid}, wire=False), {mid}, {vel})"
        );
    }
    if scene.walls.iter().any(|x| x.velocity() != [0.0; 3]) {
        mapping.push((
            "walls.velocity".into(),
            "state.vel of the (non-dynamic) wall bodies; NewtonIntegrator moves them".into(),
        ));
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
            let mut pos = p.position;
            let mut vel = p.velocity;
            let mut om = p.omega;
            if planar {
                pos[1] = scene.plane_y();
                vel[1] = 0.0;
                om[0] = 0.0;
                om[2] = 0.0;
            }
            let _ = writeln!(
                w,
                "add_sphere({si}, {}, {}, {})",
                py3(pos),
                py3(vel),
                py3(om)
            );
        }
        mapping.push((
            "particles".into(),
            "utils.sphere(position, radius, material) + state.vel, state.angVel".into(),
        ));
        let _ = writeln!(w);
    }

    // Rolling fix-up.
    if rolling {
        let _ = writeln!(
            w,
            "# rolling resistance per material pair: (mu_r, E* of heapseg, G* of heapseg), keyed by YADE material ids"
        );
        let _ = writeln!(w, "ROLL = {{");
        for i in 0..nm {
            for j in i..nm {
                if mats[i].geom.is_some() && mats[j].geom.is_some() {
                    continue;
                }
                let (ma, mb) = (
                    &scene.materials[mats[i].scene],
                    &scene.materials[mats[j].scene],
                );
                let Some(p) = scene.pair(&ma.name, &mb.name) else {
                    continue;
                };
                let mu_r = if p.effective_rolling() == RollingModel::None {
                    0.0
                } else {
                    p.rolling_friction
                };
                let es =
                    effective_youngs(ma.youngs(), ma.poisson_ratio, mb.youngs(), mb.poisson_ratio);
                let gs = crate::dem::contact::normal::effective_shear(
                    ma.shear(),
                    ma.poisson_ratio,
                    mb.shear(),
                    mb.poisson_ratio,
                );
                let _ = writeln!(w, "    ({i}, {j}): ({}, {}, {}),", py(mu_r), py(es), py(gs));
            }
        }
        let _ = writeln!(w, "}}");
        let _ = writeln!(
            w,
            "DENSITY = [{}]",
            mats.iter()
                .map(|m| py(m.density))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let _ = writeln!(w, "GMAG = {}", py(gmag));
        let _ = writeln!(w, "ROLL_LAST = [-1]");
        let _ = writeln!(w);
        let _ = writeln!(w, "def heapseg_roll():");
        let _ = writeln!(
            w,
            "    # set cap and stiffness of every interaction made real since the last call"
        );
        let _ = writeln!(w, "    last = ROLL_LAST[0]");
        if walls_only {
            let _ = writeln!(
                w,
                "    # one species: sphere pairs have the Ip2 defaults already; visit wall contacts only"
            );
            let _ = writeln!(
                w,
                "    for I in [J for wid in WALLS for J in O.interactions.withBody(wid)]:"
            );
        } else {
            let _ = writeln!(w, "    for I in O.interactions:");
        }
        let _ = writeln!(w, "        if not I.isReal or I.iterMadeReal <= last:");
        let _ = writeln!(w, "            continue");
        let _ = writeln!(w, "        a, b = I.id1, I.id2");
        let _ = writeln!(w, "        ma, mb = MAT[a], MAT[b]");
        let _ = writeln!(
            w,
            "        mu_r, es, gs = ROLL[(ma, mb) if ma <= mb else (mb, ma)]"
        );
        let _ = writeln!(w, "        p = I.phys");
        let _ = writeln!(w, "        if mu_r == 0.0:");
        let _ = writeln!(w, "            p.kr = 0.0; p.maxBendPl = 0.0");
        let _ = writeln!(w, "            continue");
        let _ = writeln!(w, "        ra, rb = RAD[a], RAD[b]");
        let _ = writeln!(w, "        if KIND[a] == 'w':");
        let _ = writeln!(
            w,
            "            rs = rb; m = DENSITY[mb] * 4.0 / 3.0 * math.pi * rb ** 3"
        );
        let _ = writeln!(w, "        elif KIND[b] == 'w':");
        let _ = writeln!(
            w,
            "            rs = ra; m = DENSITY[ma] * 4.0 / 3.0 * math.pi * ra ** 3"
        );
        let _ = writeln!(w, "        else:");
        let _ = writeln!(w, "            rs = ra * rb / (ra + rb)");
        let _ = writeln!(
            w,
            "            m = min(DENSITY[ma] * ra ** 3, DENSITY[mb] * rb ** 3) * 4.0 / 3.0 * math.pi"
        );
        let _ = writeln!(w, "        kn = 4.0 / 3.0 * es * math.sqrt(rs)");
        let _ = writeln!(
            w,
            "        d = (m * GMAG / kn) ** (2.0 / 3.0) if GMAG > 0.0 else 1e-3 * rs"
        );
        let _ = writeln!(w, "        p.kr = 8.0 * gs * math.sqrt(rs * d) * rs * rs");
        let _ = writeln!(w, "        p.maxBendPl = mu_r * rs");
        let _ = writeln!(w, "    ROLL_LAST[0] = O.iter");
        let _ = writeln!(w);
    }

    // Feed.
    let feed = crate::dem::feed::plan(scene)?;
    let feed_count = feed.insertions.len();
    if let Some(fd) = &scene.feed {
        let mut ft = String::new();
        let _ = writeln!(
            ft,
            "# heapseg feed schedule for scene `{}`: time species x y z vx vy vz (before the tank offset)",
            scene.name
        );
        for ins in &feed.insertions {
            let _ = writeln!(
                ft,
                "{} {} {} {} {} {} {} {}",
                py(ins.time),
                ins.species,
                py(ins.position[0]),
                py(ins.position[1]),
                py(ins.position[2]),
                py(ins.velocity[0]),
                py(ins.velocity[1]),
                py(ins.velocity[2])
            );
        }
        files.push((FEED_FILE.to_string(), ft));
        if feed.dropped > 0 {
            warnings.push(format!(
                "feed: {} insertions could not be placed before the feed stopped (the same as the native engine)",
                feed.dropped
            ));
        }
        let reg = fd.region;
        let tank = fd
            .tank
            .filter(|_| gmag > 0.0 && axis_of(g) == Some(2) && g[2] < 0.0);
        if fd.tank.is_some() && tank.is_none() {
            warnings.push("feed.tank: the moving tank needs gravity along −z; the insertion region stays where it is".into());
        }
        let dc = scene
            .species_by_name(&fd.coarse)
            .map(|x| x.diameter)
            .unwrap_or(0.0);
        let _ = writeln!(
            w,
            "# feed: {} particles from heapseg's schedule ({FEED_FILE})",
            feed_count
        );
        let _ = writeln!(w, "FEED = []");
        let _ = writeln!(w, "with open({}) as f:", py_str(FEED_FILE));
        let _ = writeln!(w, "    for line in f:");
        let _ = writeln!(w, "        if line.startswith('#') or not line.strip():");
        let _ = writeln!(w, "            continue");
        let _ = writeln!(w, "        x = line.split()");
        let _ = writeln!(
            w,
            "        FEED.append((float(x[0]), int(x[1]), float(x[2]), float(x[3]), float(x[4]), float(x[5]), float(x[6]), float(x[7])))"
        );
        let _ = writeln!(w, "if len(FEED) != {feed_count}:");
        let _ = writeln!(
            w,
            "    raise RuntimeError('heapseg: {FEED_FILE} holds %d insertions, expected {feed_count}' % len(FEED))"
        );
        let _ = writeln!(w, "REGION_MIN = {}", py3(reg.min));
        let _ = writeln!(w, "REGION_MAX = {}", py3(reg.max));
        match tank {
            Some(t) => {
                let _ = writeln!(
                    w,
                    "TANK = ({}, {})  # clearance_min, clearance_max in m",
                    py(t.clearance_min * dc),
                    py(t.clearance_max * dc)
                );
                let g = scene.gravity;
                let _ = writeln!(
                    w,
                    "REST_V2 = {}  # (rest speed sqrt(g d_c))^2, m^2/s^2",
                    py((g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt() * dc)
                );
                mapping.push((
                    "feed.tank".into(),
                    "tank offset updated before each insertion batch (native rule), added to z"
                        .into(),
                ));
            }
            None => {
                let _ = writeln!(w, "TANK = None");
            }
        }
        let _ = writeln!(
            w,
            "FEED_STATE = {{'next': 0, 'offset': 0.0, 'retries': 0, 'dropped': 0}}"
        );
        let _ = writeln!(w);
        let _ = writeln!(w, "def heapseg_tank():");
        let _ = writeln!(
            w,
            "    # heap top: highest sphere under the region's footprint that is in contact now and slower than sqrt(g d_c)"
        );
        let _ = writeln!(w, "    top = -float('inf')");
        let _ = writeln!(w, "    for i in SPHERES:");
        let _ = writeln!(w, "        b = O.bodies[i]");
        let _ = writeln!(w, "        v = b.state.vel");
        let _ = writeln!(
            w,
            "        if v[0] * v[0] + v[1] * v[1] + v[2] * v[2] > REST_V2:"
        );
        let _ = writeln!(w, "            continue");
        let _ = writeln!(w, "        p = b.state.pos");
        let _ = writeln!(
            w,
            "        if not (REGION_MIN[0] <= p[0] <= REGION_MAX[0] and (PLANAR or REGION_MIN[1] <= p[1] <= REGION_MAX[1])):"
        );
        let _ = writeln!(w, "            continue");
        let _ = writeln!(
            w,
            "        if not any(I.isReal for I in b.intrs()):  # intrs() also lists potential (AABB) pairs"
        );
        let _ = writeln!(w, "            continue");
        let _ = writeln!(w, "        top = max(top, p[2] + RAD[i])");
        let _ = writeln!(w, "    if top > -float('inf'):");
        let _ = writeln!(w, "        bottom = REGION_MIN[2] + FEED_STATE['offset']");
        let _ = writeln!(w, "        if bottom - top < TANK[0]:");
        let _ = writeln!(
            w,
            "            FEED_STATE['offset'] = top + TANK[1] - REGION_MIN[2]"
        );
        let _ = writeln!(w);
        let _ = writeln!(w, "def heapseg_feed():");
        let _ = writeln!(w, "    t = O.time");
        let _ = writeln!(w, "    st = FEED_STATE");
        let _ = writeln!(w, "    k = st['next']");
        let _ = writeln!(w, "    if k >= len(FEED) or FEED[k][0] > t + 1e-12 * t:");
        let _ = writeln!(w, "        return");
        let _ = writeln!(w, "    if TANK is not None:");
        let _ = writeln!(w, "        heapseg_tank()");
        let _ = writeln!(w, "    g = GRAVITY");
        let _ = writeln!(
            w,
            "    while k < len(FEED) and FEED[k][0] <= t + 1e-12 * t:"
        );
        let _ = writeln!(w, "        t0, sp, x, y, z, vx, vy, vz = FEED[k]");
        let _ = writeln!(w, "        s = t - t0");
        let _ = writeln!(
            w,
            "        pos = (x + vx * s + 0.5 * g[0] * s * s, y + vy * s + 0.5 * g[1] * s * s, z + vz * s + 0.5 * g[2] * s * s + st['offset'])"
        );
        let _ = writeln!(
            w,
            "        vel = (vx + g[0] * s, vy + g[1] * s, vz + g[2] * s)"
        );
        let _ = writeln!(w, "        r = SPECIES[sp][0]");
        let _ = writeln!(w, "        blocked = False");
        let _ = writeln!(w, "        for i in SPHERES:");
        let _ = writeln!(w, "            q = O.bodies[i].state.pos");
        let _ = writeln!(w, "            c = r + RAD[i]");
        let _ = writeln!(
            w,
            "            if (q[0] - pos[0]) ** 2 + (q[1] - pos[1]) ** 2 + (q[2] - pos[2]) ** 2 < c * c:"
        );
        let _ = writeln!(w, "                blocked = True");
        let _ = writeln!(w, "                break");
        let _ = writeln!(w, "        if blocked:");
        let _ = writeln!(w, "            st['retries'] += 1");
        let _ = writeln!(w, "            if s > 0.5:");
        let _ = writeln!(w, "                st['dropped'] += 1");
        let _ = writeln!(w, "                k += 1");
        let _ = writeln!(w, "                continue");
        let _ = writeln!(w, "            break");
        let _ = writeln!(w, "        add_sphere(sp, pos, vel, (0.0, 0.0, 0.0))");
        let _ = writeln!(w, "        k += 1");
        let _ = writeln!(w, "    st['next'] = k");
        let _ = writeln!(w);
        mapping.push((
            "feed (region, rates, velocity, start, stop, seed)".into(),
            format!(
                "heapseg's schedule in {FEED_FILE}, inserted by a PyRunner (not SpheresFactory)"
            ),
        ));
    }

    // Engines.
    let dmin = 2.0 * rmin;
    let skin = scene.run.skin.unwrap_or(0.1) * dmin;
    let mut bo1 = vec!["Bo1_Sphere_Aabb()"];
    let mut ig2 = vec!["Ig2_Sphere_Sphere_ScGeom()"];
    if any_wall {
        bo1.push("Bo1_Wall_Aabb()");
        ig2.push("Ig2_Wall_Sphere_ScGeom()");
    }
    if any_facet {
        bo1.push("Bo1_Facet_Aabb()");
        ig2.push("Ig2_Facet_Sphere_ScGeom()");
    }
    let _ = writeln!(w, "# engines");
    let _ = writeln!(w, "O.engines = [");
    if scene.feed.is_some() {
        let _ = writeln!(
            w,
            "    PyRunner(command='heapseg_feed()', iterPeriod=1, label='feed'),"
        );
    }
    let _ = writeln!(w, "    ForceResetter(),");
    let _ = writeln!(
        w,
        "    InsertionSortCollider([{}], verletDist={}),",
        bo1.join(", "),
        py(skin)
    );
    mapping.push((
        "run.skin".into(),
        format!("InsertionSortCollider(verletDist = {})", py(skin)),
    ));
    let _ = writeln!(
        w,
        "    InteractionLoop([{}], [ip2], [law]),",
        ig2.join(", ")
    );
    if rolling {
        let _ = writeln!(
            w,
            "    PyRunner(command='heapseg_roll()', iterPeriod=1, label='roll'),"
        );
    }
    let _ = writeln!(w, "    NewtonIntegrator(damping=0.0, gravity=GRAVITY),");
    mapping.push((
        "gravity".into(),
        "NewtonIntegrator(damping = 0, gravity = g)".into(),
    ));
    let out_steps = if scene.run.output_interval > 0.0 {
        ((scene.run.output_interval / dt).round() as u64).max(1)
    } else {
        0
    };
    if opts.vtk && out_steps > 0 {
        let _ = writeln!(
            w,
            "    VTKRecorder(fileName='vtk/heapseg-', recorders=['spheres', 'velocity'], iterPeriod={out_steps}),"
        );
        mapping.push(("(--vtk)".into(), "VTKRecorder(spheres, velocity)".into()));
    }
    let _ = writeln!(w, "]");
    if opts.vtk && out_steps > 0 {
        let _ = writeln!(w, "os.makedirs('vtk', exist_ok=True)");
    }
    let _ = writeln!(w);

    // Output and run loop.
    let chunk = if out_steps > 0 {
        out_steps.min((steps / 50).max(1))
    } else {
        (steps / 50).max(1)
    };
    let settle = scene.run.settle.map(|st| {
        let after = st.after.unwrap_or_else(|| {
            scene
                .feed
                .as_ref()
                .map(|f| f.stop_time(&scene.run))
                .unwrap_or(0.0)
        });
        (st.kinetic_energy, after)
    });
    let _ = writeln!(
        w,
        "# output: heapseg's own full-precision writer (yade.export.text writes %g)"
    );
    let _ = writeln!(w, "def heapseg_write(path):");
    let _ = writeln!(w, "    tmp = path + '.tmp'");
    let _ = writeln!(w, "    with open(tmp, 'w') as f:");
    let _ = writeln!(w, "        f.write('# heapseg yade frame v1\\n')");
    let _ = writeln!(
        w,
        "        f.write('# time=%.17g step=%d particles=%d\\n' % (O.time, O.iter, len(SPHERES)))"
    );
    let _ = writeln!(
        w,
        "        f.write('id species radius x y z vx vy vz wx wy wz\\n')"
    );
    let _ = writeln!(w, "        for i in SPHERES:");
    let _ = writeln!(w, "            s = O.bodies[i].state");
    let _ = writeln!(w, "            p, v, a = s.pos, s.vel, s.angVel");
    let _ = writeln!(
        w,
        "            f.write('%d %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\\n' % (PID[i], SPC[i], RAD[i], p[0], p[1], p[2], v[0], v[1], v[2], a[0], a[1], a[2]))"
    );
    let _ = writeln!(w, "    os.replace(tmp, path)");
    let _ = writeln!(w);
    let _ = writeln!(w, "def heapseg_ke():");
    let _ = writeln!(w, "    e = 0.0");
    let _ = writeln!(w, "    for i in SPHERES:");
    let _ = writeln!(w, "        s = O.bodies[i].state");
    let _ = writeln!(
        w,
        "        e += 0.5 * s.mass * s.vel.squaredNorm() + 0.5 * s.inertia[0] * s.angVel.squaredNorm()"
    );
    let _ = writeln!(w, "    return e");
    let _ = writeln!(w);
    let _ = writeln!(w, "REMOVED = [0]");
    let _ = writeln!(w, "def heapseg_remove_outside():");
    let _ = writeln!(w, "    keep = []");
    let _ = writeln!(w, "    for i in SPHERES:");
    let _ = writeln!(w, "        p = O.bodies[i].state.pos");
    let _ = writeln!(
        w,
        "        if all(DOMAIN_MIN[k] <= p[k] <= DOMAIN_MAX[k] for k in range(3)):"
    );
    let _ = writeln!(w, "            keep.append(i)");
    let _ = writeln!(w, "        else:");
    let _ = writeln!(w, "            O.bodies.erase(i)");
    let _ = writeln!(w, "            REMOVED[0] += 1");
    let _ = writeln!(w, "    SPHERES[:] = keep");
    let _ = writeln!(w);
    let _ = writeln!(w, "OUT_STEPS = {out_steps}");
    let _ = writeln!(w, "CHUNK = {chunk}");
    match settle {
        Some((ke, after)) => {
            let _ = writeln!(
                w,
                "SETTLE = ({}, {})  # kinetic energy (J), not before (s)",
                py(ke),
                py(after)
            );
            mapping.push((
                "run.settle".into(),
                "after each chunk: stop when t ≥ after and KE (translational + rotational) < threshold".into(),
            ));
        }
        None => {
            let _ = writeln!(w, "SETTLE = None");
        }
    }
    let _ = writeln!(w, "stop = 'duration'");
    let _ = writeln!(w, "frame = 0");
    let _ = writeln!(w, "next_out = OUT_STEPS");
    let _ = writeln!(w, "while O.iter < STEPS:");
    let _ = writeln!(w, "    n = min(CHUNK, STEPS - O.iter)");
    let _ = writeln!(w, "    if OUT_STEPS > 0:");
    let _ = writeln!(w, "        n = min(n, next_out - O.iter)");
    let _ = writeln!(
        w,
        "    for _ in range(n):  # O.run(n, True) polls with ~40 ms latency per call"
    );
    let _ = writeln!(w, "        O.step()");
    let _ = writeln!(w, "    heapseg_remove_outside()");
    let _ = writeln!(w, "    ke = heapseg_ke()");
    let _ = writeln!(
        w,
        "    print('{PROGRESS_PREFIX}%d time=%.17g particles=%d ke=%.17g' % (O.iter, O.time, len(SPHERES), ke), flush=True)"
    );
    let _ = writeln!(w, "    if OUT_STEPS > 0 and O.iter >= next_out:");
    let _ = writeln!(w, "        frame += 1");
    let _ = writeln!(
        w,
        "        heapseg_write('{FRAME_DIR}/frame_%05d.txt' % frame)"
    );
    let _ = writeln!(w, "        next_out += OUT_STEPS");
    let _ = writeln!(
        w,
        "    if SETTLE is not None and O.time >= SETTLE[1] and ke < SETTLE[0]:"
    );
    let _ = writeln!(w, "        stop = 'settled'");
    let _ = writeln!(w, "        break");
    let _ = writeln!(w, "heapseg_write({})", py_str(FINAL_FRAME));
    if scene.feed.is_some() {
        let _ = writeln!(
            w,
            "print('heapseg: feed inserted=%d retries=%d dropped=%d offset=%.17g' % (FEED_STATE['next'] - FEED_STATE['dropped'], FEED_STATE['retries'], FEED_STATE['dropped'], FEED_STATE['offset']), flush=True)"
        );
    }
    let _ = writeln!(w, "print('heapseg: removed=%d' % REMOVED[0], flush=True)");
    let _ = writeln!(w, "print('{STOP_MARKER}' + stop, flush=True)");
    mapping.push((
        "(final frame)".into(),
        format!("heapseg_write('{FINAL_FRAME}')"),
    ));

    if !warnings.is_empty() {
        let mut head = String::from("#\n# NOTE: what this script cannot express exactly:\n");
        for x in &warnings {
            let _ = writeln!(head, "#   - {x}");
        }
        s.insert_str(warn_pos, &head);
    }
    Ok(Script {
        text: s,
        files,
        warnings,
        mapping,
        dt,
        steps,
        feed_count,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_materials_give_the_issue_formula() {
        let e = 1e7;
        let (ew, nu, note) = compensated_wall(e, 0.25, e, 0.25, WallGeom::Wall);
        assert!(note.is_none());
        assert!((nu - 0.25).abs() < 1e-12, "{nu}");
        let want = e / (2f64.sqrt() - 1.0);
        assert!((ew - want).abs() < 1e-9 * want, "{ew} {want}");
    }

    #[test]
    fn compensation_matches_both_stiffnesses() {
        let (ep, nup, ew, nuw) = (1e7, 0.25, 1e7, 0.28);
        for geom in [WallGeom::Wall, WallGeom::Facet] {
            let (e2, nu2, note) = compensated_wall(ep, nup, ew, nuw, geom);
            assert!(note.is_none(), "{note:?}");
            let c = geom.radius_factor();
            let ey = effective_youngs(ep, nup, e2, nu2);
            let eh = effective_youngs(ep, nup, ew, nuw);
            assert!((ey * c.sqrt() - eh).abs() < 1e-9 * eh);
            let g = |e: f64, n: f64| e / (2.0 * (1.0 + n));
            let gy = crate::dem::contact::normal::effective_shear(g(ep, nup), nup, g(e2, nu2), nu2);
            let gh = crate::dem::contact::normal::effective_shear(g(ep, nup), nup, g(ew, nuw), nuw);
            assert!((gy * c.sqrt() - gh).abs() < 1e-9 * gh);
        }
    }
}
