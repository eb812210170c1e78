//! Neighbour search: a Verlet list with skin built from a cell list, particles sorted by
//! cell for locality. Cost per build O(N); the list holds each pair once (i < j).
//!
//! - Cells of size 2 R_max + skin over the particles' bounding box (enlarged when the
//!   box would need more than 4N + 64 cells, so a few far-flung particles cannot blow up
//!   memory); particles are counting-sorted by cell (stable: ties keep their order).
//! - A pair enters the list when its gap is below the skin. The list stays valid while
//!   no particle has moved more than skin/2 since the build (and no moving wall more
//!   than skin/2 minus the largest particle displacement); the engine rebuilds then.
//! - Built in parallel over fixed chunks of particles and concatenated in chunk order, so
//!   the list is the same whatever the thread count.
//! - Pairs are stored by first particle (CSR, `first_start`); `second` lists every pair by
//!   its second particle, in increasing pair order. Forces are computed once per pair and
//!   gathered per particle in that fixed order — no racy scatter, bit-identical results
//!   for any number of threads.

use super::contact::ContactOut;
use super::contact::history::ContactState;
use crate::math::{Dim, Vector};
use rayon::prelude::*;

/// One neighbour pair and its contact state and last forces.
#[derive(Debug, Clone, Copy)]
pub struct PairSlot<D: Dim> {
    pub i: u32,
    pub j: u32,
    pub state: ContactState<D>,
    pub out: ContactOut<D>,
}

/// The Verlet list.
#[derive(Debug, Clone, Default)]
pub struct PairList<D: Dim> {
    pub slots: Vec<PairSlot<D>>,
    /// Pairs with first particle i: `slots[first_start[i]..first_start[i + 1]]`.
    pub first_start: Vec<u32>,
    /// Pair indices by second particle: `second[second_start[j]..second_start[j + 1]]`.
    pub second: Vec<u32>,
    pub second_start: Vec<u32>,
}

impl<D: Dim> PairList<D> {
    pub fn bytes(&self) -> usize {
        self.slots.capacity() * std::mem::size_of::<PairSlot<D>>()
            + (self.first_start.capacity() + self.second.capacity() + self.second_start.capacity())
                * 4
    }
}

/// The cell grid of one build.
#[derive(Debug, Clone)]
pub struct Grid {
    pub origin: [f64; 3],
    pub size: f64,
    pub dims: [usize; 3],
}

impl Grid {
    /// A grid over `pos` with cells at least `min_size` wide.
    pub fn new<D: Dim>(pos: &[D::V], min_size: f64) -> Self {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in pos {
            for k in 0..D::DIM {
                let x = D::comp(p, k);
                lo[k] = lo[k].min(x);
                hi[k] = hi[k].max(x);
            }
        }
        if pos.is_empty() {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        let limit = 4 * pos.len() + 64;
        let mut size = min_size;
        loop {
            let mut dims = [1usize; 3];
            let mut total = 1usize;
            for k in 0..D::DIM {
                dims[k] = (((hi[k] - lo[k]) / size).floor() as usize).saturating_add(1);
                total = total.saturating_mul(dims[k]);
            }
            if total <= limit {
                return Grid {
                    origin: lo,
                    size,
                    dims,
                };
            }
            size *= 1.5;
        }
    }

    #[inline]
    pub fn cell_coords<D: Dim>(&self, p: &D::V) -> [usize; 3] {
        let mut c = [0usize; 3];
        for (k, ck) in c.iter_mut().enumerate().take(D::DIM) {
            let x = ((D::comp(p, k) - self.origin[k]) / self.size).floor();
            *ck = (x.max(0.0) as usize).min(self.dims[k] - 1);
        }
        c
    }

    #[inline]
    pub fn linear(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    pub fn cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
}

/// The permutation that sorts particles by cell (new index k ← old `perm[k]`), stable.
pub fn sort_by_cell<D: Dim>(grid: &Grid, pos: &[D::V]) -> Vec<u32> {
    let keys: Vec<usize> = pos
        .par_iter()
        .map(|p| grid.linear(grid.cell_coords::<D>(p)))
        .collect();
    let mut count = vec![0u32; grid.cells() + 1];
    for &k in &keys {
        count[k + 1] += 1;
    }
    for c in 1..count.len() {
        count[c] += count[c - 1];
    }
    let mut perm = vec![0u32; pos.len()];
    for (i, &k) in keys.iter().enumerate() {
        perm[count[k] as usize] = i as u32;
        count[k] += 1;
    }
    perm
}

const CHUNK: usize = 512;

/// Build the pair list for particles already sorted by cell on `grid`. `keep` gives the
/// state to carry over into a new pair (i, j) (by ids, see the engine).
pub fn build_pairs<D: Dim>(
    grid: &Grid,
    pos: &[D::V],
    radius: &[f64],
    skin: f64,
    keep: impl Fn(usize, usize) -> ContactState<D> + Sync,
) -> PairList<D> {
    let n = pos.len();
    let coords: Vec<[usize; 3]> = pos.par_iter().map(|p| grid.cell_coords::<D>(p)).collect();
    let mut cell_start = vec![0u32; grid.cells() + 1];
    for c in &coords {
        cell_start[grid.linear(*c) + 1] += 1;
    }
    for c in 1..cell_start.len() {
        cell_start[c] += cell_start[c - 1];
    }
    let chunks: Vec<Vec<PairSlot<D>>> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|ch| {
            let mut out = Vec::new();
            let lo = ch * CHUNK;
            let hi = (lo + CHUNK).min(n);
            for i in lo..hi {
                let ci = coords[i];
                let mut range = [[0usize; 2]; 3];
                for k in 0..3 {
                    if k < D::DIM {
                        range[k] = [ci[k].saturating_sub(1), (ci[k] + 1).min(grid.dims[k] - 1)];
                    }
                }
                for cz in range[2][0]..=range[2][1] {
                    for cy in range[1][0]..=range[1][1] {
                        for cx in range[0][0]..=range[0][1] {
                            let cell = grid.linear([cx, cy, cz]);
                            let (a, b) = (cell_start[cell] as usize, cell_start[cell + 1] as usize);
                            for j in a.max(i + 1)..b.max(i + 1) {
                                let cut = radius[i] + radius[j] + skin;
                                if (pos[i] - pos[j]).norm_sq() < cut * cut {
                                    out.push(PairSlot {
                                        i: i as u32,
                                        j: j as u32,
                                        state: keep(i, j),
                                        out: ContactOut::default(),
                                    });
                                }
                            }
                        }
                    }
                }
            }
            out
        })
        .collect();
    let total: usize = chunks.iter().map(|c| c.len()).sum();
    let mut slots = Vec::with_capacity(total);
    for c in chunks {
        slots.extend(c);
    }
    // Pairs are in increasing i (cells visited in order per i, i increasing).
    let mut first_start = vec![0u32; n + 1];
    let mut second_start = vec![0u32; n + 1];
    for s in &slots {
        first_start[s.i as usize + 1] += 1;
        second_start[s.j as usize + 1] += 1;
    }
    for k in 1..=n {
        first_start[k] += first_start[k - 1];
        second_start[k] += second_start[k - 1];
    }
    let mut fill = second_start.clone();
    let mut second = vec![0u32; slots.len()];
    for (p, s) in slots.iter().enumerate() {
        let j = s.j as usize;
        second[fill[j] as usize] = p as u32;
        fill[j] += 1;
    }
    PairList {
        slots,
        first_start,
        second,
        second_start,
    }
}
