//! VTK output for ParaView: particles as an XML unstructured grid (`.vtu`, one vertex
//! cell per particle, point arrays `radius`, `species`, `id`, `velocity` and, when known,
//! `omega`), a `.pvd` series index (written by hand, as vtkio has none), and the walls as
//! XML polydata (`.vtp`) so ParaView shows the vessel.
//!
//! vtkio is pinned to `=0.7.0-rc2`: 0.6's compressed XML cannot be read by VTK (see
//! DESIGN.md). Data are ZLib-compressed binary; coordinates are Float64.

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

/// Write one frame as `.vtu`.
pub fn write_frame_vtu(path: impl AsRef<Path>, frame: &Frame) -> Result<()> {
    let path = path.as_ref();
    let n = frame.particles.len();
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
