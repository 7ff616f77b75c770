//! The sum of a low-rank GP and an explicitly low-rank one, u = u₁ + Dβ with β ~ N(0, I): how the
//! core expression prior (paper eq. 19) joins the face prior without refactoring the whole kernel.
//! With B = Φ·Λ^½, the joint factor [B, D] has the Gram matrix [[Λ, BᵀD], [DᵀB, DᵀD]], whose
//! eigenvectors V and values S give the new orthonormal basis [B, D]·V·S^−½.

use super::LowRankGp;
use crate::error::Result;
use faer::{Mat, Side};

impl LowRankGp {
    /// Add the covariance D·Dᵀ of `columns` (each 3N; e.g. centred expression fields scaled by
    /// 1/√(n−1)) and keep the leading `rank` components.
    pub fn plus_low_rank(&self, columns: &[Vec<f64>], rank: usize) -> Result<LowRankGp> {
        let n3 = self.dim();
        if columns.iter().any(|c| c.len() != n3) {
            crate::bail!("low-rank columns must have 3N = {n3} entries");
        }
        let (r, m) = (self.rank(), columns.len());
        let sq: Vec<f64> = self.variance.iter().map(|v| v.sqrt()).collect();
        // BᵀD (r × m), from the f32 basis column by column.
        let mut btd = Mat::<f64>::zeros(r, m);
        for k in 0..r {
            let phi = self.phi(k);
            for (j, c) in columns.iter().enumerate() {
                btd[(k, j)] = sq[k] * phi.iter().zip(c).map(|(p, x)| *p as f64 * x).sum::<f64>();
            }
        }
        let mut g = Mat::<f64>::zeros(r + m, r + m);
        for k in 0..r {
            g[(k, k)] = self.variance[k];
            for j in 0..m {
                g[(k, r + j)] = btd[(k, j)];
                g[(r + j, k)] = btd[(k, j)];
            }
        }
        for i in 0..m {
            for j in 0..m {
                g[(r + i, r + j)] = columns[i].iter().zip(&columns[j]).map(|(a, b)| a * b).sum();
            }
        }
        let Ok(evd) = g.self_adjoint_eigen(Side::Lower) else {
            crate::bail!("the joint Gram matrix could not be decomposed");
        };
        let s = evd.S().column_vector();
        let v = evd.U();
        let total = r + m;
        let top = s[total - 1];
        let keep: Vec<usize> = (0..total)
            .rev()
            .filter(|&k| s[k] > 1e-12 * top)
            .take(rank)
            .collect();
        // New basis = Φ·(Λ^½ V₁ S^−½) + D·(V₂ S^−½), in row blocks.
        let w1 = Mat::<f64>::from_fn(r, keep.len(), |i, j| {
            sq[i] * v[(i, keep[j])] / s[keep[j]].sqrt()
        });
        let w2 = Mat::<f64>::from_fn(m, keep.len(), |i, j| {
            v[(r + i, keep[j])] / s[keep[j]].sqrt()
        });
        let mut basis = self.rotate_basis(&w1);
        const ROWS: usize = 4096;
        for r0 in (0..n3).step_by(ROWS) {
            let nr = ROWS.min(n3 - r0);
            let d = Mat::<f64>::from_fn(nr, m, |i, j| columns[j][r0 + i]);
            let add = &d * &w2;
            for k in 0..keep.len() {
                for (i, x) in add.col_as_slice(k).iter().enumerate() {
                    basis[k * n3 + r0 + i] += *x as f32;
                }
            }
        }
        let mut out = self.clone();
        out.basis = basis;
        out.variance = keep.iter().map(|&k| s[k]).collect();
        Ok(out)
    }
}
