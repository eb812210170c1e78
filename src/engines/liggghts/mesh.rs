//! LIGGGHTS side of the wall meshes: ASCII STL for `fix mesh/surface file ...`. The
//! triangles themselves come from the shared [`crate::model::mesh`].

pub use crate::model::mesh::Triangle;
use crate::model::mesh::{cross, sub, unit};
use std::fmt::Write as _;

pub use crate::engines::external::fmt_f64;

/// ASCII STL text of `tris` as solid `name`; facet normals follow the vertex order.
pub fn stl_ascii(name: &str, tris: &[Triangle]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "solid {name}");
    for t in tris {
        let nrm = unit(cross(sub(t[1], t[0]), sub(t[2], t[0])));
        let _ = writeln!(
            s,
            "  facet normal {} {} {}",
            fmt_f64(nrm[0]),
            fmt_f64(nrm[1]),
            fmt_f64(nrm[2])
        );
        let _ = writeln!(s, "    outer loop");
        for p in t {
            let _ = writeln!(
                s,
                "      vertex {} {} {}",
                fmt_f64(p[0]),
                fmt_f64(p[1]),
                fmt_f64(p[2])
            );
        }
        let _ = writeln!(s, "    endloop");
        let _ = writeln!(s, "  endfacet");
    }
    let _ = writeln!(s, "endsolid {name}");
    s
}
