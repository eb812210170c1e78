//! Plain-text particle tables: YADE's `yade.export.text` / `yade.export.textExt`, and a
//! generic table whose columns a [`ColumnMap`] names.
//!
//! YADE (as YADE 2023.02a writes them; one sphere per line, tab-separated, first line
//! `#format <name>`):
//! - `x_y_z_r` (also what `export.text` writes), `x_y_z_r_matId`, `id_x_y_z_r_matId`;
//! - `x_y_z_r_attrs`: the last comment line names the columns (`# x y z r vx vy vz`);
//!   columns named `vx vy vz` are read as the velocity, others are ignored.
//!
//! A generic table: comma-separated when its first non-comment line holds a comma,
//! whitespace-separated otherwise; no quoted fields; lines starting with `#` are
//! comments. With column names in the map, the first non-comment line is the header;
//! with indices only, a first line whose mapped fields are not all numbers is taken as a
//! header and skipped.

use super::{ColumnMap, ColumnRef, Kind, RawFrame, RawParticle, finite};
use crate::error::{Error, Result};

/// Quantities a [`ColumnMap`] may name.
pub const QUANTITIES: &[&str] = &[
    "x", "y", "z", "r", "d", "id", "species", "type", "vx", "vy", "vz",
];

/// YADE `textExt` formats read.
pub const YADE_FORMATS: &[&str] = &[
    "x_y_z_r",
    "x_y_z_r_matId",
    "id_x_y_z_r_matId",
    "x_y_z_r_attrs",
];

fn perr(file: &str, line: usize, message: String) -> Error {
    Error::Parse {
        file: file.to_string(),
        line,
        message,
    }
}

/// Parse a YADE `export.text` / `export.textExt` file; returns the snapshot and a
/// description of the format.
pub fn parse_yade(text: &str, file: &str) -> Result<(RawFrame, String)> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim()));
    let (_, first) = lines.next().unwrap_or((1, ""));
    let fmt = first
        .strip_prefix("#format")
        .map(str::trim)
        .ok_or_else(|| {
            perr(
                file,
                1,
                format!("expected `#format <name>`, found {first:?}"),
            )
        })?;
    if !YADE_FORMATS.contains(&fmt) {
        return Err(perr(
            file,
            1,
            format!(
                "YADE textExt format `{fmt}` is not read (valid: {}); export with one of those",
                YADE_FORMATS.join(", ")
            ),
        ));
    }
    let mut names: Vec<String> = match fmt {
        "x_y_z_r" => vec!["x", "y", "z", "r"],
        "x_y_z_r_matId" => vec!["x", "y", "z", "r", "matId"],
        "id_x_y_z_r_matId" => vec!["id", "x", "y", "z", "r", "matId"],
        _ => Vec::new(),
    }
    .into_iter()
    .map(str::to_string)
    .collect();
    let attrs = fmt == "x_y_z_r_attrs";
    let mut particles = Vec::new();
    for (ln, line) in lines {
        if line.is_empty() {
            continue;
        }
        if let Some(c) = line.strip_prefix('#') {
            if attrs && particles.is_empty() {
                names = c.split_whitespace().map(str::to_string).collect();
            }
            continue;
        }
        if attrs && names.len() < 4 {
            return Err(perr(
                file,
                ln,
                "x_y_z_r_attrs: no comment line naming the columns (e.g. `# x y z r vx vy vz`) before the first sphere".into(),
            ));
        }
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.len() != names.len() {
            return Err(perr(
                file,
                ln,
                format!(
                    "expected {} values ({}), found {}",
                    names.len(),
                    names.join(" "),
                    w.len()
                ),
            ));
        }
        let col = |n: &str| names.iter().position(|c| c == n);
        let num = |n: &str| -> Result<Option<f64>> {
            match col(n) {
                Some(k) => finite(w[k])
                    .map(Some)
                    .map_err(|m| perr(file, ln, format!("{n}: {m}"))),
                None => Ok(None),
            }
        };
        let need = |n: &str| -> Result<f64> {
            num(n)?.ok_or_else(|| {
                perr(
                    file,
                    ln,
                    format!("no column `{n}` (columns: {})", names.join(" ")),
                )
            })
        };
        let position = [need("x")?, need("y")?, need("z")?];
        let radius = need("r")?;
        if radius <= 0.0 {
            return Err(perr(file, ln, format!("r = {radius} must be positive")));
        }
        let int = |n: &str| -> Result<Option<i64>> {
            match col(n) {
                Some(k) => w[k]
                    .parse::<i64>()
                    .map(Some)
                    .map_err(|_| perr(file, ln, format!("{n} = {:?} is not an integer", w[k]))),
                None => Ok(None),
            }
        };
        let id = match int("id")? {
            Some(v) if v < 0 => {
                return Err(perr(file, ln, format!("id = {v} must not be negative")));
            }
            v => v.map(|v| v as u64),
        };
        let kind = int("matId")?;
        let velocity = match (num("vx")?, num("vy")?, num("vz")?) {
            (Some(a), Some(b), Some(c)) => Some([a, b, c]),
            _ => None,
        };
        particles.push(RawParticle {
            id,
            kind,
            radius,
            position,
            velocity,
            omega: None,
        });
    }
    Ok((
        RawFrame {
            time: None,
            step: None,
            kind: Kind::MaterialId,
            particles,
            line: 1,
        },
        format!("YADE export.textExt ({fmt})"),
    ))
}

/// Parse a generic table with `cols` naming the columns.
pub fn parse_table(text: &str, file: &str, cols: &ColumnMap) -> Result<RawFrame> {
    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
        .peekable();
    let Some(&(first_ln, first)) = rows.peek() else {
        return Err(perr(file, 1, "no rows (empty table?)".into()));
    };
    let comma = first.contains(',');
    let split = |l: &str| -> Vec<String> {
        if comma {
            l.split(',').map(|s| s.trim().to_string()).collect()
        } else {
            l.split_whitespace().map(str::to_string).collect()
        }
    };
    let by_name = cols
        .entries
        .iter()
        .any(|(_, c)| matches!(c, ColumnRef::Name(_)));
    let mut header: Option<Vec<String>> = None;
    if by_name {
        header = Some(split(first));
        rows.next();
    } else {
        let w = split(first);
        let numeric = cols.entries.iter().all(|(_, c)| match c {
            // a column the row lacks is an error of that row, not a header sign
            ColumnRef::Index(i) => w.get(*i).is_none_or(|s| s.parse::<f64>().is_ok()),
            ColumnRef::Name(_) => false,
        });
        if !numeric {
            header = Some(w);
            rows.next();
        }
    }
    // resolve every quantity to an index
    let mut idx: Vec<(String, usize)> = Vec::new();
    for (q, c) in &cols.entries {
        let i = match c {
            ColumnRef::Index(i) => *i,
            ColumnRef::Name(n) => {
                let h = header.as_ref().expect("named columns read a header");
                h.iter().position(|x| x == n).ok_or_else(|| {
                    perr(
                        file,
                        first_ln,
                        format!(
                            "--columns {q}={n}: the header has no column `{n}` (columns: {})",
                            h.join(", ")
                        ),
                    )
                })?
            }
        };
        idx.push((q.clone(), i));
    }
    let at = |q: &str| idx.iter().find(|(k, _)| k == q).map(|(_, i)| *i);
    let kind = if at("type").is_some() {
        Kind::AtomType
    } else {
        Kind::Species
    };
    let mut particles = Vec::new();
    for (ln, line) in rows {
        let w = split(line);
        let get = |q: &str| -> Result<Option<&str>> {
            match at(q) {
                Some(i) => w.get(i).map(|s| Some(s.as_str())).ok_or_else(|| {
                    perr(
                        file,
                        ln,
                        format!(
                            "{q}: the row has {} columns, no column {i} (0-based)",
                            w.len()
                        ),
                    )
                }),
                None => Ok(None),
            }
        };
        let num = |q: &str| -> Result<Option<f64>> {
            match get(q)? {
                Some(s) => finite(s)
                    .map(Some)
                    .map_err(|m| perr(file, ln, format!("{q}: {m}"))),
                None => Ok(None),
            }
        };
        let int = |q: &str| -> Result<Option<i64>> {
            match get(q)? {
                Some(s) => s
                    .parse::<i64>()
                    .map(Some)
                    .map_err(|_| perr(file, ln, format!("{q} = {s:?} is not an integer"))),
                None => Ok(None),
            }
        };
        let position = [
            num("x")?.unwrap_or_default(),
            num("y")?.unwrap_or_default(),
            num("z")?.unwrap_or_default(),
        ];
        let radius = match (num("r")?, num("d")?) {
            (Some(r), _) => r,
            (None, Some(d)) => 0.5 * d,
            (None, None) => unreachable_radius(file, ln)?,
        };
        if radius <= 0.0 {
            return Err(perr(file, ln, format!("radius {radius} must be positive")));
        }
        let id = match int("id")? {
            Some(v) if v < 0 => {
                return Err(perr(file, ln, format!("id = {v} must not be negative")));
            }
            v => v.map(|v| v as u64),
        };
        let kind_v = match int("type")? {
            Some(t) => Some(t),
            None => int("species")?,
        };
        let velocity = match (num("vx")?, num("vy")?, num("vz")?) {
            (Some(a), Some(b), Some(c)) => Some([a, b, c]),
            _ => None,
        };
        particles.push(RawParticle {
            id,
            kind: kind_v,
            radius,
            position,
            velocity,
            omega: None,
        });
    }
    Ok(RawFrame {
        time: None,
        step: None,
        kind,
        particles,
        line: first_ln,
    })
}

/// [`ColumnMap::parse`] guarantees r or d; a map built by hand without either is bad input.
fn unreachable_radius(file: &str, line: usize) -> Result<f64> {
    Err(perr(file, line, "--columns names neither r nor d".into()))
}
