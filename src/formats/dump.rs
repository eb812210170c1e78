//! LIGGGHTS/LAMMPS `dump custom` text as users write it: `ITEM: TIMESTEP`, `ITEM: NUMBER
//! OF ATOMS`, `ITEM: BOX BOUNDS …` (three lines, a triclinic box adds a tilt factor to
//! each), `ITEM: ATOMS <columns>` and one row per atom; several snapshots may follow each
//! other.
//!
//! Columns in any order. Needed: a position triple, `x y z`, `xu yu zu` (unwrapped) or
//! `xs ys zs` (scaled: x = xlo + xs (xhi − xlo), orthogonal boxes only), and `radius` or
//! `diameter`. Optional: `id`, `type`, `vx vy vz`, `omegax omegay omegaz` (each triple
//! all or none). Other columns (`mass`, `fx`, `c_…`) are ignored. Unlike the strict
//! reader of heapseg's own decks ([`crate::engines::liggghts::dump`]), nothing else is
//! required.

use super::{Kind, RawFrame, RawParticle, finite};
use crate::error::{Error, Result};

/// One parsed snapshot: the particles and the dump's column names.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub raw: RawFrame,
    pub columns: Vec<String>,
    pub bounds: [[f64; 2]; 3],
}

struct Cols {
    id: Option<usize>,
    kind: Option<usize>,
    radius: usize,
    diameter: bool,
    pos: [usize; 3],
    scaled: bool,
    vel: Option<[usize; 3]>,
    omega: Option<[usize; 3]>,
}

fn triple(
    cols: &[String],
    names: [&str; 3],
    perr: &dyn Fn(String) -> Error,
) -> Result<Option<[usize; 3]>> {
    let at = |n: &str| cols.iter().position(|c| c == n);
    match (at(names[0]), at(names[1]), at(names[2])) {
        (Some(a), Some(b), Some(c)) => Ok(Some([a, b, c])),
        (None, None, None) => Ok(None),
        _ => Err(perr(format!(
            "ATOMS header has some but not all of {} (columns: {})",
            names.join(", "),
            cols.join(" ")
        ))),
    }
}

fn find_cols(cols: &[String], triclinic: bool, perr: &dyn Fn(String) -> Error) -> Result<Cols> {
    for (i, c) in cols.iter().enumerate() {
        if cols[..i].contains(c) {
            return Err(perr(format!("ATOMS header names column `{c}` twice")));
        }
    }
    let at = |n: &str| cols.iter().position(|c| c == n);
    let mut pos = None;
    let mut scaled = false;
    for (names, s) in [
        (["x", "y", "z"], false),
        (["xu", "yu", "zu"], false),
        (["xs", "ys", "zs"], true),
        (["xsu", "ysu", "zsu"], true),
    ] {
        if let Some(p) = triple(cols, names, perr)? {
            pos = Some(p);
            scaled = s;
            break;
        }
    }
    let Some(pos) = pos else {
        return Err(perr(format!(
            "ATOMS header has no positions (columns: {}); heapseg needs x y z (or xu yu zu, or xs ys zs) and radius or diameter",
            cols.join(" ")
        )));
    };
    if scaled && triclinic {
        return Err(perr(
            "scaled coordinates (xs ys zs) in a triclinic box are not read; dump x y z instead"
                .into(),
        ));
    }
    let (radius, diameter) = match (at("radius"), at("diameter")) {
        (Some(r), _) => (r, false),
        (None, Some(d)) => (d, true),
        (None, None) => {
            return Err(perr(format!(
                "ATOMS header has no `radius` or `diameter` (columns: {}); heapseg needs the particle sizes",
                cols.join(" ")
            )));
        }
    };
    Ok(Cols {
        id: at("id"),
        kind: at("type"),
        radius,
        diameter,
        pos,
        scaled,
        vel: triple(cols, ["vx", "vy", "vz"], perr)?,
        omega: triple(cols, ["omegax", "omegay", "omegaz"], perr)?,
    })
}

/// Parse every snapshot of a dump; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<Vec<Snapshot>> {
    let lines: Vec<&str> = text.lines().collect();
    let perr = |line: usize, message: String| Error::Parse {
        file: file.to_string(),
        line,
        message,
    };
    let get = |i: usize, what: &str| -> Result<&str> {
        lines.get(i).map(|l| l.trim()).ok_or_else(|| {
            perr(
                i + 1,
                format!("file ends early (truncated?): expected {what}"),
            )
        })
    };
    let expect_item = |i: usize, item: &str| -> Result<()> {
        let l = get(i, item)?;
        if l == item {
            Ok(())
        } else {
            Err(perr(i + 1, format!("expected `{item}`, found {l:?}")))
        }
    };
    let mut out = Vec::new();
    let mut i = 0usize;
    while i < lines.len() {
        if lines[i].trim().is_empty() {
            i += 1;
            continue;
        }
        let head = i + 1;
        expect_item(i, "ITEM: TIMESTEP")?;
        i += 1;
        let s = get(i, "the timestep")?;
        let step: u64 = s.parse().map_err(|_| {
            perr(
                i + 1,
                format!("timestep {s:?} is not a non-negative integer"),
            )
        })?;
        i += 1;
        expect_item(i, "ITEM: NUMBER OF ATOMS")?;
        i += 1;
        let s = get(i, "the number of atoms")?;
        let natoms: usize = s.parse().map_err(|_| {
            perr(
                i + 1,
                format!("number of atoms {s:?} is not a non-negative integer"),
            )
        })?;
        i += 1;
        let l = get(i, "ITEM: BOX BOUNDS")?;
        let Some(flags) = l.strip_prefix("ITEM: BOX BOUNDS") else {
            return Err(perr(
                i + 1,
                format!("expected `ITEM: BOX BOUNDS …`, found {l:?}"),
            ));
        };
        let triclinic = flags.trim().starts_with("xy");
        i += 1;
        let mut bounds = [[0.0; 2]; 3];
        for (k, b) in bounds.iter_mut().enumerate() {
            let s = get(i, "a box bounds line")?;
            let w: Vec<&str> = s.split_whitespace().collect();
            let want = if triclinic { 3 } else { 2 };
            if w.len() != want {
                return Err(perr(
                    i + 1,
                    format!(
                        "box bounds of {}: expected {want} numbers, found {}",
                        ["x", "y", "z"][k],
                        w.len()
                    ),
                ));
            }
            for j in 0..2 {
                b[j] = finite(w[j]).map_err(|m| perr(i + 1, format!("box bounds: {m}")))?;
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
        let hl = i + 1;
        let c = find_cols(&columns, triclinic, &|m| perr(hl, m))?;
        i += 1;
        let mut particles = Vec::with_capacity(natoms.min(lines.len().saturating_sub(i)));
        for k in 0..natoms {
            let Some(row) = lines.get(i).map(|r| r.trim()) else {
                return Err(perr(
                    i + 1,
                    format!(
                        "file ends early (truncated?): NUMBER OF ATOMS = {natoms} but {k} atom lines follow"
                    ),
                ));
            };
            if row.starts_with("ITEM:") {
                return Err(perr(
                    i + 1,
                    format!(
                        "NUMBER OF ATOMS = {natoms} but only {k} atom lines before the next ITEM"
                    ),
                ));
            }
            let w: Vec<&str> = row.split_whitespace().collect();
            if w.len() != columns.len() {
                return Err(perr(
                    i + 1,
                    format!(
                        "expected {} values ({}), found {}",
                        columns.len(),
                        columns.join(" "),
                        w.len()
                    ),
                ));
            }
            let line = i + 1;
            let num = |idx: usize| -> Result<f64> {
                finite(w[idx]).map_err(|m| perr(line, format!("column `{}`: {m}", columns[idx])))
            };
            let int = |idx: usize| -> Result<i64> {
                w[idx].parse::<i64>().map_err(|_| {
                    perr(
                        line,
                        format!("column `{}` = {:?} is not an integer", columns[idx], w[idx]),
                    )
                })
            };
            let id = match c.id {
                Some(idx) => Some(u64::try_from(int(idx)?).map_err(|_| {
                    perr(
                        line,
                        format!("column `id` = {}: must not be negative", w[idx]),
                    )
                })?),
                None => None,
            };
            let kind = match c.kind {
                Some(idx) => Some(int(idx)?),
                None => None,
            };
            let mut radius = num(c.radius)?;
            if c.diameter {
                radius *= 0.5;
            }
            if radius <= 0.0 {
                return Err(perr(line, format!("radius {radius} must be positive")));
            }
            let mut position = [num(c.pos[0])?, num(c.pos[1])?, num(c.pos[2])?];
            if c.scaled {
                for (k, p) in position.iter_mut().enumerate() {
                    *p = bounds[k][0] + *p * (bounds[k][1] - bounds[k][0]);
                }
            }
            let velocity = match c.vel {
                Some(v) => Some([num(v[0])?, num(v[1])?, num(v[2])?]),
                None => None,
            };
            let omega = match c.omega {
                Some(o) => Some([num(o[0])?, num(o[1])?, num(o[2])?]),
                None => None,
            };
            particles.push(RawParticle {
                id,
                kind,
                radius,
                position,
                velocity,
                omega,
            });
            i += 1;
        }
        if let Some(next) = lines.get(i).map(|l| l.trim())
            && !next.is_empty()
            && !next.starts_with("ITEM:")
        {
            return Err(perr(
                i + 1,
                format!("more atom lines than NUMBER OF ATOMS = {natoms} (or a stray line)"),
            ));
        }
        out.push(Snapshot {
            raw: RawFrame {
                time: None,
                step: Some(step),
                kind: Kind::AtomType,
                particles,
                line: head,
            },
            columns,
            bounds,
        });
    }
    if out.is_empty() {
        return Err(perr(1, "no snapshot found (empty file?)".into()));
    }
    Ok(out)
}
