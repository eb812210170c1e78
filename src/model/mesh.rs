//! Wall meshes: every wall of a scene as triangles, tessellated once for every consumer —
//! the LIGGGHTS deck (STL for the walls it has no primitive for), the YADE script
//! (facets) and the VTK output (`walls.vtp`) — so what a user sees in ParaView is the
//! surface the external codes collide with. (The native engine uses the exact
//! geometry, [`crate::dem::walls`].)
//!
//! Curved walls are faceted. The vertices of a facet ring do not sit on the exact circle
//! but on the radius `r · 2 / (1 + cos(π/n))`, so the facet midlines lie inside the exact
//! surface and the vertices outside by the same amount (the sagitta error is split
//! evenly, ±r(1 − cos(π/n))/(1 + cos(π/n))). The segment count is chosen so that this
//! error is at most a tolerance: [`MESH_TOLERANCE`] (1 %) of the smallest particle radius.
//! Infinite planes are cut to the domain box.

use crate::scene::{Scene, Wall};
use std::f64::consts::PI;

pub use crate::math::Triangle;

/// Faceting tolerance of curved walls, as a fraction of the smallest particle radius.
pub const MESH_TOLERANCE: f64 = 0.01;

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
/// |a|.
pub(crate) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
pub(crate) fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = norm(a);
    if n > 0.0 { scale(a, 1.0 / n) } else { a }
}

/// Two unit vectors perpendicular to `axis` (and to each other), deterministic.
fn perpendicular_basis(axis: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let a = unit(axis);
    // the coordinate axis least aligned with `a`
    let k = (0..3)
        .min_by(|&i, &j| a[i].abs().total_cmp(&a[j].abs()))
        .unwrap_or(0);
    let mut e = [0.0; 3];
    e[k] = 1.0;
    let u = unit(sub(e, scale(a, dot(e, a))));
    let v = cross(a, u);
    (u, v)
}

/// Facets per full turn so that the faceting error of a circle of radius `r` is at most
/// `tol` (at least 12, at most 720).
pub fn segments_for(r: f64, tol: f64) -> usize {
    if !(r > 0.0 && tol > 0.0) {
        return 12;
    }
    // with vertices at r·2/(1+c), c = cos(π/n): error = r(1−c)/(1+c) ≤ tol
    let c = (r - tol) / (r + tol);
    let n = if c <= -1.0 {
        3.0
    } else {
        (PI / c.clamp(-1.0, 1.0).acos()).ceil()
    };
    (n as usize).clamp(12, 720)
}

/// Radius at which ring vertices are placed for an `n`-facet ring approximating radius
/// `r` (see the module docs).
pub fn vertex_radius(r: f64, n: usize) -> f64 {
    let c = (PI / n as f64).cos();
    r * 2.0 / (1.0 + c)
}

/// Lateral surface of a cone frustum (or a cylinder when the radii are equal) around
/// `base` → `base + axis`, radius `r0` at `base`, `r1` at the other end, with `n`
/// facets around. Normals point inwards (towards the axis), where the particles are.
pub fn frustum(base: [f64; 3], axis: [f64; 3], r0: f64, r1: f64, n: usize) -> Vec<Triangle> {
    let (u, v) = perpendicular_basis(axis);
    let (q0, q1) = (vertex_radius(r0, n), vertex_radius(r1, n));
    // rings along the axis so that no facet is more than ~8 times longer than wide
    // (LIGGGHTS warns about "highly skewed" elements otherwise)
    let width = 2.0 * PI * q0.max(q1) / n as f64;
    let slant = (norm(axis).powi(2) + (q1 - q0).powi(2)).sqrt();
    let rings = if width > 0.0 {
        ((slant / (8.0 * width)).ceil() as usize).clamp(1, 1000)
    } else {
        1
    };
    let point = |k: usize, i: usize| {
        let s = k as f64 / rings as f64;
        let c = add(base, scale(axis, s));
        let r = q0 + (q1 - q0) * s;
        let phi = 2.0 * PI * (i % n) as f64 / n as f64;
        (
            add(c, add(scale(u, r * phi.cos()), scale(v, r * phi.sin()))),
            r,
        )
    };
    let mut tris = Vec::with_capacity(2 * n * rings);
    for k in 0..rings {
        for i in 0..n {
            let (a0, ra) = point(k, i);
            let (a1, _) = point(k, i + 1);
            let (b0, rb) = point(k + 1, i);
            let (b1, _) = point(k + 1, i + 1);
            // counter-clockwise seen from inside (axis side): a0, b0, a1 ...
            if ra > 0.0 {
                tris.push([a0, b0, a1]);
            }
            if rb > 0.0 {
                tris.push([a1, b0, b1]);
            }
        }
    }
    tris
}

/// The parallelogram `corner + s·edge_a + t·edge_b`, s, t ∈ [0, 1], as two triangles
/// (normal along edge_a × edge_b).
pub fn parallelogram(corner: [f64; 3], edge_a: [f64; 3], edge_b: [f64; 3]) -> Vec<Triangle> {
    let p1 = add(corner, edge_a);
    let p2 = add(add(corner, edge_a), edge_b);
    let p3 = add(corner, edge_b);
    vec![[corner, p1, p2], [corner, p2, p3]]
}

/// The polygon where the plane through `point` with `normal` cuts the box
/// [`min`, `max`], fan-triangulated (normal along `normal`). Empty when the plane misses
/// the box.
pub fn plane_in_box(
    point: [f64; 3],
    normal: [f64; 3],
    min: [f64; 3],
    max: [f64; 3],
) -> Vec<Triangle> {
    let n = unit(normal);
    let corner = |i: usize| {
        [
            if i & 1 == 0 { min[0] } else { max[0] },
            if i & 2 == 0 { min[1] } else { max[1] },
            if i & 4 == 0 { min[2] } else { max[2] },
        ]
    };
    let f = |p: [f64; 3]| dot(sub(p, point), n);
    let mut pts: Vec<[f64; 3]> = Vec::new();
    for i in 0..8usize {
        for bit in [1usize, 2, 4] {
            let j = i | bit;
            if j == i {
                continue;
            }
            let (a, b) = (corner(i), corner(j));
            let (fa, fb) = (f(a), f(b));
            let p = if fa == 0.0 {
                Some(a)
            } else if fb == 0.0 {
                Some(b)
            } else if (fa < 0.0) != (fb < 0.0) {
                let t = fa / (fa - fb);
                Some(add(a, scale(sub(b, a), t)))
            } else {
                None
            };
            if let Some(p) = p {
                let dup = pts
                    .iter()
                    .any(|q| norm(sub(*q, p)) <= 1e-12 * (1.0 + norm(p)));
                if !dup {
                    pts.push(p);
                }
            }
        }
    }
    if pts.len() < 3 {
        return Vec::new();
    }
    let c = scale(
        pts.iter().fold([0.0; 3], |s, p| add(s, *p)),
        1.0 / pts.len() as f64,
    );
    let (u, v) = perpendicular_basis(n);
    // orient (u, v, n) right-handed: perpendicular_basis gives v = n × u
    pts.sort_by(|a, b| {
        let da = sub(*a, c);
        let db = sub(*b, c);
        dot(da, v)
            .atan2(dot(da, u))
            .total_cmp(&dot(db, v).atan2(dot(db, u)))
    });
    let mut tris = Vec::with_capacity(pts.len() - 2);
    for k in 1..pts.len() - 1 {
        tris.push([pts[0], pts[k], pts[k + 1]]);
    }
    tris
}

/// The triangles of one wall at its initial position (empty for a plane that misses the
/// domain box).
pub fn wall_triangles(scene: &Scene, wall: &Wall) -> Vec<Triangle> {
    let rmin = scene
        .species
        .iter()
        .map(|s| s.radius())
        .fold(f64::INFINITY, f64::min);
    let tol = MESH_TOLERANCE * rmin;
    let d = &scene.domain;
    match wall {
        Wall::Plane { point, normal, .. } => plane_in_box(*point, *normal, d.min, d.max),
        Wall::Rectangle {
            corner,
            edge_a,
            edge_b,
            ..
        } => parallelogram(*corner, *edge_a, *edge_b),
        Wall::Cylinder {
            base, axis, radius, ..
        } => frustum(*base, *axis, *radius, *radius, segments_for(*radius, tol)),
        Wall::Cone {
            base,
            axis,
            radius_base,
            radius_top,
            ..
        } => frustum(
            *base,
            *axis,
            *radius_base,
            *radius_top,
            segments_for(radius_base.max(*radius_top), tol),
        ),
    }
}

/// Every wall's triangles, displaced by `time` × its velocity (one list per wall, in
/// scene order).
pub fn wall_meshes_at(scene: &Scene, time: f64) -> Vec<Vec<Triangle>> {
    scene
        .walls
        .iter()
        .map(|w| {
            let v = w.velocity();
            let shift = [v[0] * time, v[1] * time, v[2] * time];
            wall_triangles(scene, w)
                .into_iter()
                .map(|t| t.map(|p| add(p, shift)))
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_count_meets_tolerance() {
        let (r, tol) = (0.085, 3.3e-6);
        let n = segments_for(r, tol);
        let c = (PI / n as f64).cos();
        assert!(r * (1.0 - c) / (1.0 + c) <= tol * 1.000001, "n = {n}");
    }

    #[test]
    fn frustum_normals_point_to_axis() {
        let tris = frustum([0.0; 3], [0.0, 0.0, 0.1], 0.01, 0.05, 24);
        assert_eq!(tris.len() % 48, 0);
        for t in &tris {
            let nrm = cross(sub(t[1], t[0]), sub(t[2], t[0]));
            let c = scale(add(add(t[0], t[1]), t[2]), 1.0 / 3.0);
            let radial = [c[0], c[1], 0.0];
            assert!(dot(nrm, radial) < 0.0);
        }
    }

    #[test]
    fn plane_cut_of_box_is_inside_and_oriented() {
        let tris = plane_in_box(
            [0.5, 0.5, 0.5],
            [1.0, 1.0, 1.0],
            [0.0, 0.0, 0.0],
            [1.0, 1.0, 1.0],
        );
        assert_eq!(tris.len(), 4); // a hexagon
        let mut area = 0.0;
        for t in &tris {
            let nrm = cross(sub(t[1], t[0]), sub(t[2], t[0]));
            assert!(dot(nrm, [1.0, 1.0, 1.0]) > 0.0);
            area += 0.5 * norm(nrm);
        }
        // regular hexagon of side √2/2: (3√3/2)·(1/2)
        assert!((area - 3.0 * 3f64.sqrt() / 4.0).abs() < 1e-12);
    }
}
