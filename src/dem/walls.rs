//! Walls: one small interface — the signed distance from a wall to a sphere centre and
//! the unit normal pointing towards the centre ([`WallGeom::contact`]).
//!
//! - plane: the half-space on the side `normal` points to; a centre behind the plane has a
//!   negative distance (overlap > R, which the instability check reports);
//! - rectangle (parallelogram): both faces and its four edges;
//! - cylinder and cone: one surface of revolution with a straight generator from
//!   (axial 0, radius r_base) to (axial L, radius r_top), particles inside; the two rims
//!   are edges (contact from either side). A cylinder is the case r_base = r_top.
//!
//! Walls are rigid and translate with their `velocity` (position at time t: the scene's
//! geometry shifted by velocity · t). In planar scenes the geometry is evaluated in 3D at
//! y = `plane_y` and the normal projected onto the plane (a wall normal with a y
//! component pushes only with its in-plane part; the out-of-plane part is taken by the
//! planar constraint).

use crate::math::V3;
use crate::scene::Wall;

/// Geometry of one wall at its initial position.
#[derive(Debug, Clone, PartialEq)]
pub enum WallGeom {
    Plane {
        point: V3,
        normal: V3,
    },
    Rect {
        corner: V3,
        a: V3,
        b: V3,
        normal: V3,
        /// Inverse Gram matrix of (a, b).
        inv_gram: [[f64; 2]; 2],
    },
    Revolution {
        base: V3,
        axis: V3,
        length: f64,
        r0: f64,
        r1: f64,
        /// A fixed perpendicular of the axis (used on the axis itself).
        perp: V3,
    },
}

fn v3(a: [f64; 3]) -> V3 {
    V3::new(a[0], a[1], a[2])
}

fn any_perpendicular(a: V3) -> V3 {
    let t = if a.x.abs() < 0.9 { V3::x() } else { V3::y() };
    let p = a.cross(&t);
    p / p.norm()
}

fn closest_on_segment(p: V3, a: V3, b: V3) -> V3 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let s = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    a + ab * s
}

impl WallGeom {
    pub fn from_scene(w: &Wall) -> Self {
        match w {
            Wall::Plane { point, normal, .. } => {
                let n = v3(*normal);
                WallGeom::Plane {
                    point: v3(*point),
                    normal: n / n.norm(),
                }
            }
            Wall::Rectangle {
                corner,
                edge_a,
                edge_b,
                ..
            } => {
                let a = v3(*edge_a);
                let b = v3(*edge_b);
                let n = a.cross(&b);
                let (aa, ab, bb) = (a.dot(&a), a.dot(&b), b.dot(&b));
                let det = aa * bb - ab * ab;
                WallGeom::Rect {
                    corner: v3(*corner),
                    a,
                    b,
                    normal: n / n.norm(),
                    inv_gram: [[bb / det, -ab / det], [-ab / det, aa / det]],
                }
            }
            Wall::Cylinder {
                base, axis, radius, ..
            } => Self::revolution(v3(*base), v3(*axis), *radius, *radius),
            Wall::Cone {
                base,
                axis,
                radius_base,
                radius_top,
                ..
            } => Self::revolution(v3(*base), v3(*axis), *radius_base, *radius_top),
        }
    }

    fn revolution(base: V3, axis: V3, r0: f64, r1: f64) -> Self {
        let length = axis.norm();
        let axis = axis / length;
        WallGeom::Revolution {
            base,
            axis,
            length,
            r0,
            r1,
            perp: any_perpendicular(axis),
        }
    }

    /// Signed distance `d` from the wall surface to the centre `p` and the unit normal
    /// towards the centre, when d < `reach` (overlap is R − d). `None` when out of reach.
    pub fn contact(&self, p: V3, reach: f64) -> Option<(f64, V3)> {
        match self {
            WallGeom::Plane { point, normal } => {
                let d = (p - point).dot(normal);
                (d < reach).then_some((d, *normal))
            }
            WallGeom::Rect {
                corner,
                a,
                b,
                normal,
                inv_gram,
            } => {
                let q = p - corner;
                let h = q.dot(normal);
                if h.abs() >= reach {
                    return None;
                }
                let (qa, qb) = (q.dot(a), q.dot(b));
                let s = inv_gram[0][0] * qa + inv_gram[0][1] * qb;
                let t = inv_gram[1][0] * qa + inv_gram[1][1] * qb;
                if (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t) {
                    let n = if h >= 0.0 { *normal } else { -normal };
                    return Some((h.abs(), n));
                }
                let c0 = *corner;
                let (c1, c2, c3) = (c0 + a, c0 + a + b, c0 + b);
                let mut best = closest_on_segment(p, c0, c1);
                for (u, v) in [(c1, c2), (c2, c3), (c3, c0)] {
                    let c = closest_on_segment(p, u, v);
                    if (p - c).norm_squared() < (p - best).norm_squared() {
                        best = c;
                    }
                }
                let diff = p - best;
                let d = diff.norm();
                (d < reach && d > 0.0).then(|| (d, diff / d))
            }
            WallGeom::Revolution {
                base,
                axis,
                length,
                r0,
                r1,
                perp,
            } => {
                let q = p - base;
                let t = q.dot(axis);
                let rv = q - axis * t;
                let rho = rv.norm();
                let e_rho = if rho > 0.0 { rv / rho } else { *perp };
                // Meridian plane: P = (t, ρ), generator A = (0, r0) → B = (L, r1).
                let (abt, abr) = (*length, r1 - r0);
                let l2 = abt * abt + abr * abr;
                let s = ((t * abt + (rho - r0) * abr) / l2).clamp(0.0, 1.0);
                let (ct, cr) = (s * abt, r0 + s * abr);
                let (dt, dr) = (t - ct, rho - cr);
                let to3 = |nt: f64, nr: f64| axis * nt + e_rho * nr;
                if s > 0.0 && s < 1.0 {
                    // Inward normal of the generator.
                    let l = l2.sqrt();
                    let (nt, nr) = (abr / l, -abt / l);
                    let d = dt * nt + dr * nr;
                    (d < reach && d > -reach).then(|| (d, to3(nt, nr)))
                } else {
                    let d = (dt * dt + dr * dr).sqrt();
                    (d < reach && d > 0.0).then(|| (d, to3(dt / d, dr / d)))
                }
            }
        }
    }
}

/// A wall of the running simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct WallDef {
    pub geom: WallGeom,
    pub velocity: V3,
    /// Index into the scene's materials.
    pub material: usize,
}

impl WallDef {
    /// The contact at time `t` (the wall displaced by velocity · t).
    #[inline]
    pub fn contact_at(&self, p: V3, t: f64, reach: f64) -> Option<(f64, V3)> {
        if self.velocity == V3::zeros() {
            self.geom.contact(p, reach)
        } else {
            self.geom.contact(p - self.velocity * t, reach)
        }
    }
    pub fn moving(&self) -> bool {
        self.velocity != V3::zeros()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_and_cone_distances() {
        let cyl = WallGeom::revolution(V3::zeros(), V3::new(0.0, 0.0, 1.0), 0.5, 0.5);
        let (d, n) = cyl.contact(V3::new(0.4, 0.0, 0.5), 1.0).unwrap();
        assert!((d - 0.1).abs() < 1e-12);
        assert!((n - V3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
        // 45° cone opening upwards: radius 0 at z = 0 … 1 at z = 1.
        let cone = WallGeom::revolution(V3::zeros(), V3::new(0.0, 0.0, 1.0), 0.0, 1.0);
        let (d, n) = cone.contact(V3::new(0.0, 0.3, 0.5), 1.0).unwrap();
        assert!((d - 0.2 / 2f64.sqrt()).abs() < 1e-12, "{d}");
        let s = 1.0 / 2f64.sqrt();
        assert!((n - V3::new(0.0, -s, s)).norm() < 1e-12, "{n}");
    }

    #[test]
    fn rectangle_face_and_edge() {
        let w = Wall::Rectangle {
            name: None,
            corner: [0.0, 0.0, 0.0],
            edge_a: [1.0, 0.0, 0.0],
            edge_b: [0.0, 1.0, 0.0],
            material: "m".into(),
            velocity: None,
        };
        let g = WallGeom::from_scene(&w);
        let (d, n) = g.contact(V3::new(0.5, 0.5, -0.1), 1.0).unwrap();
        assert!((d - 0.1).abs() < 1e-12 && (n.z + 1.0).abs() < 1e-12);
        let (d, n) = g.contact(V3::new(1.3, 0.5, 0.4), 1.0).unwrap();
        assert!((d - 0.5).abs() < 1e-12 && (n - V3::new(0.6, 0.0, 0.8)).norm() < 1e-12);
    }
}
