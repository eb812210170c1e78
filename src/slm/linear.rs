//! A direct linear solver for the Newton matrix of the upwind scheme, plugged into
//! diffsol's BDF in place of the general sparse LU.
//!
//! With unknowns ordered cell by cell (5 per cell: η_r, η_rs, η_s, η_sp, g_{i+½}) and
//! the two outflow integrals last, the Newton matrix M − γJ of the upwind scheme is
//! block lower bidiagonal: cell i couples only to itself and to cell i − 1, and the
//! outflow rows only to the last cell. Block forward substitution with a dense LU
//! (partial pivoting) of each diagonal block is then exact, needs no fill-in and no
//! ordering, and costs O(n). The general sparse LU of faer spends most of a solve in
//! permutations and in triangular solves with fill (see `heapseg slm bench`, which
//! times both). Any entry outside the block structure is reported as an error at the
//! next solve (never silently ignored).

// Dense 5×5 kernels: index loops mirror the algebra (LU with pivoting, block
// products) more plainly than iterator chains.
#![allow(clippy::needless_range_loop)]

use diffsol::{FaerSparseMat, FaerVec, LaError, Matrix, MatrixCommon, Vector};
use diffsol_la::{LinearOp, LinearSolver};

/// Block size (unknowns per cell).
const B: usize = super::model::PER_CELL;

type Block = [[f64; B]; B];

/// Block-bidiagonal LU for [`FaerSparseMat`].
#[derive(Default)]
pub struct BlockBidiagonalLu {
    matrix: Option<FaerSparseMat<f64>>,
    /// Number of cells (full blocks).
    cells: usize,
    /// Size of the trailing block (the outflow integrals).
    tail: usize,
    /// Inverses of the diagonal blocks (from their LU with partial pivoting).
    diag: Vec<Block>,
    /// Row permutation of each diagonal block.
    perm: Vec<[usize; B]>,
    /// D_i⁻¹ L_i, with L_i the coupling of cell i to cell i − 1.
    sub: Vec<Block>,
    /// Tail: its own block (tail × tail, ≤ B), the coupling to the last cell, perm.
    tail_diag: Block,
    tail_perm: [usize; B],
    tail_sub: Block,
    error: Option<String>,
}

fn lu_in_place(a: &mut Block, n: usize, perm: &mut [usize; B]) -> Result<(), String> {
    for (i, p) in perm.iter_mut().enumerate() {
        *p = i;
    }
    let scale = (0..n)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .map(|(i, j)| a[i][j].abs())
        .fold(0.0, f64::max);
    for k in 0..n {
        let (piv, big) = (k..n)
            .map(|i| (i, a[i][k].abs()))
            .fold((k, -1.0), |m, x| if x.1 > m.1 { x } else { m });
        if !(big > 1e-300 && big > 1e-14 * scale) {
            return Err(format!("singular diagonal block (pivot {big:e})"));
        }
        if piv != k {
            a.swap(piv, k);
            perm.swap(piv, k);
        }
        for i in k + 1..n {
            let f = a[i][k] / a[k][k];
            a[i][k] = f;
            for j in k + 1..n {
                a[i][j] -= f * a[k][j];
            }
        }
    }
    Ok(())
}

fn lu_solve(a: &Block, n: usize, perm: &[usize; B], b: &mut [f64]) {
    let mut x = [0.0; B];
    for i in 0..n {
        x[i] = b[perm[i]];
    }
    for i in 0..n {
        for j in 0..i {
            x[i] -= a[i][j] * x[j];
        }
    }
    for i in (0..n).rev() {
        for j in i + 1..n {
            x[i] -= a[i][j] * x[j];
        }
        x[i] /= a[i][i];
    }
    b[..n].copy_from_slice(&x[..n]);
}

impl BlockBidiagonalLu {
    fn solve_slice(&self, s: &mut [f64]) {
        let (cells, tail) = (self.cells, self.tail);
        let mut prev = [0.0; B];
        for i in 0..cells {
            let inv = &self.diag[i];
            let lp = &self.sub[i];
            let b: &mut [f64; B] = (&mut s[B * i..B * (i + 1)])
                .try_into()
                .expect("block of B unknowns");
            let mut x = [0.0; B];
            for r in 0..B {
                let mut acc = 0.0;
                for k in 0..B {
                    acc += inv[r][k] * b[k] - lp[r][k] * prev[k];
                }
                x[r] = acc;
            }
            *b = x;
            prev = x;
        }
        if tail > 0 {
            let (prev, cur) = s.split_at_mut(B * cells);
            if cells > 0 {
                let xp = &prev[B * (cells - 1)..];
                for r in 0..tail {
                    cur[r] -= self.tail_sub[r]
                        .iter()
                        .zip(xp)
                        .map(|(a, b)| a * b)
                        .sum::<f64>();
                }
            }
            lu_solve(&self.tail_diag, tail, &self.tail_perm, cur);
        }
    }

    fn factor(&mut self) -> Result<(), String> {
        let a = self.matrix.as_ref().ok_or("matrix not set")?;
        let n = a.nrows();
        let (cells, tail) = (n / B, n % B);
        self.cells = cells;
        self.tail = tail;
        self.diag = vec![[[0.0; B]; B]; cells];
        self.sub = vec![[[0.0; B]; B]; cells];
        self.perm = vec![[0; B]; cells];
        self.tail_diag = [[0.0; B]; B];
        self.tail_sub = [[0.0; B]; B];
        let (idx, vals) = a.triplet_iter();
        for ((r, c), v) in idx.zip(vals) {
            let (br, bc) = (r / B, c / B);
            let (ir, ic) = (r % B, c % B);
            if bc > br || br - bc > 1 {
                if v != 0.0 {
                    return Err(format!(
                        "entry ({r}, {c}) outside the block-bidiagonal structure"
                    ));
                }
                continue;
            }
            let target = if br == cells {
                if bc == br {
                    &mut self.tail_diag
                } else {
                    &mut self.tail_sub
                }
            } else if bc == br {
                &mut self.diag[br]
            } else {
                &mut self.sub[br]
            };
            target[ir][ic] += v;
        }
        for i in 0..cells {
            lu_in_place(&mut self.diag[i], B, &mut self.perm[i])
                .map_err(|e| format!("cell {i}: {e}"))?;
            // explicit inverse of the block and D_i⁻¹ L_i: the solve is then two 5×5
            // matrix-vector products per cell
            let mut inv = [[0.0; B]; B];
            for k in 0..B {
                let mut e = [0.0; B];
                e[k] = 1.0;
                lu_solve(&self.diag[i], B, &self.perm[i], &mut e);
                for r in 0..B {
                    inv[r][k] = e[r];
                }
            }
            let l = self.sub[i];
            for r in 0..B {
                for c in 0..B {
                    self.sub[i][r][c] = (0..B).map(|k| inv[r][k] * l[k][c]).sum();
                }
            }
            self.diag[i] = inv;
        }
        if tail > 0 {
            lu_in_place(&mut self.tail_diag, tail, &mut self.tail_perm)
                .map_err(|e| format!("outflow block: {e}"))?;
        }
        Ok(())
    }
}

impl LinearSolver<FaerSparseMat<f64>> for BlockBidiagonalLu {
    fn set_linearisation<
        C: LinearOp<
                V = FaerVec<f64>,
                T = f64,
                M = FaerSparseMat<f64>,
                C = <FaerSparseMat<f64> as MatrixCommon>::C,
            >,
    >(
        &mut self,
        op: &C,
    ) {
        if let Some(m) = self.matrix.as_mut() {
            op.matrix_inplace(m);
        }
        self.error = self.factor().err();
    }

    fn set_sparsity<
        C: LinearOp<
                V = FaerVec<f64>,
                T = f64,
                M = FaerSparseMat<f64>,
                C = <FaerSparseMat<f64> as MatrixCommon>::C,
            >,
    >(
        &mut self,
        op: &C,
    ) {
        self.matrix = Some(FaerSparseMat::new_from_sparsity(
            op.nrows(),
            op.ncols(),
            op.sparsity(),
            *op.context(),
        ));
        self.error = None;
    }

    fn solve_in_place(&self, x: &mut FaerVec<f64>) -> Result<(), LaError> {
        if let Some(e) = &self.error {
            return Err(LaError::Other(format!("block-bidiagonal LU: {e}")));
        }
        if self.diag.len() != self.cells || self.matrix.is_none() {
            return Err(LaError::Other("block-bidiagonal LU: not factorised".into()));
        }
        x.for_each_batch_host([], |s, [], _| self.solve_slice(s));
        Ok(())
    }

    fn solve_transpose_in_place(&self, _x: &mut FaerVec<f64>) -> Result<(), LaError> {
        Err(LaError::Other(
            "block-bidiagonal LU: transposed solves are not implemented (adjoints are not used)"
                .into(),
        ))
    }
}

/// Banded LU with partial pivoting (the LAPACK `gbtrf` algorithm, written out) for
/// [`FaerSparseMat`]: the Newton matrix of the TVD scheme, whose MUSCL stencil couples
/// cell i to cells i − 2 … i + 1 and so is not block bidiagonal. The lower and upper
/// bandwidths kl, ku are read from the matrix at each factorisation; row interchanges
/// widen U to kl + ku, which the row storage (width 2 kl + ku + 1) holds. Cost
/// O(n kl (kl + ku)) per factorisation, O(n (2 kl + ku)) per solve.
#[derive(Default)]
pub struct BandedLu {
    matrix: Option<FaerSparseMat<f64>>,
    n: usize,
    kl: usize,
    ku: usize,
    /// Row r holds columns r − kl … r + kl + ku.
    band: Vec<f64>,
    piv: Vec<usize>,
    error: Option<String>,
}

impl BandedLu {
    fn width(&self) -> usize {
        2 * self.kl + self.ku + 1
    }

    #[inline]
    fn at(&self, r: usize, c: usize) -> usize {
        r * self.width() + (c + self.kl - r)
    }

    fn factor(&mut self) -> Result<(), String> {
        let a = self.matrix.as_ref().ok_or("matrix not set")?;
        let n = a.nrows();
        let (mut kl, mut ku) = (0, 0);
        let trips: Vec<((usize, usize), f64)> = {
            let (idx, vals) = a.triplet_iter();
            idx.zip(vals).collect()
        };
        for &((r, c), v) in &trips {
            if v != 0.0 {
                if r > c {
                    kl = kl.max(r - c);
                } else {
                    ku = ku.max(c - r);
                }
            }
        }
        self.n = n;
        self.kl = kl;
        self.ku = ku;
        let w = self.width();
        self.band = vec![0.0; n * w];
        self.piv = vec![0; n];
        for &((r, c), v) in &trips {
            if v != 0.0 {
                let k = self.at(r, c);
                self.band[k] += v;
            }
        }
        let scale = self.band.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for k in 0..n {
            let last = (k + kl).min(n - 1);
            let (mut p, mut big) = (k, -1.0);
            for r in k..=last {
                let v = self.band[self.at(r, k)].abs();
                if v > big {
                    (p, big) = (r, v);
                }
            }
            if !(big > 1e-300 && big > 1e-14 * scale) {
                return Err(format!("singular matrix at column {k} (pivot {big:e})"));
            }
            self.piv[k] = p;
            let cmax = (k + kl + ku).min(n - 1);
            if p != k {
                for c in k..=cmax {
                    let (i, j) = (self.at(k, c), self.at(p, c));
                    self.band.swap(i, j);
                }
            }
            let pivot = self.band[self.at(k, k)];
            for r in k + 1..=last {
                let irk = self.at(r, k);
                let f = self.band[irk] / pivot;
                self.band[irk] = f;
                if f != 0.0 {
                    for c in k + 1..=cmax {
                        let (irc, ikc) = (self.at(r, c), self.at(k, c));
                        self.band[irc] -= f * self.band[ikc];
                    }
                }
            }
        }
        Ok(())
    }

    fn solve_slice(&self, b: &mut [f64]) {
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        for k in 0..n {
            let p = self.piv[k];
            if p != k {
                b.swap(k, p);
            }
            let bk = b[k];
            if bk != 0.0 {
                for r in k + 1..=(k + kl).min(n - 1) {
                    b[r] -= self.band[self.at(r, k)] * bk;
                }
            }
        }
        for r in (0..n).rev() {
            let mut acc = b[r];
            for c in r + 1..=(r + kl + ku).min(n - 1) {
                acc -= self.band[self.at(r, c)] * b[c];
            }
            b[r] = acc / self.band[self.at(r, r)];
        }
    }
}

impl LinearSolver<FaerSparseMat<f64>> for BandedLu {
    fn set_linearisation<
        C: LinearOp<
                V = FaerVec<f64>,
                T = f64,
                M = FaerSparseMat<f64>,
                C = <FaerSparseMat<f64> as MatrixCommon>::C,
            >,
    >(
        &mut self,
        op: &C,
    ) {
        if let Some(m) = self.matrix.as_mut() {
            op.matrix_inplace(m);
        }
        self.error = self.factor().err();
    }

    fn set_sparsity<
        C: LinearOp<
                V = FaerVec<f64>,
                T = f64,
                M = FaerSparseMat<f64>,
                C = <FaerSparseMat<f64> as MatrixCommon>::C,
            >,
    >(
        &mut self,
        op: &C,
    ) {
        self.matrix = Some(FaerSparseMat::new_from_sparsity(
            op.nrows(),
            op.ncols(),
            op.sparsity(),
            *op.context(),
        ));
        self.error = None;
    }

    fn solve_in_place(&self, x: &mut FaerVec<f64>) -> Result<(), LaError> {
        if let Some(e) = &self.error {
            return Err(LaError::Other(format!("banded LU: {e}")));
        }
        if self.matrix.is_none() || self.piv.len() != self.n {
            return Err(LaError::Other("banded LU: not factorised".into()));
        }
        x.for_each_batch_host([], |s, [], _| self.solve_slice(s));
        Ok(())
    }

    fn solve_transpose_in_place(&self, _x: &mut FaerVec<f64>) -> Result<(), LaError> {
        Err(LaError::Other(
            "banded LU: transposed solves are not implemented (adjoints are not used)".into(),
        ))
    }
}
