//! Parser for LIGGGHTS/LAMMPS `dump custom` text files → [`Frame`]s.
//!
//! A file holds one or more snapshots, each
//!
//! ```text
//! ITEM: TIMESTEP
//! 2000
//! ITEM: NUMBER OF ATOMS
//! 3
//! ITEM: BOX BOUNDS ff ff ff        (a triclinic box adds "xy xz yz" and a third number)
//! -0.01 0.01
//! -0.01 0.01
//! 0 0.02
//! ITEM: ATOMS id type radius x y z vx vy vz omegax omegay omegaz
//! 1 1 0.001 ...
//! ```
//!
//! Columns may come in any order (`id`, `type`, `radius` or `diameter`, `x y z`, `vx vy
//! vz` are required; `omegax omegay omegaz` are optional, all three or none), ids need
//! not be sorted. A truncated file, an atom count that does not match, a bad number,
//! NaN/inf, a duplicate id or an unknown atom type give [`Error::Parse`] with the line
//! number; the parser never panics.

use crate::error::{Error, Result};
use crate::frame::{Frame, Particle};
use std::path::Path;

/// One atom row of a dump.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DumpAtom {
    pub id: u64,
    /// LIGGGHTS atom type (1-based).
    pub atom_type: u32,
    pub radius: f64,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub omega: Option<[f64; 3]>,
}

/// One snapshot of a dump file.
#[derive(Debug, Clone, PartialEq)]
pub struct DumpFrame {
    pub timestep: u64,
    /// Box bounds (lo, hi) per axis as printed (LIGGGHTS prints them with 6 digits).
    pub bounds: [[f64; 2]; 3],
    /// Boundary flags of the `BOX BOUNDS` line, e.g. `ff ff ff`.
    pub boundary: String,
    /// Column names in file order.
    pub columns: Vec<String>,
    pub atoms: Vec<DumpAtom>,
    /// Line of the `ITEM: TIMESTEP` header (1-based), for later error messages.
    pub line: usize,
}

impl DumpFrame {
    /// Convert to a [`Frame`]: time = timestep × `dt`, species = type − 1. Atom types
    /// above `n_species` (wall material types) are an error. Particles are sorted by id.
    pub fn to_frame(&self, dt: f64, n_species: usize, file: &str) -> Result<Frame> {
        let mut frame = Frame::new(self.timestep as f64 * dt);
        frame.particles.reserve(self.atoms.len());
        for a in &self.atoms {
            if a.atom_type == 0 || a.atom_type as usize > n_species {
                return Err(Error::Parse {
                    file: file.to_string(),
                    line: self.line,
                    message: format!(
                        "atom {} has type {}: the scene has {} species (types 1–{})",
                        a.id, a.atom_type, n_species, n_species
                    ),
                });
            }
            frame.particles.push(Particle {
                id: a.id,
                species: a.atom_type - 1,
                radius: a.radius,
                position: a.position,
                velocity: a.velocity,
                omega: a.omega,
            });
        }
        frame.sort_by_id();
        Ok(frame)
    }
}

/// Read and parse a dump file.
pub fn read_dump(path: impl AsRef<Path>) -> Result<Vec<DumpFrame>> {
    let path = path.as_ref();
    let text = crate::error::read_text(path)?;
    parse_dump(&text, &path.display().to_string())
}

/// Read one-frame-per-file dumps (or several multi-frame files), in the order given.
pub fn read_dumps(paths: &[impl AsRef<Path>]) -> Result<Vec<DumpFrame>> {
    let mut out = Vec::new();
    for p in paths {
        out.extend(read_dump(p)?);
    }
    Ok(out)
}

/// Column indices of the quantities a frame needs.
struct Cols {
    id: usize,
    atom_type: usize,
    radius: usize,
    /// true when the column is `diameter` (halved on read).
    diameter: bool,
    pos: [usize; 3],
    vel: [usize; 3],
    omega: Option<[usize; 3]>,
}

fn find_cols(cols: &[String], perr: &dyn Fn(String) -> Error) -> Result<Cols> {
    let at = |name: &str| cols.iter().position(|c| c == name);
    let need = |name: &str| {
        at(name).ok_or_else(|| {
            perr(format!(
                "ATOMS header has no column `{name}` (columns: {}); heapseg needs id, type, radius, x, y, z, vx, vy, vz",
                cols.join(" ")
            ))
        })
    };
    for (i, c) in cols.iter().enumerate() {
        if cols[..i].contains(c) {
            return Err(perr(format!("ATOMS header names column `{c}` twice")));
        }
    }
    let (radius, diameter) = match (at("radius"), at("diameter")) {
        (Some(r), _) => (r, false),
        (None, Some(d)) => (d, true),
        (None, None) => (need("radius")?, false),
    };
    let omega = match (at("omegax"), at("omegay"), at("omegaz")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        (None, None, None) => None,
        _ => {
            return Err(perr(
                "ATOMS header has some but not all of omegax, omegay, omegaz".into(),
            ));
        }
    };
    Ok(Cols {
        id: need("id")?,
        atom_type: need("type")?,
        radius,
        diameter,
        pos: [need("x")?, need("y")?, need("z")?],
        vel: [need("vx")?, need("vy")?, need("vz")?],
        omega,
    })
}

/// Parse dump text; `file` names it in errors.
pub fn parse_dump(text: &str, file: &str) -> Result<Vec<DumpFrame>> {
    let lines: Vec<&str> = text.lines().collect();
    let perr = |line: usize, message: String| Error::Parse {
        file: file.to_string(),
        line,
        message,
    };
    // (1-based line number, trimmed text) of line index i, or a truncation error
    let get = |i: usize, what: &str| -> Result<&str> {
        lines.get(i).map(|l| l.trim()).ok_or_else(|| {
            perr(
                i + 1,
                format!("file ends early (truncated?): expected {what}"),
            )
        })
    };
    let mut frames = Vec::new();
    let mut i = 0usize;
    while i < lines.len() {
        if lines[i].trim().is_empty() {
            i += 1;
            continue;
        }
        let head_line = i + 1;
        let l = get(i, "ITEM: TIMESTEP")?;
        if l != "ITEM: TIMESTEP" {
            return Err(perr(
                i + 1,
                format!("expected `ITEM: TIMESTEP`, found {l:?}"),
            ));
        }
        i += 1;
        let s = get(i, "the timestep number")?;
        let timestep: u64 = s
            .parse()
            .map_err(|_| perr(i + 1, format!("timestep {s:?}: not a non-negative integer")))?;
        i += 1;
        let l = get(i, "ITEM: NUMBER OF ATOMS")?;
        if l != "ITEM: NUMBER OF ATOMS" {
            return Err(perr(
                i + 1,
                format!("expected `ITEM: NUMBER OF ATOMS`, found {l:?}"),
            ));
        }
        i += 1;
        let s = get(i, "the number of atoms")?;
        let natoms: usize = s.parse().map_err(|_| {
            perr(
                i + 1,
                format!("number of atoms {s:?}: not a non-negative integer"),
            )
        })?;
        i += 1;
        let l = get(i, "ITEM: BOX BOUNDS")?;
        let Some(flags) = l.strip_prefix("ITEM: BOX BOUNDS") else {
            return Err(perr(
                i + 1,
                format!("expected `ITEM: BOX BOUNDS ...`, found {l:?}"),
            ));
        };
        let boundary = flags.trim().to_string();
        let triclinic = boundary.starts_with("xy");
        i += 1;
        let mut bounds = [[0.0; 2]; 3];
        for (k, b) in bounds.iter_mut().enumerate() {
            let s = get(i, "a box bounds line")?;
            let words: Vec<&str> = s.split_whitespace().collect();
            let want = if triclinic { 3 } else { 2 };
            if words.len() != want {
                return Err(perr(
                    i + 1,
                    format!(
                        "box bounds line for axis {}: expected {want} numbers, found {}",
                        ["x", "y", "z"][k],
                        words.len()
                    ),
                ));
            }
            for (j, w) in words.iter().take(2).enumerate() {
                b[j] = parse_finite(w).map_err(|m| perr(i + 1, format!("box bounds: {m}")))?;
            }
            i += 1;
        }
        let l = get(i, "ITEM: ATOMS")?;
        let Some(cols) = l.strip_prefix("ITEM: ATOMS") else {
            return Err(perr(
                i + 1,
                format!("expected `ITEM: ATOMS <columns>`, found {l:?}"),
            ));
        };
        let columns: Vec<String> = cols.split_whitespace().map(str::to_string).collect();
        let header_line = i + 1;
        let c = find_cols(&columns, &|m| perr(header_line, m))?;
        i += 1;
        // a corrupted count must not reserve more than the lines that are there
        let room = natoms.min(lines.len().saturating_sub(i));
        let mut atoms = Vec::with_capacity(room);
        let mut seen = std::collections::HashSet::with_capacity(room);
        for k in 0..natoms {
            let Some(raw) = lines.get(i) else {
                return Err(perr(
                    i + 1,
                    format!(
                        "file ends early (truncated?): NUMBER OF ATOMS = {natoms} but only {k} atom lines follow"
                    ),
                ));
            };
            let row = raw.trim();
            if row.starts_with("ITEM:") {
                return Err(perr(
                    i + 1,
                    format!(
                        "NUMBER OF ATOMS = {natoms} but only {k} atom lines before the next ITEM"
                    ),
                ));
            }
            let words: Vec<&str> = row.split_whitespace().collect();
            if words.len() != columns.len() {
                return Err(perr(
                    i + 1,
                    format!(
                        "expected {} values ({}), found {}",
                        columns.len(),
                        columns.join(" "),
                        words.len()
                    ),
                ));
            }
            let line = i + 1;
            let num = |idx: usize| -> Result<f64> {
                parse_finite(words[idx])
                    .map_err(|m| perr(line, format!("column `{}`: {m}", columns[idx])))
            };
            let int = |idx: usize| -> Result<u64> {
                words[idx].parse::<u64>().map_err(|_| {
                    perr(
                        line,
                        format!(
                            "column `{}` = {:?}: not a non-negative integer",
                            columns[idx], words[idx]
                        ),
                    )
                })
            };
            let id = int(c.id)?;
            let atom_type = u32::try_from(int(c.atom_type)?).map_err(|_| {
                perr(
                    line,
                    format!("column `type` = {}: too large", words[c.atom_type]),
                )
            })?;
            let mut radius = num(c.radius)?;
            if c.diameter {
                radius *= 0.5;
            }
            if radius <= 0.0 {
                return Err(perr(
                    line,
                    format!("atom {id}: radius {radius} must be positive"),
                ));
            }
            let position = [num(c.pos[0])?, num(c.pos[1])?, num(c.pos[2])?];
            let velocity = [num(c.vel[0])?, num(c.vel[1])?, num(c.vel[2])?];
            let omega = match c.omega {
                Some(o) => Some([num(o[0])?, num(o[1])?, num(o[2])?]),
                None => None,
            };
            if !seen.insert(id) {
                return Err(perr(
                    line,
                    format!("atom id {id} appears twice in this frame"),
                ));
            }
            atoms.push(DumpAtom {
                id,
                atom_type,
                radius,
                position,
                velocity,
                omega,
            });
            i += 1;
        }
        // anything before the next ITEM that is not blank is an extra atom line
        if let Some(next) = lines.get(i) {
            let t = next.trim();
            if !t.is_empty() && !t.starts_with("ITEM:") {
                return Err(perr(
                    i + 1,
                    format!("more atom lines than NUMBER OF ATOMS = {natoms} (or a stray line)"),
                ));
            }
        }
        frames.push(DumpFrame {
            timestep,
            bounds,
            boundary,
            columns,
            atoms,
            line: head_line,
        });
    }
    if frames.is_empty() {
        return Err(perr(1, "no snapshot found (empty file?)".into()));
    }
    Ok(frames)
}

fn parse_finite(w: &str) -> std::result::Result<f64, String> {
    let v: f64 = w.parse().map_err(|_| format!("{w:?}: not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{w}: not finite"))
    }
}
