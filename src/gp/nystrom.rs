//! Nyström approximation: the kernel restricted to m inducing vertices, extended to all vertices,
//! K ≈ K_nm K_mm⁻¹ K_mn = L Lᵀ with L = K_nm U Σ^−½ from K_mm = U Σ Uᵀ.

use super::factor::{Column, Factor};
use crate::error::Result;
use crate::kernel::matrix::KernelMatrix;
use faer::{Mat, Side};
use rand::seq::index::sample;
use rand::Rng;

/// Factor from `m` inducing vertices drawn uniformly without replacement.
pub fn nystrom(km: &KernelMatrix, m: usize, rng: &mut impl Rng) -> Result<Factor> {
    let n = km.n_points();
    let m = m.min(n);
    let mut idx: Vec<u32> = sample(rng, n, m).into_iter().map(|i| i as u32).collect();
    idx.sort_unstable();
    let diagonal = km.kernel().is_diagonal();
    // Column blocks of K_nm, a few inducing points at a time to bound the memory of one block.
    let mut knm: Vec<Vec<f64>> = vec![Vec::new(); m]; // per inducing point: 9N block
    for chunk in idx.chunks(16).enumerate() {
        let (ci, pts) = chunk;
        let block = km.block(0, n, pts)?;
        for (j, _) in pts.iter().enumerate() {
            knm[ci * 16 + j] = block[j * n * 9..(j + 1) * n * 9].to_vec();
        }
    }
    let groups: Vec<Option<u8>> = if diagonal {
        vec![Some(0), Some(1), Some(2)]
    } else {
        vec![None]
    };
    let mut factor = Factor {
        n_points: n,
        cols: Vec::new(),
    };
    for comp in groups {
        // Rows/cols of this group: (vertex, coordinate) pairs.
        let coords: Vec<usize> = match comp {
            Some(c) => vec![c as usize],
            None => vec![0, 1, 2],
        };
        let len = n * coords.len();
        let mm = m * coords.len();
        let entry = |row_v: usize, row_a: usize, col_j: usize, col_b: usize| {
            knm[col_j][row_v * 9 + 3 * row_a + col_b]
        };
        let k_nm = Mat::<f64>::from_fn(len, mm, |i, j| {
            let (v, a) = (i / coords.len(), coords[i % coords.len()]);
            let (jj, b) = (j / coords.len(), coords[j % coords.len()]);
            entry(v, a, jj, b)
        });
        let k_mm = Mat::<f64>::from_fn(mm, mm, |i, j| {
            let (vi, a) = (idx[i / coords.len()] as usize, coords[i % coords.len()]);
            let (jj, b) = (j / coords.len(), coords[j % coords.len()]);
            entry(vi, a, jj, b)
        });
        let Ok(evd) = k_mm.self_adjoint_eigen(Side::Lower) else {
            crate::bail!("the Nyström kernel matrix could not be decomposed");
        };
        let s = evd.S().column_vector();
        let top = (0..mm).map(|k| s[k]).fold(0.0, f64::max);
        let keep: Vec<usize> = (0..mm).filter(|&k| s[k] > 1e-10 * top).collect();
        let u = Mat::<f64>::from_fn(mm, keep.len(), |i, j| {
            evd.U()[(i, keep[j])] / s[keep[j]].sqrt()
        });
        let l = &k_nm * &u;
        for j in 0..keep.len() {
            factor.cols.push(Column {
                comp,
                data: l.col_as_slice(j).to_vec(),
            });
        }
    }
    Ok(factor)
}
