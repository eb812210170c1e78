//! VTK output for ParaView: particles as an XML unstructured grid (`.vtu`, one vertex
//! cell per particle, point arrays `radius`, `species`, `id`, `velocity` and, when known,
//! `omega`), a `.pvd` series index (written by hand, as vtkio has none), and the walls as
//! XML polydata (`.vtp`) so ParaView shows the vessel.
//!
//! vtkio is pinned to `=0.7.0-rc2`: 0.6's compressed XML cannot be read by VTK (see
//! DESIGN.md). Data are ZLib-compressed binary; coordinates are Float64.

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::scene::{Scene, Wall};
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

/// Triangulated surface of one wall, clipped to the domain (infinite planes become the
/// part of the plane inside the domain box).
pub fn wall_surface(
    scene: &Scene,
    wall: &Wall,
    offset: [f64; 3],
) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let add = |a: [f64; 3], b: [f64; 3]| [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
    let scale = |a: [f64; 3], s: f64| [a[0] * s, a[1] * s, a[2] * s];
    let mut pts = Vec::new();
    let mut tris = Vec::new();
    match wall {
        Wall::Plane { point, normal, .. } => {
            let poly = clip_plane_to_box(*point, *normal, scene.domain.min, scene.domain.max);
            if poly.len() >= 3 {
                for p in &poly {
                    pts.push(add(*p, offset));
                }
                for k in 1..poly.len() as u32 - 1 {
                    tris.push([0, k, k + 1]);
                }
            }
        }
        Wall::Rectangle {
            corner,
            edge_a,
            edge_b,
            ..
        } => {
            let c = add(*corner, offset);
            pts.extend([
                c,
                add(c, *edge_a),
                add(add(c, *edge_a), *edge_b),
                add(c, *edge_b),
            ]);
            tris.extend([[0, 1, 2], [0, 2, 3]]);
        }
        Wall::Cylinder {
            base, axis, radius, ..
        } => {
            let (u, v) = perpendiculars(*axis);
            ring_surface(
                &mut pts,
                &mut tris,
                add(*base, offset),
                *axis,
                u,
                v,
                *radius,
                *radius,
            );
        }
        Wall::Cone {
            base,
            axis,
            radius_base,
            radius_top,
            ..
        } => {
            let (u, v) = perpendiculars(*axis);
            ring_surface(
                &mut pts,
                &mut tris,
                add(*base, offset),
                *axis,
                u,
                v,
                *radius_base,
                *radius_top,
            );
        }
    }
    let _ = scale;
    (pts, tris)
}

#[allow(clippy::too_many_arguments)]
fn ring_surface(
    pts: &mut Vec<[f64; 3]>,
    tris: &mut Vec<[u32; 3]>,
    base: [f64; 3],
    axis: [f64; 3],
    u: [f64; 3],
    v: [f64; 3],
    r0: f64,
    r1: f64,
) {
    const SEG: u32 = 64;
    for k in 0..SEG {
        let a = 2.0 * std::f64::consts::PI * k as f64 / SEG as f64;
        let (s, c) = a.sin_cos();
        let dir = [
            c * u[0] + s * v[0],
            c * u[1] + s * v[1],
            c * u[2] + s * v[2],
        ];
        pts.push([
            base[0] + r0 * dir[0],
            base[1] + r0 * dir[1],
            base[2] + r0 * dir[2],
        ]);
        pts.push([
            base[0] + axis[0] + r1 * dir[0],
            base[1] + axis[1] + r1 * dir[1],
            base[2] + axis[2] + r1 * dir[2],
        ]);
    }
    for k in 0..SEG {
        let a = 2 * k;
        let b = 2 * ((k + 1) % SEG);
        tris.push([a, b, a + 1]);
        tris.push([b, b + 1, a + 1]);
    }
}

/// Two unit vectors perpendicular to `axis` and to each other.
pub fn perpendiculars(axis: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let a = [axis[0] / n, axis[1] / n, axis[2] / n];
    let helper = if a[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let cross = |p: [f64; 3], q: [f64; 3]| {
        [
            p[1] * q[2] - p[2] * q[1],
            p[2] * q[0] - p[0] * q[2],
            p[0] * q[1] - p[1] * q[0],
        ]
    };
    let u = cross(a, helper);
    let un = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
    let u = [u[0] / un, u[1] / un, u[2] / un];
    let v = cross(a, u);
    (u, v)
}

/// The polygon where the plane (point, normal) cuts the box, ordered around the normal.
fn clip_plane_to_box(
    point: [f64; 3],
    normal: [f64; 3],
    lo: [f64; 3],
    hi: [f64; 3],
) -> Vec<[f64; 3]> {
    let corners: Vec<[f64; 3]> = (0..8)
        .map(|i| {
            [
                if i & 1 == 0 { lo[0] } else { hi[0] },
                if i & 2 == 0 { lo[1] } else { hi[1] },
                if i & 4 == 0 { lo[2] } else { hi[2] },
            ]
        })
        .collect();
    let dist = |p: [f64; 3]| {
        (p[0] - point[0]) * normal[0]
            + (p[1] - point[1]) * normal[1]
            + (p[2] - point[2]) * normal[2]
    };
    let mut out: Vec<[f64; 3]> = Vec::new();
    for i in 0..8usize {
        for bit in [1usize, 2, 4] {
            let j = i | bit;
            if j == i {
                continue;
            }
            let (a, b) = (corners[i], corners[j]);
            let (da, db) = (dist(a), dist(b));
            if (da <= 0.0 && db >= 0.0) || (da >= 0.0 && db <= 0.0) {
                let t = if (da - db).abs() < 1e-300 {
                    0.0
                } else {
                    da / (da - db)
                };
                let p = [
                    a[0] + t * (b[0] - a[0]),
                    a[1] + t * (b[1] - a[1]),
                    a[2] + t * (b[2] - a[2]),
                ];
                if !out
                    .iter()
                    .any(|q| (0..3).all(|k| (q[k] - p[k]).abs() < 1e-12))
                {
                    out.push(p);
                }
            }
        }
    }
    if out.len() < 3 {
        return out;
    }
    let c = out
        .iter()
        .fold([0.0; 3], |s, p| [s[0] + p[0], s[1] + p[1], s[2] + p[2]]);
    let c = [
        c[0] / out.len() as f64,
        c[1] / out.len() as f64,
        c[2] / out.len() as f64,
    ];
    let (u, v) = perpendiculars(normal);
    out.sort_by(|p, q| {
        let ang = |x: &[f64; 3]| {
            let d = [x[0] - c[0], x[1] - c[1], x[2] - c[2]];
            (d[0] * v[0] + d[1] * v[1] + d[2] * v[2]).atan2(d[0] * u[0] + d[1] * u[1] + d[2] * u[2])
        };
        ang(p).total_cmp(&ang(q))
    });
    out
}

/// Write all walls of `scene`, displaced by `time` × their velocity, as one `.vtp`
/// with a cell array `wall` (the wall's index in the scene).
pub fn write_walls_vtp(path: impl AsRef<Path>, scene: &Scene, time: f64) -> Result<()> {
    let path = path.as_ref();
    let mut points = Vec::new();
    let mut conn = Vec::new();
    let mut offsets = Vec::new();
    let mut wall_id = Vec::new();
    for (i, w) in scene.walls.iter().enumerate() {
        let v = w.velocity();
        let (pts, tris) = wall_surface(scene, w, [v[0] * time, v[1] * time, v[2] * time]);
        let base = (points.len() / 3) as u64;
        for p in pts {
            points.extend_from_slice(&p);
        }
        for t in tris {
            conn.extend(t.iter().map(|&k| base + k as u64));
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
    write_vtk(
        path,
        DataSet::inline(piece),
        &format!("{} walls", scene.name),
    )
}
