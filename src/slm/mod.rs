//! Screening layer model (SLM) of heap segregation, Section 2.2 of the report
//! (Eqs. 39–89), in 2D (planar heap between walls) and 3D (conical heap).
//!
//! - [`params`]: the parameter file, validation, SI units;
//! - [`penetration`]: the penetration rate Q, Eqs. 61–76;
//! - [`grid`], [`model`]: the finite-volume method of lines, the report's typos and
//!   how they are resolved, the exhaustion switch (read the module doc of [`model`]);
//! - [`solver`]: diffsol's BDF on the resulting index-1 DAE;
//! - [`presets`]: Tables 4–7; [`study`]: Figs. 16–29; [`bench`]: speed vs accuracy.
//!
//! # Metrics (metrics.json)
//!
//! All at the end time, along the heap line [x_0, L] (x_0 = 0 in 2D, the feed's edge
//! in 3D), with the fines and solids per unit area of each column (flowing + packed):
//! - `segregation_index`: Eqs. 94–95 ([`crate::analysis::segregation::segregation_index`])
//!   on 10 equal boxes of [x_0, L]; a box's mixing ratio is its fines over its solids,
//!   i.e. the solids-weighted mean of M (Eq. 83) over the box, which is what a DEM
//!   sampling box counts. Boxes the flow has not reached yet are left out.
//! - `peak_mixing_ratio`: the largest M (Eq. 83) on the heap line.
//! - `segregation_zone_width`: the distance from x_0 within which 90 % of the fines on
//!   the heap line lie (fines per unit area integrated along x). Fines that percolate
//!   early travel in the slow separated sub-layer and stay near the centre: a narrow
//!   zone is strong segregation, a zone as long as the flowing front is none.
//! - `screening_length`: distance from x_0 at which the segregating sub-layer has
//!   given up 99 % of its thickness (h_rs < 0.01 h_t) behind the flow front: where the
//!   mixture has been screened into separated and remained sub-layers (Fig. 26).
//! - `packed_fines_centroid`: mean distance from x_0 of the packed fines (null without
//!   packing), the measure of "where the fines deposit" (Fig. 21).
//! - `front`: distance from x_0 that the flowing layer covers ([`front_position`]);
//!   every length above is measured behind it, so 2D and 3D are compared at equal
//!   fronts ([`coverage`]), not at equal times.

pub mod bench;
pub mod coverage;
pub mod equations;
pub mod explicit;
pub mod grid;
pub mod linear;
pub mod model;
pub mod params;
pub mod penetration;
pub mod presets;
pub mod solver;
pub mod study;

pub use params::{Dimension, SlmParams};
pub use solver::{LinearSolverKind, Solution, SolverStats, solve, solve_with, solve_with_solver};

use crate::analysis::segregation::segregation_index;
use model::Fields;
use serde::Serialize;

/// Number of sampling boxes along the heap line (the DEM analysis uses the same).
pub const BOXES: usize = 10;

/// Scalar results of one solve at one time.
#[derive(Debug, Clone, Serialize)]
pub struct Metrics {
    pub time_s: f64,
    pub dimension: u8,
    pub penetration_rate_m_s: f64,
    pub segregation_index: Option<f64>,
    pub box_mixing_ratios: Vec<Option<f64>>,
    pub peak_mixing_ratio: Option<f64>,
    pub peak_position_m: Option<f64>,
    pub segregation_zone_width_m: Option<f64>,
    pub packed_fines_centroid_m: Option<f64>,
    pub screening_length_m: Option<f64>,
    /// [`front_position`], m from x_0.
    pub front_m: f64,
    pub balance: Balance,
}

/// Volume balance of solids (m³) since t = 0.
#[derive(Debug, Clone, Serialize)]
pub struct Balance {
    pub fines_fed: f64,
    pub fines_on_heap: f64,
    pub fines_out: f64,
    pub fines_relative_error: f64,
    pub coarse_fed: f64,
    pub coarse_on_heap: f64,
    pub coarse_out: f64,
    pub coarse_relative_error: f64,
}

/// The balance of fines and coarse at the time of `f`.
pub fn balance(model: &model::Model, f: &Fields) -> Balance {
    let p = &model.params;
    let fed = p.feed_rate * f.t;
    let area = &model.grid.cell_area;
    let fines_on: f64 = f.fines.iter().zip(area).map(|(a, b)| a * b).sum();
    let solids_on: f64 = f.solids.iter().zip(area).map(|(a, b)| a * b).sum();
    let coarse_on = solids_on - fines_on;
    let fines_fed = fed * p.mixing_ratio;
    let coarse_fed = fed * (1.0 - p.mixing_ratio);
    Balance {
        fines_fed,
        fines_on_heap: fines_on,
        fines_out: f.outflow_fines,
        fines_relative_error: (fines_on + f.outflow_fines - fines_fed) / fines_fed,
        coarse_fed,
        coarse_on_heap: coarse_on,
        coarse_out: f.outflow_coarse,
        coarse_relative_error: (coarse_on + f.outflow_coarse - coarse_fed) / coarse_fed,
    }
}

/// Box mixing ratios (solids-weighted M over each tenth of [x_0, L]; `None` if empty).
pub fn box_mixing_ratios(model: &model::Model, f: &Fields) -> Vec<Option<f64>> {
    let faces = &model.grid.faces;
    let (x0, l) = (faces[0], faces[faces.len() - 1]);
    let bw = (l - x0) / BOXES as f64;
    let mut fines = [0.0; BOXES];
    let mut solids = [0.0; BOXES];
    for i in 0..f.x.len() {
        let (a, b) = (faces[i], faces[i + 1]);
        // split the cell over the boxes it overlaps
        let j0 = (((a - x0) / bw).floor() as usize).min(BOXES - 1);
        let j1 = (((b - x0) / bw).ceil() as usize).clamp(j0 + 1, BOXES);
        for j in j0..j1 {
            let lo = a.max(x0 + bw * j as f64);
            let hi = b.min(x0 + bw * (j + 1) as f64);
            if hi > lo {
                fines[j] += f.fines[i] * (hi - lo);
                solids[j] += f.solids[i] * (hi - lo);
            }
        }
    }
    (0..BOXES)
        .map(|j| {
            (solids[j] > model::EMPTY * model.ht * bw)
                .then(|| (fines[j] / solids[j]).clamp(0.0, 1.0))
        })
        .collect()
}

/// Metrics of `f` (see the module doc).
pub fn metrics(model: &model::Model, f: &Fields) -> Metrics {
    let mi = model.params.mixing_ratio;
    let boxes = box_mixing_ratios(model, f);
    let filled: Vec<f64> = boxes.iter().flatten().copied().collect();
    let index = segregation_index(&filled, mi).ok();
    let x0 = model.grid.faces[0];
    let mut peak: Option<(f64, f64)> = None;
    for (x, m) in f.x.iter().zip(&f.mixing_ratio) {
        if let Some(m) = *m
            && peak.is_none_or(|(pm, _)| m > pm)
        {
            peak = Some((m, *x));
        }
    }
    let dx: Vec<f64> = model.grid.faces.windows(2).map(|w| w[1] - w[0]).collect();
    let total: f64 = f.fines.iter().zip(&dx).map(|(a, b)| a * b).sum();
    let zone = (total > 0.0).then(|| {
        let mut acc = 0.0;
        let target = 0.9 * total;
        let mut width = model.grid.faces[f.x.len()] - x0;
        for ((fi, d), face) in f.fines.iter().zip(&dx).zip(&model.grid.faces) {
            let add = fi * d;
            if acc + add >= target {
                let frac = if add > 0.0 { (target - acc) / add } else { 0.0 };
                width = face + frac * d - x0;
                break;
            }
            acc += add;
        }
        width
    });
    let packed: f64 = f.h_sp.iter().zip(&dx).map(|(a, b)| a * b).sum();
    let centroid =
        (packed > model::EMPTY * model.ht * (model.grid.faces[f.x.len()] - x0)).then(|| {
            f.h_sp
                .iter()
                .zip(&dx)
                .zip(&f.x)
                .map(|((h, d), x)| h * d * (x - x0))
                .sum::<f64>()
                / packed
        });
    Metrics {
        time_s: f.t,
        dimension: model.params.dimension.number(),
        penetration_rate_m_s: model.q,
        segregation_index: index,
        box_mixing_ratios: boxes,
        peak_mixing_ratio: peak.map(|p| p.0),
        peak_position_m: peak.map(|p| p.1 - x0),
        segregation_zone_width_m: zone,
        packed_fines_centroid_m: centroid,
        screening_length_m: screening_length(model, f),
        front_m: front_position(model, f),
        balance: balance(model, f),
    }
}

/// Distance from x_0 where h_rs first falls below 1 % of h_t inside the flowing
/// region (`None` if the segregating sub-layer is not exhausted on the covered part).
pub fn screening_length(model: &model::Model, f: &Fields) -> Option<f64> {
    let x0 = model.grid.faces[0];
    let ht = model.ht;
    for i in 0..f.x.len() {
        let flowing = f.h_r[i] + f.h_rs[i] + f.h_s[i];
        if flowing < 0.5 * ht {
            return None;
        }
        if f.h_rs[i] < 0.01 * ht {
            if i == 0 {
                return Some(0.0);
            }
            // linear interpolation between the cell centres
            let (a, b) = (f.h_rs[i - 1], f.h_rs[i]);
            let frac = (a - 0.01 * ht) / (a - b);
            return Some(f.x[i - 1] + frac * (f.x[i] - f.x[i - 1]) - x0);
        }
    }
    None
}

/// Distance from x_0 that the flowing layer covers, taken volume-equivalent: the length
/// of heap line whose plan area, filled to the full thickness h_t, holds the flowing
/// bulk volume Σ A_i (h_r + h_rs + h_s)_i. Behind the front the flowing thickness is
/// h_t (Eq. 51) and ahead of it zero (Eq. 82), so for a sharp front this is its
/// position. The discrete front is smeared over several cells (upwind diffusion),
/// but the scheme is conservative, so the smearing does not move this position,
/// which a threshold on the thickness would (by half the smeared width). It stops
/// growing once the flow leaves the heap end, at most L − x_0.
pub fn front_position(model: &model::Model, f: &Fields) -> f64 {
    let g = &model.grid;
    let mut left: f64 = (0..f.x.len())
        .map(|i| g.cell_area[i] * (f.h_r[i] + f.h_rs[i] + f.h_s[i]))
        .sum::<f64>()
        .max(0.0);
    let x0 = g.faces[0];
    for i in 0..f.x.len() {
        let full = g.cell_area[i] * model.ht;
        if left < full {
            let (a, b) = (g.faces[i], g.faces[i + 1]);
            let frac = left / full;
            // the plan area grows linearly in x (2D) or in x² (3D) within the cell
            let x = match model.params.dimension {
                Dimension::Two => a + frac * (b - a),
                Dimension::Three => (a * a + frac * (b * b - a * a)).sqrt(),
            };
            return x - x0;
        }
        left -= full;
    }
    g.faces[f.x.len()] - x0
}
