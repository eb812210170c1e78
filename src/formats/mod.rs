//! Reading particle files that other scripts wrote: a user's own LIGGGHTS or YADE
//! results, whatever heapseg did not generate. [`read`] detects the format from the
//! content (or takes it from [`ReadOptions::format`]), parses the file into raw
//! particles and turns them into a [`Frame`] of the scene, with a note for everything it
//! had to assume.
//!
//! Formats read ([`Format`]):
//! - `heapseg`: heapseg's own CSV frame (`# heapseg frame time=…`, or a run directory's
//!   `final.csv`), and the frame files of heapseg's generated YADE script
//!   (`# heapseg yade frame v1`).
//! - `liggghts`: LIGGGHTS/LAMMPS `dump custom` text ([`dump`]): any column order, any
//!   subset holding positions (`x y z`, `xu yu zu`, or `xs ys zs` scaled by the box
//!   bounds) and `radius` or `diameter`; `id`, `type`, `vx vy vz`, `omegax omegay omegaz`
//!   optional; several snapshots in one file (pick one with [`FrameSel`]).
//! - `vtk`: VTK particle files ([`vtk`]): the legacy ASCII `.vtk` and the XML `.vtu` that
//!   LIGGGHTS 3.8's `dump custom/vtk` writes (both are built into the Debian package),
//!   the spheres `.vtu` of YADE's `VTKRecorder` (appended, base64, zlib) and heapseg's
//!   own `.vtu`.
//! - `yade`: YADE's `yade.export.text` and `yade.export.textExt` ([`text`]): a first line
//!   `#format x_y_z_r`, `x_y_z_r_matId`, `id_x_y_z_r_matId` or `x_y_z_r_attrs` (whose
//!   column names are the last comment line), tab-separated.
//! - `csv`: any table with a [`ColumnMap`] (`--columns x=0,y=1,z=2,r=3` or by header
//!   name) naming which column is which.
//!
//! What a file lacks is assumed and said in [`Loaded::notes`]: no velocities → every
//! particle at rest (the heap is taken as settled); no species or types, or types that
//! do not match the scene's species diameters → species from radius classes (nearest
//! scene diameter); no time → t = 0; no ids → numbered in file order.
//!
//! Every parser reports malformed input as [`Error::Parse`] naming the file and the line
//! (exit code 2), and never panics.

pub mod dump;
pub mod text;
pub mod vtk;

use crate::error::{Error, Result};
use crate::frame::{Frame, Particle};
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// The file formats [`read`] understands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// heapseg's CSV frame (or a run directory), or its YADE script's frame file.
    #[value(alias = "native")]
    Heapseg,
    /// LIGGGHTS `dump custom` text.
    Liggghts,
    /// VTK particles: legacy ASCII `.vtk` or XML `.vtu`.
    Vtk,
    /// YADE `export.text` / `export.textExt` (or heapseg's own frames of a YADE run).
    Yade,
    /// A generic CSV or whitespace table; needs `--columns`.
    Csv,
}

impl Format {
    pub fn name(self) -> &'static str {
        match self {
            Format::Heapseg => "heapseg",
            Format::Liggghts => "liggghts",
            Format::Vtk => "vtk",
            Format::Yade => "yade",
            Format::Csv => "csv",
        }
    }
}

/// Which snapshot of a multi-snapshot file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrameSel {
    /// The last one (default).
    #[default]
    Last,
    /// The N-th in file order, 0 first.
    Index(usize),
}

impl std::str::FromStr for FrameSel {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        if s == "last" {
            return Ok(FrameSel::Last);
        }
        s.parse().map(FrameSel::Index).map_err(|_| {
            Error::Input(format!(
                "--frame {s:?}: expected `last` or a snapshot index (0 = the first)"
            ))
        })
    }
}

/// Which column of a generic table holds which quantity (see [`ColumnMap::parse`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ColumnMap {
    /// (quantity, column), quantity one of [`text::QUANTITIES`].
    pub entries: Vec<(String, ColumnRef)>,
}

/// A column by 0-based index or by header name.
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnRef {
    Index(usize),
    Name(String),
}

impl ColumnMap {
    /// Parse `x=0,y=1,z=2,r=3` or `x=X,y=Y,z=Z,d=diam` (names: the header's column
    /// names). Quantities: x y z, r (radius) or d (diameter), and optionally id,
    /// species (0-based), type (1-based), vx vy vz.
    pub fn parse(spec: &str) -> Result<Self> {
        let bad = |m: String| Error::Input(format!("--columns {spec:?}: {m}"));
        let mut entries: Vec<(String, ColumnRef)> = Vec::new();
        for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| bad(format!("`{part}`: expected QUANTITY=COLUMN")))?;
            let k = k.trim();
            let v = v.trim();
            if !text::QUANTITIES.contains(&k) {
                return Err(bad(format!(
                    "unknown quantity `{k}` (valid: {})",
                    text::QUANTITIES.join(", ")
                )));
            }
            if entries.iter().any(|(q, _)| q == k) {
                return Err(bad(format!("`{k}` given twice")));
            }
            if v.is_empty() {
                return Err(bad(format!("`{k}=`: no column")));
            }
            let c = match v.parse::<usize>() {
                Ok(i) => ColumnRef::Index(i),
                Err(_) => ColumnRef::Name(v.to_string()),
            };
            entries.push((k.to_string(), c));
        }
        let has = |q: &str| entries.iter().any(|(k, _)| k == q);
        for q in ["x", "y", "z"] {
            if !has(q) {
                return Err(bad(format!("no column for `{q}`")));
            }
        }
        if has("r") == has("d") {
            return Err(bad("give exactly one of r (radius) and d (diameter)".into()));
        }
        if has("species") && has("type") {
            return Err(bad("give at most one of species and type".into()));
        }
        let v = ["vx", "vy", "vz"].iter().filter(|q| has(q)).count();
        if v != 0 && v != 3 {
            return Err(bad("vx, vy, vz: all three or none".into()));
        }
        Ok(Self { entries })
    }

    pub fn get(&self, q: &str) -> Option<&ColumnRef> {
        self.entries.iter().find(|(k, _)| k == q).map(|(_, c)| c)
    }
}

/// How to read a file.
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    /// `None`: detect from the content.
    pub format: Option<Format>,
    pub frame: FrameSel,
    /// For [`Format::Csv`] (given alone, it selects that format).
    pub columns: Option<ColumnMap>,
}

/// What a particle file says about one particle (anything it lacks is `None`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawParticle {
    pub id: Option<u64>,
    /// A type or material number of the code (see [`RawFrame::kind`]).
    pub kind: Option<i64>,
    pub radius: f64,
    pub position: [f64; 3],
    pub velocity: Option<[f64; 3]>,
    pub omega: Option<[f64; 3]>,
}

/// What the particle numbers in [`RawParticle::kind`] are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// heapseg's species index (0-based).
    Species,
    /// LIGGGHTS atom type (1-based).
    AtomType,
    /// YADE material id (0-based index into `O.materials`).
    MaterialId,
}

/// One snapshot as parsed, before it meets the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct RawFrame {
    /// s, when the file says.
    pub time: Option<f64>,
    /// The code's step number, when the file says.
    pub step: Option<u64>,
    pub kind: Kind,
    pub particles: Vec<RawParticle>,
    /// Line of the snapshot's first line, for errors about the whole snapshot.
    pub line: usize,
}

/// A frame read from a file, with what was detected and assumed.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub frame: Frame,
    pub format: Format,
    /// A more precise description, e.g. `LIGGGHTS dump custom (id type x y z radius)`.
    pub detail: String,
    /// `(index, count)` of the snapshot read, for multi-snapshot files.
    pub snapshot: Option<(usize, usize)>,
    /// Everything assumed (missing velocities, species from radius classes, …).
    pub notes: Vec<String>,
    /// The file actually read (a run directory's `final.csv`).
    pub path: PathBuf,
}

/// The format of `text` from its first line, or `None`.
pub fn detect(text: &str) -> Option<Format> {
    let first = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .unwrap_or("");
    if first.starts_with("ITEM:") {
        Some(Format::Liggghts)
    } else if first.starts_with("# heapseg frame") || first == crate::engines::yade::output::MAGIC {
        Some(Format::Heapseg)
    } else if first.starts_with("#format") {
        Some(Format::Yade)
    } else if first.starts_with("# vtk DataFile")
        || first.starts_with("<?xml")
        || first.starts_with("<VTKFile")
    {
        Some(Format::Vtk)
    } else if first
        .split(',')
        .map(str::trim)
        .collect::<Vec<_>>()
        .starts_with(&["id", "species", "radius"])
        || (first.contains(',')
            && ["id", "species", "radius", "x", "y", "z", "vx", "vy", "vz"]
                .iter()
                .all(|c| first.split(',').any(|h| h.trim() == *c)))
    {
        Some(Format::Heapseg)
    } else {
        None
    }
}

fn input_err(path: &Path, line: usize, message: String) -> Error {
    Error::Parse {
        file: path.display().to_string(),
        line,
        message,
    }
}

/// Read one frame of `path` (a file, or a run directory: its `final.csv`) for `scene`.
pub fn read(path: &Path, scene: &Scene, opts: &ReadOptions) -> Result<Loaded> {
    let path: PathBuf = if path.is_dir() {
        path.join("final.csv")
    } else {
        path.to_path_buf()
    };
    let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
    let file = path.display().to_string();
    // A gzip-compressed file (a stored reference's `seed-<k>.csv.gz`, a user's `dump.gz`)
    // is read decompressed, whatever its format.
    let gzipped = bytes.starts_with(&[0x1f, 0x8b]);
    let bytes = if gzipped {
        use std::io::Read;
        let mut out = Vec::new();
        flate2::read::GzDecoder::new(&bytes[..])
            .read_to_end(&mut out)
            .map_err(|e| {
                Error::Input(format!(
                    "{file}: starts like a gzip file but cannot be decompressed: {e}"
                ))
            })?;
        out
    } else {
        bytes
    };
    let mut loaded = read_bytes(path, bytes, scene, opts)?;
    if gzipped {
        loaded.detail.push_str(", gzip-compressed");
    }
    Ok(loaded)
}

fn read_bytes(path: PathBuf, bytes: Vec<u8>, scene: &Scene, opts: &ReadOptions) -> Result<Loaded> {
    let file = path.display().to_string();
    // XML VTK may carry raw (non-UTF-8) appended data: read it as bytes.
    let xml = bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'<');
    if xml && matches!(opts.format, None | Some(Format::Vtk)) && opts.columns.is_none() {
        single_snapshot(opts.frame, &file, "a VTK file")?;
        let (raw, detail) = vtk::parse_xml(&bytes, &file)?;
        let mut notes = Vec::new();
        let frame = to_frame(raw, scene, &file, &mut notes)?;
        return Ok(Loaded {
            frame,
            format: Format::Vtk,
            detail,
            snapshot: None,
            notes,
            path,
        });
    }
    let text = crate::error::text_from_bytes(&path, bytes)?;
    let format = match (opts.format, &opts.columns) {
        (Some(f), _) => f,
        (None, Some(_)) => Format::Csv,
        (None, None) => detect(&text).ok_or_else(|| {
            let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
            let first: String = first.chars().take(60).collect();
            input_err(
                &path,
                1,
                format!(
                    "cannot tell the format from the first line {first:?}: heapseg reads its own CSV frames, LIGGGHTS `dump custom` (ITEM: TIMESTEP …), VTK (.vtk, .vtu), YADE export.text/textExt (#format …); for any other table give --columns (e.g. --columns x=0,y=1,z=2,r=3)"
                ),
            )
        })?,
    };
    if opts.columns.is_some() && format != Format::Csv {
        return Err(Error::Input(format!(
            "--columns applies to --format csv only (the format here is {})",
            format.name()
        )));
    }
    let single = |what: &str| single_snapshot(opts.frame, &file, what);
    let (raw, detail, snapshot) = match format {
        Format::Heapseg => {
            single("a heapseg frame")?;
            let first = text.lines().next().unwrap_or("").trim_end();
            let frame = if first == crate::engines::yade::output::MAGIC {
                crate::engines::yade::output::parse_frame(&text, &file, Some(scene.species.len()))?
                    .frame
            } else {
                let f = Frame::parse_csv(&text, &file)?;
                if let Some(p) = f
                    .particles
                    .iter()
                    .find(|p| p.species as usize >= scene.species.len())
                {
                    return Err(Error::Parse {
                        file: file.clone(),
                        line: 1,
                        message: format!(
                            "particle {} has species {}: the scene {} has {} species (0–{})",
                            p.id,
                            p.species,
                            scene.name,
                            scene.species.len(),
                            scene.species.len().saturating_sub(1)
                        ),
                    });
                }
                f
            };
            return Ok(Loaded {
                frame,
                format,
                detail: "heapseg frame".into(),
                snapshot: None,
                notes: Vec::new(),
                path,
            });
        }
        Format::Liggghts => {
            let mut snaps = dump::parse(&text, &file)?;
            let n = snaps.len();
            let k = match opts.frame {
                FrameSel::Last => n - 1,
                FrameSel::Index(k) if k < n => k,
                FrameSel::Index(k) => {
                    return Err(Error::Input(format!(
                        "--frame {k}: {file} holds {n} snapshot(s) (0–{})",
                        n - 1
                    )));
                }
            };
            let s = snaps.swap_remove(k);
            let detail = format!("LIGGGHTS dump custom ({})", s.columns.join(" "));
            let mut raw = s.raw;
            if let (None, Some(step)) = (raw.time, raw.step) {
                raw.time = scene.time_step().map(|dt| step as f64 * dt);
            }
            (raw, detail, Some((k, n)))
        }
        Format::Vtk => {
            single("a VTK file")?;
            let (raw, detail) = vtk::parse(&text, &file)?;
            (raw, detail, None)
        }
        Format::Yade => {
            single("a YADE export")?;
            let first = text.lines().next().unwrap_or("").trim();
            if !first.starts_with("#format") {
                // heapseg's own frames of a YADE run
                return read(
                    &path,
                    scene,
                    &ReadOptions {
                        format: Some(Format::Heapseg),
                        ..opts.clone()
                    },
                );
            }
            let (raw, detail) = text::parse_yade(&text, &file)?;
            (raw, detail, None)
        }
        Format::Csv => {
            single("a table")?;
            let cols = opts.columns.as_ref().ok_or_else(|| {
                Error::Input(
                    "--format csv needs --columns naming which column is which, e.g. --columns x=0,y=1,z=2,r=3 (0-based indices) or --columns x=X,y=Y,z=Z,d=diameter (header names)"
                        .to_string(),
                )
            })?;
            let raw = text::parse_table(&text, &file, cols)?;
            (raw, "table with --columns".to_string(), None)
        }
    };
    let mut notes = Vec::new();
    if let Some((k, n)) = snapshot
        && n > 1
    {
        notes.push(format!(
            "snapshot {k} of {n} in the file (0 = first){}",
            raw.step
                .map(|s| format!(", timestep {s}"))
                .unwrap_or_default()
        ));
    }
    let frame = to_frame(raw, scene, &file, &mut notes)?;
    Ok(Loaded {
        frame,
        format,
        detail,
        snapshot,
        notes,
        path,
    })
}

fn single_snapshot(sel: FrameSel, file: &str, what: &str) -> Result<()> {
    match sel {
        FrameSel::Last | FrameSel::Index(0) => Ok(()),
        FrameSel::Index(n) => Err(Error::Input(format!(
            "--frame {n}: {file} is {what}, which holds one snapshot (use 0 or last)"
        ))),
    }
}

/// Species index (0-based) whose diameter is nearest to `2 r` (in ratio).
fn nearest_species(scene: &Scene, radius: f64) -> u32 {
    let mut best = (f64::INFINITY, 0u32);
    for (i, s) in scene.species.iter().enumerate() {
        let d = ((2.0 * radius) / s.diameter).ln().abs();
        if d < best.0 {
            best = (d, i as u32);
        }
    }
    best.1
}

/// Turn a parsed snapshot into a [`Frame`] of `scene`, adding a note for each
/// assumption.
pub fn to_frame(
    raw: RawFrame,
    scene: &Scene,
    file: &str,
    notes: &mut Vec<String>,
) -> Result<Frame> {
    let n_species = scene.species.len();
    if n_species == 0 {
        return Err(Error::Input(format!(
            "scene {}: has no species to map the particles to",
            scene.name
        )));
    }
    let time = match raw.time {
        Some(t) => t,
        None => {
            notes.push("the file holds no time: t = 0 reported".into());
            0.0
        }
    };
    if raw.step.is_some() && raw.kind == Kind::AtomType {
        notes.push(format!(
            "time = timestep {} × the scene's time step",
            raw.step.unwrap_or(0)
        ));
    }
    let np = raw.particles.len();
    let with_vel = raw
        .particles
        .iter()
        .filter(|p| p.velocity.is_some())
        .count();
    if np > 0 && with_vel == 0 {
        notes.push(
            "the file holds no velocities: the heap is assumed settled (every particle taken as at rest)"
                .into(),
        );
    }
    let with_id = raw.particles.iter().filter(|p| p.id.is_some()).count();
    if np > 0 && with_id == 0 {
        notes.push("the file holds no particle ids: numbered 1, 2, … in file order".into());
    }
    // Species from the file's kinds, if they fit the scene; radius classes otherwise.
    let base = match raw.kind {
        Kind::AtomType => 1,
        Kind::Species | Kind::MaterialId => 0,
    };
    let kind_name = match raw.kind {
        Kind::Species => "species",
        Kind::AtomType => "atom type",
        Kind::MaterialId => "material id",
    };
    let dmin = scene
        .species
        .iter()
        .map(|s| s.diameter)
        .fold(f64::INFINITY, f64::min);
    let dmax = scene.species.iter().map(|s| s.diameter).fold(0.0, f64::max);
    let sizes_differ = dmax > 1.05 * dmin;
    let have_kinds = np > 0 && raw.particles.iter().all(|p| p.kind.is_some());
    let classes = scene
        .species
        .iter()
        .map(|s| format!("{} d = {} mm", s.name, s.diameter * 1e3))
        .collect::<Vec<_>>()
        .join(", ");
    let mut use_kinds = have_kinds;
    if have_kinds {
        let out_of_range = raw
            .particles
            .iter()
            .filter_map(|p| p.kind)
            .find(|&k| k < base || (k - base) as u64 >= n_species as u64);
        let mismatched = if sizes_differ {
            raw.particles
                .iter()
                .filter(|p| {
                    p.kind.and_then(|k| k.checked_sub(base))
                        != Some(nearest_species(scene, p.radius) as i64)
                })
                .count()
        } else {
            0
        };
        if let Some(k) = out_of_range {
            use_kinds = false;
            notes.push(format!(
                "{kind_name} {k} names no species of the scene ({n_species} species): species from radius classes instead (nearest scene diameter: {classes})"
            ));
        } else if mismatched > 0 {
            use_kinds = false;
            notes.push(format!(
                "the {kind_name}s do not match the scene's species diameters ({mismatched} of {np} particles): species from radius classes instead (nearest scene diameter: {classes})"
            ));
        } else {
            notes.push(format!(
                "species from the {kind_name}{}",
                if base == 1 {
                    " (type 1 = species 0, …)"
                } else {
                    ""
                }
            ));
        }
    } else if np > 0 {
        if n_species == 1 {
            notes.push(format!(
                "no species in the file: all taken as {}",
                scene.species[0].name
            ));
        } else {
            notes.push(format!(
                "no species in the file: species from radius classes (nearest scene diameter: {classes})"
            ));
        }
    }
    let mut frame = Frame::new(time);
    frame.particles.reserve(np);
    let mut seen = std::collections::HashSet::with_capacity(np);
    for (i, p) in raw.particles.iter().enumerate() {
        let id = p.id.unwrap_or(i as u64 + 1);
        if !seen.insert(id) {
            return Err(Error::Parse {
                file: file.to_string(),
                line: raw.line,
                message: format!("particle id {id} appears twice in this snapshot"),
            });
        }
        let species = if use_kinds {
            (p.kind.unwrap_or(base) - base) as u32
        } else {
            nearest_species(scene, p.radius)
        };
        frame.particles.push(Particle {
            id,
            species,
            radius: p.radius,
            position: p.position,
            velocity: p.velocity.unwrap_or([0.0; 3]),
            omega: p.omega,
        });
    }
    frame.sort_by_id();
    Ok(frame)
}

/// Parse a finite float, or say why not.
pub(crate) fn finite(w: &str) -> std::result::Result<f64, String> {
    let v: f64 = w
        .trim()
        .parse()
        .map_err(|_| format!("{w:?} is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{w} is not finite"))
    }
}
