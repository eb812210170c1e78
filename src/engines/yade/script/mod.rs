//! Scene → YADE 2023.02a Python script (plus the feed schedule it reads).
//!
//! The script holds only what the scene needs: the moment law and its fix-up runner only
//! when some pair has μr > 0, facets only for walls `utils.wall` cannot express, the feed
//! runner only with a feed, a `VTKRecorder` only when asked for.
//!
//! One function writes each section of the script, in script order, on a shared context
//! (`Ctx`): the header (here), `materials` (materials, species), `contact` (Ip2/Law2
//! functors, rolling fix-up runner), `bodies` (bookkeeping, walls, initial particles),
//! `feed` (schedule reader, tank, insertion runner) and `run_control` (engine list,
//! frame writer, run loop with the settle test and the stop marker).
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
//!   with β from [`crate::model::hertz::beta_for`] (EDEM form or the corrected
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
//! - **Feed**: exactly [`crate::model::feed::schedule`], written to [`FEED_FILE`]; a
//!   `PyRunner` at the head of the engine list inserts each particle at the first step at
//!   or after its time, advanced in free flight, shifted by the tank offset (the same
//!   rule as the native engine: heap top = highest particle within the region's footprint
//!   that is in contact now and slower than √(g d_c) — without the speed filter, fines
//!   colliding in the dense case-3 stream lifted the tank 0.55 m and 3523 of 3996
//!   particles left the domain), retried next step while it would overlap.
//! - **Facet walls**: the triangles of every wall that is not an axis-aligned plane go to
//!   [`FACETS_FILE`], one per line (scene wall index, then the 9 vertex coordinates in the
//!   shortest round-trip form of [`py`], so Python's `float` reads back the exact values);
//!   the script reads them once and, at each such wall's place in the wall order, a loop
//!   creates its `utils.facet(v, material, wire=False)` bodies (the same bodies, in the
//!   same order, as inline triangle literals).
//! - **Output**: the script's own full-precision (`%.17g`) writer, see
//!   [`super::output`]; particles leaving the domain are deleted after each chunk.

mod bodies;
mod contact;
mod feed;
mod materials;
mod run_control;

use crate::error::Result;
use crate::model::hertz::effective_youngs;
use crate::scene::Scene;
use materials::Mat;
use std::fmt::Write as _;

/// The script file name inside the working directory.
pub const SCRIPT_FILE: &str = "heapseg.py";
/// The feed schedule the script reads (only written when the scene has a feed).
pub const FEED_FILE: &str = "feed.txt";
/// The facet triangles the script reads (only written when some wall needs facets).
pub const FACETS_FILE: &str = "facets.txt";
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
    /// (relative path, contents) of the extra files (the feed schedule, the facets).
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
    let s = crate::engines::external::fmt_f64(x);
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

/// The one axis a vector points along, if only one component is nonzero.
fn axis_of(v: [f64; 3]) -> Option<usize> {
    let nz: Vec<usize> = (0..3).filter(|&k| v[k] != 0.0).collect();
    if nz.len() == 1 { Some(nz[0]) } else { None }
}

/// State shared by the section writers: the scene, the script text written so far, and
/// what the sections collect for the [`Script`].
struct Ctx<'a> {
    scene: &'a Scene,
    /// The scene's pair table: E*, G*, e, β, μ and μr of every material pair.
    pairs: &'a crate::model::PairTable,
    opts: &'a ScriptOptions,
    dt: f64,
    steps: u64,
    /// The script text.
    s: String,
    /// Where the warning comment block goes (after the header comments).
    warn_pos: usize,
    warnings: Vec<String>,
    mapping: Vec<(String, String)>,
    files: Vec<(String, String)>,
    /// YADE materials: the species' first, then the compensated wall copies.
    mats: Vec<Mat>,
    /// YADE material id of each scene wall.
    wall_mat: Vec<usize>,
    /// Some pair has a rolling model (moment law and fix-up runner).
    rolling: bool,
    /// Some wall is a `utils.wall` (collider and Ig2 functors).
    any_wall: bool,
    /// Some wall is made of facets (collider and Ig2 functors).
    any_facet: bool,
    /// Particles the feed will insert.
    feed_count: usize,
}

impl<'a> Ctx<'a> {
    /// The context of `scene`'s script: time step and step count, nothing written yet.
    fn new(
        scene: &'a Scene,
        model: &'a crate::model::Model,
        opts: &'a ScriptOptions,
    ) -> Result<Self> {
        // The shared run plan: the native engine's step, checked against the critical one
        // when the model was derived.
        let (dt, steps) = (model.plan.dt, model.plan.steps);
        Ok(Ctx {
            scene,
            pairs: &model.pairs,
            opts,
            dt,
            steps,
            s: String::new(),
            warn_pos: 0,
            warnings: Vec::new(),
            mapping: Vec::new(),
            files: Vec::new(),
            mats: Vec::new(),
            wall_mat: Vec::new(),
            rolling: false,
            any_wall: false,
            any_facet: false,
            feed_count: 0,
        })
    }

    /// Adds a row of the mapping table.
    fn map(&mut self, key: impl Into<String>, line: impl Into<String>) {
        self.mapping.push((key.into(), line.into()));
    }

    /// |g|.
    fn gmag(&self) -> f64 {
        let g = self.scene.gravity;
        (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt()
    }

    /// The smallest particle radius.
    fn rmin(&self) -> f64 {
        self.scene
            .species
            .iter()
            .map(|s| s.radius())
            .fold(f64::INFINITY, f64::min)
    }

    /// Steps between output frames (0: none).
    fn out_steps(&self) -> u64 {
        if self.scene.run.output_interval > 0.0 {
            ((self.scene.run.output_interval / self.dt).round() as u64).max(1)
        } else {
            0
        }
    }

    /// Writes the header: comments, imports, run constants (time step, steps, domain, gravity).
    fn write_header(&mut self) {
        let (scene, dt, steps) = (self.scene, self.dt, self.steps);
        let w = &mut self.s;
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
        self.warn_pos = w.len();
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
        let _ = writeln!(w, "O.dt = DT");
        let _ = writeln!(w, "os.makedirs({}, exist_ok=True)", py_str(FRAME_DIR));
        let _ = writeln!(w);
        self.map(
            "dimension",
            if planar {
                "3D + `state.blockedDOFs = 'yXZ'` on every sphere"
            } else {
                "(3D)"
            },
        );
        self.map(
            "run.time_step / time_step_fraction",
            format!("O.dt = {}", py(dt)),
        );
    }

    /// Writes the warning comment block into the header and returns the finished script.
    fn finish(mut self) -> Script {
        if !self.warnings.is_empty() {
            let mut head = String::from("#\n# NOTE: what this script cannot express exactly:\n");
            for x in &self.warnings {
                let _ = writeln!(head, "#   - {x}");
            }
            self.s.insert_str(self.warn_pos, &head);
        }
        Script {
            text: self.s,
            files: self.files,
            warnings: self.warnings,
            mapping: self.mapping,
            dt: self.dt,
            steps: self.steps,
            feed_count: self.feed_count,
        }
    }
}

/// Generate the YADE script of `scene`.
pub fn generate(scene: &Scene, opts: &ScriptOptions) -> Result<Script> {
    generate_with(scene, &crate::model::Model::new(scene)?, opts)
}

/// Generate the YADE script of `scene` from its already derived `model` (run plan, pair
/// table).
pub fn generate_with(
    scene: &Scene,
    model: &crate::model::Model,
    opts: &ScriptOptions,
) -> Result<Script> {
    crate::engines::refuse_size_spread(scene, "YADE")?;
    let mut c = Ctx::new(scene, model, opts)?;
    contact::check_rolling(&mut c)?;
    materials::plan(&mut c)?;
    let pairs = materials::pair_tables(&c)?;
    c.write_header();
    materials::write_materials(&mut c);
    let walls_only = contact::write_contact_law(&mut c, &pairs);
    bodies::write_bookkeeping(&mut c);
    bodies::write_walls(&mut c);
    bodies::write_particles(&mut c)?;
    if c.rolling {
        contact::write_rolling_fixup(&mut c, walls_only);
    }
    feed::write_feed(&mut c)?;
    run_control::write_engines(&mut c);
    run_control::write_output(&mut c);
    run_control::write_run_loop(&mut c);
    Ok(c.finish())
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
            let gy = crate::model::hertz::effective_shear(g(ep, nup), nup, g(e2, nu2), nu2);
            let gh = crate::model::hertz::effective_shear(g(ep, nup), nup, g(ew, nuw), nuw);
            assert!((gy * c.sqrt() - gh).abs() < 1e-9 * gh);
        }
    }
}
