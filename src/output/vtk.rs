//! VTK output for ParaView: particles as an XML unstructured grid (`.vtu`, one vertex
//! cell per particle, point arrays `radius`, `species`, `id`, `velocity` and, when known,
//! `omega`), a `.pvd` series index (written by hand, as vtkio has none), and the walls as
//! XML polydata (`.vtp`) so ParaView shows the vessel.
//!
//! vtkio is pinned to `=0.7.0-rc2`: 0.6's compressed XML cannot be read by VTK (see
//! DESIGN.md). Data are ZLib-compressed binary; coordinates are Float64. A frame without
//! particles (the first frame of a pour, at t = 0) is written by hand as an ascii piece
//! with `NumberOfPoints="0" NumberOfCells="0"` and the same (empty) arrays: vtkio leaves
//! those attributes out of an empty piece, which VTK and ParaView refuse ("Piece 0 is
//! missing its NumberOfPoints attribute").

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::math::Triangle;
use std::path::Path;
use vtkio::model::*;
use vtkio::xml::Compressor;

fn vtk_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Run(format!("{}: cannot write VTK: {e}", path.display()))
}

fn write_vtk(path: &Path, data: DataSet, title: &str) -> Result<()> {
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        title: title.to_string(),
        byte_order: ByteOrder::LittleEndian,
        data,
        file_path: None,
    };
    let file = vtk
        .try_into_xml_format(Compressor::ZLib, 5)
        .map_err(|e| vtk_err(path, e))?;
    let mut bytes = Vec::new();
    file.write(&mut bytes).map_err(|e| vtk_err(path, e))?;
    super::write_atomic(path, &bytes)
}

/// The `.vtu` of a frame without particles: a valid piece of 0 points and 0 cells with
/// the arrays of a non-empty frame (`omega` is absent, as for frames without ω).
fn empty_frame_vtu(frame: &Frame) -> String {
    let arr = |ty: &str, name: &str, comps: usize| {
        let c = if comps > 1 {
            format!(" NumberOfComponents=\"{comps}\"")
        } else {
            String::new()
        };
        format!(
            "        <DataArray type=\"{ty}\" Name=\"{name}\"{c} format=\"ascii\">\n        </DataArray>\n"
        )
    };
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
    );
    s.push_str(&format!(
        "  <!-- heapseg frame t={:?}: no particles -->\n  <UnstructuredGrid>\n    <Piece NumberOfPoints=\"0\" NumberOfCells=\"0\">\n      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n",
        frame.time
    ));
    s.push_str(&arr("Float64", "radius", 1));
    s.push_str(&arr("Int32", "species", 1));
    s.push_str(&arr("Int64", "id", 1));
    s.push_str(&arr("Float64", "velocity", 3));
    s.push_str("      </PointData>\n      <Points>\n");
    s.push_str(&arr("Float64", "Points", 3));
    s.push_str("      </Points>\n      <Cells>\n");
    s.push_str(&arr("Int64", "connectivity", 1));
    s.push_str(&arr("Int64", "offsets", 1));
    s.push_str(&arr("UInt8", "types", 1));
    s.push_str("      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
    s
}

/// Write one frame as `.vtu` (an empty frame too: see the module docs).
pub fn write_frame_vtu(path: impl AsRef<Path>, frame: &Frame) -> Result<()> {
    let path = path.as_ref();
    let n = frame.particles.len();
    if n == 0 {
        return super::write_atomic(path, empty_frame_vtu(frame).as_bytes());
    }
    let mut points = Vec::with_capacity(3 * n);
    let mut vel = Vec::with_capacity(3 * n);
    let mut radius = Vec::with_capacity(n);
    let mut species = Vec::with_capacity(n);
    let mut ids = Vec::with_capacity(n);
    let with_omega = frame.particles.iter().any(|p| p.omega.is_some());
    let mut omega = Vec::with_capacity(if with_omega { 3 * n } else { 0 });
    for p in &frame.particles {
        points.extend_from_slice(&p.position);
        vel.extend_from_slice(&p.velocity);
        radius.push(p.radius);
        species.push(p.species as i32);
        ids.push(p.id as i64);
        if with_omega {
            omega.extend_from_slice(&p.omega.unwrap_or([0.0; 3]));
        }
    }
    let mut point_data = vec![
        Attribute::DataArray(DataArray::scalars("radius", 1).with_data(radius)),
        Attribute::DataArray(DataArray::scalars("species", 1).with_data(species)),
        Attribute::DataArray(DataArray::scalars("id", 1).with_data(ids)),
        Attribute::DataArray(DataArray::vectors("velocity").with_data(vel)),
    ];
    if with_omega {
        point_data.push(Attribute::DataArray(
            DataArray::vectors("omega").with_data(omega),
        ));
    }
    let piece = UnstructuredGridPiece {
        points: IOBuffer::F64(points),
        cells: Cells {
            cell_verts: VertexNumbers::XML {
                connectivity: (0..n as u64).collect(),
                offsets: (1..=n as u64).collect(),
            },
            types: vec![CellType::Vertex; n],
        },
        data: Attributes {
            point: point_data,
            cell: Vec::new(),
        },
    };
    write_vtk(
        path,
        DataSet::inline(piece),
        &format!("heapseg frame t={}", frame.time),
    )
}

/// Write a ParaView `.pvd` collection listing `(time, file name relative to the pvd)`.
pub fn write_pvd(path: impl AsRef<Path>, entries: &[(f64, String)]) -> Result<()> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, file) in entries {
        let file = file
            .replace('&', "&amp;")
            .replace('"', "&quot;")
            .replace('<', "&lt;");
        s.push_str(&format!(
            "    <DataSet timestep=\"{t:?}\" group=\"\" part=\"0\" file=\"{file}\"/>\n"
        ));
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    super::write_atomic(path, s.as_bytes())
}

/// The `(time, file)` entries of a `.pvd` written by [`write_pvd`] (an empty list when
/// the file does not exist).
pub fn read_pvd(path: impl AsRef<Path>) -> Result<Vec<(f64, String)>> {
    let path = path.as_ref();
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = crate::error::read_text(path)?;
    let attr = |line: &str, key: &str| -> Option<String> {
        let start = line.find(&format!("{key}=\""))? + key.len() + 2;
        let end = line[start..].find('"')? + start;
        Some(
            line[start..end]
                .replace("&lt;", "<")
                .replace("&quot;", "\"")
                .replace("&amp;", "&"),
        )
    };
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if !line.trim_start().starts_with("<DataSet") {
            continue;
        }
        let bad = |m: &str| Error::Parse {
            file: path.display().to_string(),
            line: i + 1,
            message: m.to_string(),
        };
        let t: f64 = attr(line, "timestep")
            .and_then(|t| t.parse().ok())
            .ok_or_else(|| bad("DataSet without a numeric timestep"))?;
        let f = attr(line, "file").ok_or_else(|| bad("DataSet without a file"))?;
        out.push((t, f));
    }
    Ok(out)
}

/// Write wall meshes (one triangle list per wall, e.g. from
/// [`crate::model::mesh::wall_meshes_at`]) as one `.vtp` with a cell array `wall` (the
/// wall's index in the list).
pub fn write_walls_vtp(path: impl AsRef<Path>, title: &str, walls: &[Vec<Triangle>]) -> Result<()> {
    let path = path.as_ref();
    let mut points = Vec::new();
    let mut conn = Vec::new();
    let mut offsets = Vec::new();
    let mut wall_id = Vec::new();
    for (i, tris) in walls.iter().enumerate() {
        for t in tris {
            let base = (points.len() / 3) as u64;
            for p in t {
                points.extend_from_slice(p);
            }
            conn.extend([base, base + 1, base + 2]);
            offsets.push(conn.len() as u64);
            wall_id.push(i as i32);
        }
    }
    let piece = PolyDataPiece {
        points: IOBuffer::F64(points),
        polys: Some(VertexNumbers::XML {
            connectivity: conn,
            offsets,
        }),
        data: Attributes {
            point: Vec::new(),
            cell: vec![Attribute::DataArray(
                DataArray::scalars("wall", 1).with_data(wall_id),
            )],
        },
        ..Default::default()
    };
    write_vtk(path, DataSet::inline(piece), title)
}
