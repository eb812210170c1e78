//! VTK particle files: points are the particle centres, point arrays carry the rest.
//!
//! - Legacy ASCII `.vtk` (versions 2–5.1; `POLYDATA` or `UNSTRUCTURED_GRID`), parsed here
//!   with line numbers: as LIGGGHTS 3.8's `dump custom/vtk file.vtk` writes it (points
//!   in single precision, a `FIELD FieldData` block of `id`, `type`, `v`, `radius`).
//!   Legacy `BINARY` files are not read (write ASCII, or `.vtu`).
//! - XML `.vtu`/`.vtp` (serial, one or more pieces; ascii, inline binary or appended
//!   data, raw or base64, zlib-compressed or not), parsed by `vtkio`: LIGGGHTS's
//!   `dump custom/vtk file.vtu`, YADE's `VTKRecorder` spheres (`radii`, `linVelVec`,
//!   `angVelVec`) and heapseg's own frames (`radius`, `species`, `id`, `velocity`,
//!   `omega`). vtkio reports no line numbers; its errors name the file and line 1.
//!
//! Arrays recognised (first match): radius `radius`, `radii` or `diameter` (halved); id
//! `id`; kind `species` (0-based) or `type` (LIGGGHTS atom type, 1-based); velocity
//! `velocity`, `v`, `vel`, `linVelVec`; angular velocity `omega`, `angVelVec`.

use super::{Kind, RawFrame, RawParticle};
use crate::error::{Error, Result};

fn perr(file: &str, line: usize, message: String) -> Error {
    Error::Parse {
        file: file.to_string(),
        line,
        message,
    }
}

/// A named point array: components per point and values (point-major).
struct Array {
    name: String,
    comps: usize,
    values: Vec<f64>,
    /// Line where it starts (legacy), 1 for XML.
    line: usize,
}

/// Parse a VTK file's text (legacy ASCII or XML); returns the snapshot and a description.
pub fn parse(text: &str, file: &str) -> Result<(RawFrame, String)> {
    if text.trim_start().starts_with('<') {
        parse_xml(text.as_bytes(), file)
    } else {
        parse_legacy(text, file)
    }
}

/// Parse XML VTK bytes (appended raw data need not be UTF-8).
pub fn parse_xml(bytes: &[u8], file: &str) -> Result<(RawFrame, String)> {
    use vtkio::model::{Attribute, DataSet, Piece};
    // vtkio panics on some malformed files (an appended-data offset past the end):
    // that is bad input like any other, not a crash.
    let parsed =
        crate::error::catch_quietly(|| vtkio::Vtk::parse_xml(std::io::BufReader::new(bytes)))
            .map_err(|why| perr(file, 1, format!("not a readable VTK XML file: {why}")))?;
    let vtk = parsed.map_err(|e| perr(file, 1, format!("not a readable VTK XML file: {e}")))?;
    let mut points: Vec<f64> = Vec::new();
    let mut arrays: Vec<Array> = Vec::new();
    let mut kind = "VTK XML";
    let mut add = |pts: &vtkio::model::IOBuffer, attrs: &[Attribute]| -> Result<()> {
        let p: Vec<f64> = pts
            .cast_into::<f64>()
            .ok_or_else(|| perr(file, 1, "points are not numbers".into()))?;
        let n_before = points.len() / 3;
        points.extend(p);
        for a in attrs {
            let Attribute::DataArray(da) = a else {
                continue;
            };
            let Some(v) = da.data.cast_into::<f64>() else {
                continue;
            };
            let comps = da.num_comp().max(1);
            match arrays.iter_mut().find(|x| x.name == da.name) {
                Some(x) => x.values.extend(v),
                None if n_before == 0 => arrays.push(Array {
                    name: da.name.clone(),
                    comps,
                    values: v,
                    line: 1,
                }),
                None => {}
            }
        }
        Ok(())
    };
    match &vtk.data {
        DataSet::UnstructuredGrid { pieces, .. } => {
            kind = "VTK XML unstructured grid (.vtu)";
            for p in pieces {
                let Piece::Inline(p) = p else {
                    return Err(perr(
                        file,
                        1,
                        "a parallel piece referring to another file; read the piece files".into(),
                    ));
                };
                add(&p.points, &p.data.point)?;
            }
        }
        DataSet::PolyData { pieces, .. } => {
            kind = "VTK XML polydata (.vtp)";
            for p in pieces {
                let Piece::Inline(p) = p else {
                    return Err(perr(
                        file,
                        1,
                        "a parallel piece referring to another file; read the piece files".into(),
                    ));
                };
                add(&p.points, &p.data.point)?;
            }
        }
        _ => {
            return Err(perr(
                file,
                1,
                format!(
                    "{kind}: holds no point set (an unstructured grid or polydata of particle centres)"
                ),
            ));
        }
    }
    Ok((assemble(file, points, arrays, 1)?, kind.to_string()))
}

/// Tokens of a legacy file with their 1-based line numbers.
struct Tokens<'a> {
    toks: Vec<(&'a str, usize)>,
    at: usize,
    file: &'a str,
    last_line: usize,
}

impl<'a> Tokens<'a> {
    fn next(&mut self, what: &str) -> Result<(&'a str, usize)> {
        let t = self.toks.get(self.at).copied().ok_or_else(|| {
            perr(
                self.file,
                self.last_line,
                format!("file ends early (truncated?): expected {what}"),
            )
        })?;
        self.at += 1;
        Ok(t)
    }
    fn peek(&self) -> Option<&'a str> {
        self.toks.get(self.at).map(|t| t.0)
    }
    fn count(&mut self, what: &str) -> Result<usize> {
        let (t, l) = self.next(what)?;
        t.parse()
            .map_err(|_| perr(self.file, l, format!("{what}: {t:?} is not a count")))
    }
    fn numbers(&mut self, n: usize, what: &str) -> Result<Vec<f64>> {
        let mut v = Vec::with_capacity(n.min(self.toks.len().saturating_sub(self.at)));
        for _ in 0..n {
            let (t, l) = self.next(what)?;
            let x: f64 = t
                .parse()
                .map_err(|_| perr(self.file, l, format!("{what}: {t:?} is not a number")))?;
            v.push(x);
        }
        Ok(v)
    }
    fn skip(&mut self, n: usize, what: &str) -> Result<()> {
        for _ in 0..n {
            self.next(what)?;
        }
        Ok(())
    }
}

/// Parse legacy ASCII VTK.
pub fn parse_legacy(text: &str, file: &str) -> Result<(RawFrame, String)> {
    let lines: Vec<&str> = text.lines().collect();
    let first = lines.first().map(|l| l.trim()).unwrap_or("");
    if !first.starts_with("# vtk DataFile") {
        return Err(perr(
            file,
            1,
            format!("expected `# vtk DataFile Version …`, found {first:?}"),
        ));
    }
    if lines.len() < 3 {
        // the first missing line (a truncated file must not be blamed on a line it lacks)
        return Err(perr(
            file,
            lines.len() + 1,
            format!(
                "the file ends after line {}: a legacy VTK header has a title on line 2 and ASCII or BINARY on line 3",
                lines.len()
            ),
        ));
    }
    let enc = lines[2].trim();
    match enc {
        "ASCII" => {}
        "BINARY" => {
            return Err(perr(
                file,
                3,
                "legacy BINARY VTK is not read; write ASCII (LIGGGHTS dump custom/vtk writes ASCII) or a .vtu".into(),
            ));
        }
        other => {
            return Err(perr(
                file,
                3,
                format!("expected ASCII or BINARY, found {other:?}"),
            ));
        }
    }
    let mut toks = Vec::new();
    for (i, l) in lines.iter().enumerate().skip(3) {
        for t in l.split_whitespace() {
            toks.push((t, i + 1));
        }
    }
    let mut tk = Tokens {
        last_line: lines.len().max(1),
        toks,
        at: 0,
        file,
    };
    let (kw, l) = tk.next("DATASET")?;
    if kw != "DATASET" {
        return Err(perr(
            file,
            l,
            format!("expected `DATASET <type>`, found {kw:?}"),
        ));
    }
    let (ds, l) = tk.next("the dataset type")?;
    if ds != "POLYDATA" && ds != "UNSTRUCTURED_GRID" {
        return Err(perr(
            file,
            l,
            format!(
                "DATASET {ds}: heapseg reads particle centres from POLYDATA or UNSTRUCTURED_GRID"
            ),
        ));
    }
    let mut points: Option<Vec<f64>> = None;
    let mut arrays: Vec<Array> = Vec::new();
    let mut npoint_data: Option<usize> = None;
    let mut in_cell_data = false;
    while let Some(kw) = tk.peek() {
        let (kw, l) = tk.next(kw)?;
        match kw {
            "POINTS" => {
                let n = tk.count("POINTS count")?;
                tk.next("POINTS data type")?;
                points = Some(tk.numbers(n.saturating_mul(3), "point coordinates")?);
            }
            "VERTICES" | "LINES" | "POLYGONS" | "TRIANGLE_STRIPS" | "CELLS" => {
                let a = tk.count(&format!("{kw} size"))?;
                let b = tk.count(&format!("{kw} size"))?;
                if tk.peek() == Some("OFFSETS") {
                    tk.next("OFFSETS")?;
                    tk.next("OFFSETS type")?;
                    tk.skip(a, "offsets")?;
                    let (c, cl) = tk.next("CONNECTIVITY")?;
                    if c != "CONNECTIVITY" {
                        return Err(perr(
                            file,
                            cl,
                            format!("expected CONNECTIVITY, found {c:?}"),
                        ));
                    }
                    tk.next("CONNECTIVITY type")?;
                    tk.skip(b, "connectivity")?;
                } else {
                    tk.skip(b, &format!("{kw} numbers"))?;
                }
            }
            "CELL_TYPES" => {
                let n = tk.count("CELL_TYPES count")?;
                tk.skip(n, "cell types")?;
            }
            "POINT_DATA" => {
                npoint_data = Some(tk.count("POINT_DATA count")?);
                in_cell_data = false;
            }
            "CELL_DATA" => {
                let n = tk.count("CELL_DATA count")?;
                in_cell_data = true;
                npoint_data = Some(n);
            }
            "SCALARS" | "VECTORS" | "NORMALS" | "FIELD" | "TENSORS" | "COLOR_SCALARS" => {
                let Some(n) = npoint_data else {
                    return Err(perr(file, l, format!("{kw} before POINT_DATA")));
                };
                let mut read =
                    |name: String, comps: usize, tk: &mut Tokens, line: usize| -> Result<()> {
                        let values =
                            tk.numbers(comps.saturating_mul(n), &format!("values of `{name}`"))?;
                        if !in_cell_data {
                            arrays.push(Array {
                                name,
                                comps,
                                values,
                                line,
                            });
                        }
                        Ok(())
                    };
                match kw {
                    "SCALARS" => {
                        let (name, _) = tk.next("SCALARS name")?;
                        tk.next("SCALARS type")?;
                        let mut comps = 1;
                        if let Some(c) = tk.peek().and_then(|t| t.parse::<usize>().ok()) {
                            tk.next("")?;
                            comps = c;
                        }
                        if tk.peek() == Some("LOOKUP_TABLE") {
                            tk.next("")?;
                            tk.next("LOOKUP_TABLE name")?;
                        }
                        read(name.to_string(), comps, &mut tk, l)?;
                    }
                    "VECTORS" | "NORMALS" | "TENSORS" => {
                        let (name, _) = tk.next(&format!("{kw} name"))?;
                        tk.next(&format!("{kw} type"))?;
                        read(
                            name.to_string(),
                            if kw == "TENSORS" { 9 } else { 3 },
                            &mut tk,
                            l,
                        )?;
                    }
                    "COLOR_SCALARS" => {
                        let (name, _) = tk.next("COLOR_SCALARS name")?;
                        let c = tk.count("COLOR_SCALARS components")?;
                        read(name.to_string(), c, &mut tk, l)?;
                    }
                    _ => {
                        tk.next("FIELD name")?;
                        let k = tk.count("FIELD array count")?;
                        for _ in 0..k {
                            let (name, al) = tk.next("field array name")?;
                            let comps = tk.count(&format!("components of `{name}`"))?;
                            let tuples = tk.count(&format!("tuples of `{name}`"))?;
                            tk.next(&format!("type of `{name}`"))?;
                            if tuples != n {
                                return Err(perr(
                                    file,
                                    al,
                                    format!(
                                        "field array `{name}` has {tuples} tuples, POINT_DATA says {n}"
                                    ),
                                ));
                            }
                            read(name.to_string(), comps, &mut tk, al)?;
                        }
                    }
                }
            }
            "LOOKUP_TABLE" => {
                tk.next("LOOKUP_TABLE name")?;
                let n = tk.count("LOOKUP_TABLE size")?;
                tk.skip(n.saturating_mul(4), "lookup table")?;
            }
            "METADATA" => {
                // an INFORMATION block follows until a blank line; it holds no particle data
                let start = l;
                let end = lines[start..]
                    .iter()
                    .position(|x| x.trim().is_empty())
                    .map(|k| start + k + 1)
                    .unwrap_or(lines.len());
                while tk.toks.get(tk.at).is_some_and(|t| t.1 <= end) {
                    tk.at += 1;
                }
            }
            other => {
                return Err(perr(
                    file,
                    l,
                    format!(
                        "unexpected {other:?} (a section keyword such as POINTS or POINT_DATA)"
                    ),
                ));
            }
        }
    }
    let points =
        points.ok_or_else(|| perr(file, lines.len().max(1), "no POINTS section".into()))?;
    let np = points.len() / 3;
    if let Some(n) = npoint_data
        && n != np
        && !arrays.is_empty()
    {
        return Err(perr(file, 1, format!("POINT_DATA {n} but {np} points")));
    }
    Ok((
        assemble(file, points, arrays, 1)?,
        format!("VTK legacy ASCII ({ds})"),
    ))
}

/// Particles from points and named arrays.
fn assemble(file: &str, points: Vec<f64>, arrays: Vec<Array>, line: usize) -> Result<RawFrame> {
    let n = points.len() / 3;
    let find = |names: &[&str], comps: usize| -> Result<Option<&Array>> {
        for name in names {
            if let Some(a) = arrays.iter().find(|a| a.name == *name) {
                if a.comps != comps || a.values.len() != comps * n {
                    return Err(perr(
                        file,
                        a.line,
                        format!(
                            "array `{}`: {} components × {} values for {n} points; expected {comps} per point",
                            a.name,
                            a.comps,
                            a.values.len() / a.comps.max(1)
                        ),
                    ));
                }
                return Ok(Some(a));
            }
        }
        Ok(None)
    };
    let (radius, halve) = match (find(&["radius", "radii"], 1)?, find(&["diameter"], 1)?) {
        (Some(r), _) => (r, false),
        (None, Some(d)) => (d, true),
        (None, None) => {
            let names: Vec<&str> = arrays.iter().map(|a| a.name.as_str()).collect();
            return Err(perr(
                file,
                line,
                format!(
                    "no radius array (`radius`, `radii` or `diameter`) among the point arrays [{}]",
                    names.join(", ")
                ),
            ));
        }
    };
    let id = find(&["id"], 1)?;
    let (kind_arr, kind) = match (find(&["species"], 1)?, find(&["type"], 1)?) {
        (Some(s), _) => (Some(s), Kind::Species),
        (None, Some(t)) => (Some(t), Kind::AtomType),
        _ => (None, Kind::Species),
    };
    let vel = find(&["velocity", "v", "vel", "linVelVec"], 3)?;
    let omega = find(&["omega", "angVelVec"], 3)?;
    let mut particles = Vec::with_capacity(n);
    for i in 0..n {
        let pos = [points[3 * i], points[3 * i + 1], points[3 * i + 2]];
        let mut r = radius.values[i];
        if halve {
            r *= 0.5;
        }
        let bad =
            |what: &str, v: f64| perr(file, line, format!("point {i}: {what} = {v} is not valid"));
        if !(r.is_finite() && r > 0.0) {
            return Err(bad("radius", r));
        }
        for v in pos {
            if !v.is_finite() {
                return Err(bad("a coordinate", v));
            }
        }
        let int = |a: Option<&Array>, what: &str| -> Result<Option<f64>> {
            match a {
                Some(a) => {
                    let v = a.values[i];
                    if v.is_finite() && v.fract() == 0.0 {
                        Ok(Some(v))
                    } else {
                        Err(bad(what, v))
                    }
                }
                None => Ok(None),
            }
        };
        let idv = int(id, "id")?;
        if idv.is_some_and(|v| v < 0.0) {
            return Err(bad("id", idv.unwrap_or_default()));
        }
        let k = int(kind_arr, "species/type")?;
        let vec3 = |a: Option<&Array>, what: &str| -> Result<Option<[f64; 3]>> {
            match a {
                Some(a) => {
                    let v = [a.values[3 * i], a.values[3 * i + 1], a.values[3 * i + 2]];
                    match v.iter().find(|x| !x.is_finite()) {
                        Some(x) => Err(bad(what, *x)),
                        None => Ok(Some(v)),
                    }
                }
                None => Ok(None),
            }
        };
        particles.push(RawParticle {
            id: idv.map(|v| v as u64),
            kind: k.map(|v| v as i64),
            radius: r,
            position: pos,
            velocity: vec3(vel, "velocity")?,
            omega: vec3(omega, "angular velocity")?,
        });
    }
    Ok(RawFrame {
        time: None,
        step: None,
        kind,
        particles,
        line,
    })
}
