//! Finite-volume grid along the heap line, for both geometries.
//!
//! The heap line [x_0, L] is cut into N equal cells. Each face carries the flow area per
//! unit thickness a(x) and each cell its plan area A_i = ∫ a dx:
//! - 2D: a(x) = w (the apparatus depth), A_i = w Δx;
//! - 3D: a(x) = 2π x cos φ (circumference of the cone at slant distance x, the form
//!   Eq. 88 uses), A_i = π cos φ (x_{i+½}² − x_{i−½}²).
//!
//! With these one conservative scheme serves Eqs. 77–79 (a const) and Eqs. 84–86
//! ((1/x) ∂(x h v)/∂x = (1/a) ∂(a h v)/∂x since a ∝ x).

use super::params::{Dimension, SlmParams};

/// Cell centres, faces and areas.
#[derive(Debug, Clone)]
pub struct Grid {
    /// Face positions x_{−½} = x_0 … x_{N−½} = L, N + 1 entries.
    pub faces: Vec<f64>,
    /// Cell centres, N entries.
    pub centres: Vec<f64>,
    /// a at each face (m), N + 1 entries.
    pub face_area: Vec<f64>,
    /// A_i, plan area of each cell (m²), N entries.
    pub cell_area: Vec<f64>,
}

impl Grid {
    /// Uniform grid of `n` cells for `p`.
    pub fn new(p: &SlmParams, n: usize) -> Self {
        let x0 = p.inner_radius();
        let l = p.heap_length;
        let dx = (l - x0) / n as f64;
        let faces: Vec<f64> = (0..=n).map(|i| x0 + dx * i as f64).collect();
        let centres: Vec<f64> = (0..n).map(|i| x0 + dx * (i as f64 + 0.5)).collect();
        let cphi = p.cos_phi();
        let face_area: Vec<f64> = faces
            .iter()
            .map(|&x| match p.dimension {
                Dimension::Two => p.width,
                Dimension::Three => 2.0 * std::f64::consts::PI * x * cphi,
            })
            .collect();
        let cell_area = (0..n)
            .map(|i| match p.dimension {
                Dimension::Two => p.width * dx,
                Dimension::Three => {
                    std::f64::consts::PI * cphi * (faces[i + 1].powi(2) - faces[i].powi(2))
                }
            })
            .collect();
        Self {
            faces,
            centres,
            face_area,
            cell_area,
        }
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// True for a grid without cells (never built by [`Grid::new`] with n ≥ 1).
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }
}
