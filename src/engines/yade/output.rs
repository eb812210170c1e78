//! Parser of the frames the generated YADE script writes, and of its progress lines.
//!
//! A frame file (written by the script's `heapseg_write`, `%.17g` for every float):
//!
//! ```text
//! # heapseg yade frame v1
//! # time=<t> step=<n> particles=<N>
//! id species radius x y z vx vy vz wx wy wz
//! <N rows of 12 whitespace-separated fields>
//! ```
//!
//! Anything else — a missing header, a wrong column count, a number that does not parse,
//! a species out of range, a duplicate id, fewer or more rows than announced — is an
//! [`Error::Parse`] naming the file and the line.

use crate::error::{Error, Result};
use crate::frame::{Frame, Particle};
use std::path::Path;

/// First line of every frame file.
pub const MAGIC: &str = "# heapseg yade frame v1";
/// Column header line.
pub const COLUMNS: &str = "id species radius x y z vx vy vz wx wy wz";

/// A parsed frame file: the frame and the step it was written at.
#[derive(Debug, Clone, PartialEq)]
pub struct YadeFrame {
    pub step: u64,
    pub frame: Frame,
}

/// Read a frame file written by the script.
pub fn read_frame(path: impl AsRef<Path>) -> Result<Frame> {
    Ok(read_yade_frame(path, None)?.frame)
}

/// Read a frame file; `n_species` (when given) bounds the species column.
pub fn read_yade_frame(path: impl AsRef<Path>, n_species: Option<usize>) -> Result<YadeFrame> {
    let path = path.as_ref();
    let text = crate::error::read_text(path)?;
    parse_frame(&text, &path.display().to_string(), n_species)
}

fn perr(file: &str, line: usize, message: impl Into<String>) -> Error {
    Error::Parse {
        file: file.to_string(),
        line,
        message: message.into(),
    }
}

/// Parse frame text; `file` names it in errors.
pub fn parse_frame(text: &str, file: &str, n_species: Option<usize>) -> Result<YadeFrame> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    let (_, first) = lines
        .next()
        .ok_or_else(|| perr(file, 1, "empty file (expected a heapseg YADE frame)"))?;
    if first.trim_end() != MAGIC {
        return Err(perr(
            file,
            1,
            format!("expected `{MAGIC}`, found `{}`", first.trim_end()),
        ));
    }
    let (ln, meta) = lines
        .next()
        .ok_or_else(|| perr(file, 2, "missing the `# time=… step=… particles=…` line"))?;
    let meta = meta
        .trim()
        .strip_prefix('#')
        .ok_or_else(|| perr(file, ln, "expected `# time=… step=… particles=…`"))?;
    let (mut time, mut step, mut count) = (None, None, None);
    for kv in meta.split_whitespace() {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| perr(file, ln, format!("`{kv}`: expected key=value")))?;
        match k {
            "time" => {
                time = Some(
                    v.parse::<f64>()
                        .map_err(|_| perr(file, ln, format!("time = `{v}` is not a number")))?,
                )
            }
            "step" => {
                step = Some(v.parse::<u64>().map_err(|_| {
                    perr(
                        file,
                        ln,
                        format!("step = `{v}` is not a non-negative integer"),
                    )
                })?)
            }
            "particles" => {
                count = Some(v.parse::<usize>().map_err(|_| {
                    perr(
                        file,
                        ln,
                        format!("particles = `{v}` is not a non-negative integer"),
                    )
                })?)
            }
            other => return Err(perr(file, ln, format!("unknown key `{other}`"))),
        }
    }
    let time = time.ok_or_else(|| perr(file, ln, "missing time="))?;
    if !time.is_finite() {
        return Err(perr(file, ln, format!("time = {time} is not finite")));
    }
    let step = step.ok_or_else(|| perr(file, ln, "missing step="))?;
    let count = count.ok_or_else(|| perr(file, ln, "missing particles="))?;
    let (ln, header) = lines
        .next()
        .ok_or_else(|| perr(file, 3, format!("missing the column header `{COLUMNS}`")))?;
    let cols: Vec<&str> = header.split_whitespace().collect();
    let want: Vec<&str> = COLUMNS.split_whitespace().collect();
    if cols != want {
        return Err(perr(
            file,
            ln,
            format!("expected columns `{COLUMNS}`, found `{}`", header.trim()),
        ));
    }
    let mut frame = Frame::new(time);
    frame.particles.reserve(count.min(text.lines().count()));
    let mut seen = std::collections::HashSet::new();
    let mut last_line = ln;
    for (ln, line) in lines {
        last_line = ln;
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != want.len() {
            return Err(perr(
                file,
                ln,
                format!("expected {} fields, found {}", want.len(), f.len()),
            ));
        }
        let id: u64 = f[0].parse().map_err(|_| {
            perr(
                file,
                ln,
                format!("id `{}` is not a non-negative integer", f[0]),
            )
        })?;
        let species: u32 = f[1].parse().map_err(|_| {
            perr(
                file,
                ln,
                format!("species `{}` is not a non-negative integer", f[1]),
            )
        })?;
        if let Some(n) = n_species
            && species as usize >= n
        {
            return Err(perr(
                file,
                ln,
                format!("species {species} out of range (the scene has {n})"),
            ));
        }
        let mut v = [0.0f64; 10];
        for (k, slot) in v.iter_mut().enumerate() {
            let s = f[k + 2];
            let x: f64 = s
                .parse()
                .map_err(|_| perr(file, ln, format!("{} = `{s}` is not a number", want[k + 2])))?;
            if !x.is_finite() {
                return Err(perr(
                    file,
                    ln,
                    format!("{} = {s} is not finite", want[k + 2]),
                ));
            }
            *slot = x;
        }
        if v[0] <= 0.0 {
            return Err(perr(file, ln, format!("radius {} must be positive", v[0])));
        }
        if !seen.insert(id) {
            return Err(perr(file, ln, format!("duplicate particle id {id}")));
        }
        frame.particles.push(Particle {
            id,
            species,
            radius: v[0],
            position: [v[1], v[2], v[3]],
            velocity: [v[4], v[5], v[6]],
            omega: Some([v[7], v[8], v[9]]),
        });
    }
    if frame.len() != count {
        return Err(perr(
            file,
            last_line,
            format!(
                "the header announces {count} particles, the file holds {} (truncated?)",
                frame.len()
            ),
        ));
    }
    frame.sort_by_id();
    Ok(YadeFrame { step, frame })
}

/// One progress line of the script: `heapseg: step=N time=T particles=P ke=E`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    pub step: u64,
    pub time: f64,
    pub particles: u64,
    pub ke: f64,
}

/// Parse a progress line; `None` for any other line.
pub fn parse_progress(line: &str) -> Option<Progress> {
    let rest = line.trim().strip_prefix("heapseg: ")?;
    let mut p = Progress {
        step: 0,
        time: 0.0,
        particles: 0,
        ke: 0.0,
    };
    let mut n = 0;
    for kv in rest.split_whitespace() {
        let (k, v) = kv.split_once('=')?;
        match k {
            "step" => p.step = v.parse().ok()?,
            "time" => p.time = v.parse().ok()?,
            "particles" => p.particles = v.parse().ok()?,
            "ke" => p.ke = v.parse().ok()?,
            _ => return None,
        }
        n += 1;
    }
    (n == 4).then_some(p)
}

/// The YADE version the script printed (`heapseg: yade-version= 2023.02a`).
pub fn parse_version(output: &str) -> Option<String> {
    output.lines().find_map(|l| {
        let v = l.trim().strip_prefix(super::script::VERSION_MARKER)?.trim();
        (!v.is_empty()).then(|| v.to_string())
    })
}
