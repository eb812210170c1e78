//! Dimension abstraction for the DEM: one generic implementation of the physics, two
//! instantiations.
//!
//! - [`D3`]: spheres in space. Positions and velocities are 3-vectors, the angular
//!   velocity is a 3-vector.
//! - [`D2`]: the planar model. Sphere centres stay in the plane y = `plane_y`, gravity
//!   lies in the x–z plane and only ω_y rotates. Positions and velocities are the
//!   2-vectors (x, z); the angular velocity is the scalar ω_y. Particles are still
//!   *spheres* (mass 4/3 π ρ R³, inertia 2/5 m R²); only the motion is planar, so the
//!   contact laws are literally the same code.
//!
//! Sign conventions in 2D: with ω = (0, ω_y, 0) and r = (r_x, 0, r_z),
//! ω × r = (ω_y r_z, 0, −ω_y r_x) and (r × f)_y = r_z f_x − r_x f_z.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// The small vector algebra the DEM needs (implemented for `f64`, 2- and 3-vectors).
pub trait Vector:
    Copy
    + Send
    + Sync
    + Debug
    + PartialEq
    + Add<Output = Self>
    + Sub<Output = Self>
    + Neg<Output = Self>
    + Mul<f64, Output = Self>
    + AddAssign
    + SubAssign
    + 'static
{
    fn zero() -> Self;
    fn dot(&self, other: &Self) -> f64;
    fn norm_sq(&self) -> f64 {
        self.dot(self)
    }
    fn norm(&self) -> f64 {
        self.norm_sq().sqrt()
    }
    fn is_finite(&self) -> bool;
}

/// 3-vector.
pub type V3 = nalgebra::Vector3<f64>;

/// One triangle of a wall mesh (three vertices, counter-clockwise seen from the side
/// its normal points to).
pub type Triangle = [[f64; 3]; 3];
/// 2-vector (x, z) of the planar model.
pub type V2 = nalgebra::Vector2<f64>;

impl Vector for f64 {
    fn zero() -> Self {
        0.0
    }
    fn dot(&self, other: &Self) -> f64 {
        self * other
    }
    fn norm(&self) -> f64 {
        self.abs()
    }
    fn is_finite(&self) -> bool {
        f64::is_finite(*self)
    }
}

impl Vector for V3 {
    fn zero() -> Self {
        V3::zeros()
    }
    fn dot(&self, other: &Self) -> f64 {
        self.x * other.x + self.y * other.y + self.z * other.z
    }
    fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
}

impl Vector for V2 {
    fn zero() -> Self {
        V2::zeros()
    }
    fn dot(&self, other: &Self) -> f64 {
        self.x * other.x + self.y * other.y
    }
    fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

/// A spatial dimension of the DEM: the vector type of positions and forces, the type of
/// angular velocities and torques, and the few operations that differ between them.
pub trait Dim: Copy + Send + Sync + Debug + Default + 'static {
    /// 2 or 3 (the scene's `dimension`).
    const DIM: usize;
    /// Positions, velocities, forces.
    type V: Vector;
    /// Angular velocities and torques.
    type A: Vector;

    /// Component `k < DIM` of a vector (for the cell grid).
    fn comp(v: &Self::V, k: usize) -> f64;
    /// The components, the last zero in 2D ([`crate::dem::contact::batch`]).
    fn to_comps(v: &Self::V) -> [f64; 3];
    /// The vector of the first `DIM` components.
    fn from_comps(c: [f64; 3]) -> Self::V;
    /// An angular vector's components (2D: ω_y first, then zeros).
    fn ang_to_comps(a: &Self::A) -> [f64; 3];
    fn ang_from_comps(c: [f64; 3]) -> Self::A;
    /// ω × r.
    fn cross_av(w: Self::A, r: Self::V) -> Self::V;
    /// r × f (a torque).
    fn cross_vv(r: Self::V, f: Self::V) -> Self::A;
    /// The part of an angular vector perpendicular to the unit normal `n` (rolling, as
    /// opposed to twisting). In 2D every ω_y is perpendicular to an in-plane normal.
    fn ang_tangential(a: Self::A, n: Self::V) -> Self::A;
    /// A scene vector as this dimension's vector (2D: (x, z), dropping y).
    fn from3(v: [f64; 3]) -> Self::V;
    /// Back to a scene vector; `y` is the y component to use in 2D.
    fn to3(v: Self::V, y: f64) -> [f64; 3];
    /// A scene angular vector (2D: ω_y).
    fn ang_from3(w: [f64; 3]) -> Self::A;
    fn ang_to3(w: Self::A) -> [f64; 3];
    /// Moment of inertia of a sphere of mass `m`, radius `r` (both dimensions: spheres).
    fn inertia(m: f64, r: f64) -> f64 {
        0.4 * m * r * r
    }
}

/// Spheres in space.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct D3;

/// Planar: sphere centres in the plane y = const, rotation about y only.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct D2;

impl Dim for D3 {
    const DIM: usize = 3;
    type V = V3;
    type A = V3;
    #[inline]
    fn comp(v: &V3, k: usize) -> f64 {
        v[k]
    }
    #[inline(always)]
    fn to_comps(v: &V3) -> [f64; 3] {
        [v.x, v.y, v.z]
    }
    #[inline(always)]
    fn from_comps(c: [f64; 3]) -> V3 {
        V3::new(c[0], c[1], c[2])
    }
    #[inline(always)]
    fn ang_to_comps(a: &V3) -> [f64; 3] {
        Self::to_comps(a)
    }
    #[inline(always)]
    fn ang_from_comps(c: [f64; 3]) -> V3 {
        Self::from_comps(c)
    }
    #[inline]
    fn cross_av(w: V3, r: V3) -> V3 {
        w.cross(&r)
    }
    #[inline]
    fn cross_vv(r: V3, f: V3) -> V3 {
        r.cross(&f)
    }
    #[inline]
    fn ang_tangential(a: V3, n: V3) -> V3 {
        a - n * a.dot(&n)
    }
    fn from3(v: [f64; 3]) -> V3 {
        V3::new(v[0], v[1], v[2])
    }
    fn to3(v: V3, _y: f64) -> [f64; 3] {
        [v.x, v.y, v.z]
    }
    fn ang_from3(w: [f64; 3]) -> V3 {
        V3::new(w[0], w[1], w[2])
    }
    fn ang_to3(w: V3) -> [f64; 3] {
        [w.x, w.y, w.z]
    }
}

impl Dim for D2 {
    const DIM: usize = 2;
    type V = V2;
    type A = f64;
    #[inline]
    fn comp(v: &V2, k: usize) -> f64 {
        v[k]
    }
    #[inline(always)]
    fn to_comps(v: &V2) -> [f64; 3] {
        [v.x, v.y, 0.0]
    }
    #[inline(always)]
    fn from_comps(c: [f64; 3]) -> V2 {
        V2::new(c[0], c[1])
    }
    #[inline(always)]
    fn ang_to_comps(a: &f64) -> [f64; 3] {
        [*a, 0.0, 0.0]
    }
    #[inline(always)]
    fn ang_from_comps(c: [f64; 3]) -> f64 {
        c[0]
    }
    #[inline]
    fn cross_av(w: f64, r: V2) -> V2 {
        // (0, w, 0) × (r_x, 0, r_z) = (w r_z, 0, −w r_x); V2 stores (x, z).
        V2::new(w * r.y, -w * r.x)
    }
    #[inline]
    fn cross_vv(r: V2, f: V2) -> f64 {
        // (r × f)_y = r_z f_x − r_x f_z.
        r.y * f.x - r.x * f.y
    }
    #[inline]
    fn ang_tangential(a: f64, _n: V2) -> f64 {
        a
    }
    fn from3(v: [f64; 3]) -> V2 {
        V2::new(v[0], v[2])
    }
    fn to3(v: V2, y: f64) -> [f64; 3] {
        [v.x, y, v.y]
    }
    fn ang_from3(w: [f64; 3]) -> f64 {
        w[1]
    }
    fn ang_to3(w: f64) -> [f64; 3] {
        [0.0, w, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planar_cross_products_match_3d() {
        let w = 1.7;
        let r = [0.3, 0.0, -0.8];
        let f = [2.0, 0.0, 0.5];
        let c3 = D3::cross_av(D3::ang_from3([0.0, w, 0.0]), D3::from3(r));
        let c2 = D2::cross_av(w, D2::from3(r));
        assert_eq!(D2::to3(c2, 0.0), D3::to3(c3, 0.0));
        let t3 = D3::cross_vv(D3::from3(r), D3::from3(f));
        let t2 = D2::cross_vv(D2::from3(r), D2::from3(f));
        assert_eq!(t3.y, t2);
        assert_eq!(t3.x, 0.0);
        assert_eq!(t3.z, 0.0);
    }
}
