//! The one matrix product under every CONV_2D: `C = clamp(A·B + bias)` for a block of output
//! pixels (rows of A, one im2col patch each) against pre-packed weights. B is packed once, at
//! model load, into panels of [`NR`] output channels (`[panel][k][NR]`, zero-padded), so the
//! inner loop streams one panel from L1 while a 4×16 block of accumulators stays in registers.
//! On x86-64 with AVX2 and FMA (detected at run time) the same code is compiled with those
//! features; elsewhere it runs as plain multiply-adds.

use super::simd::{simd_fn, Madd};

/// Output channels per packed panel.
pub const NR: usize = 16;
/// Rows (output pixels) per register block.
const MR: usize = 4;

/// Weights `[k][n]` packed into panels of `NR` columns, with a bias per column.
#[derive(Clone, Debug)]
pub struct Packed {
    pub k: usize,
    pub n: usize,
    /// `[panel][k][NR]`, zeros past column `n`.
    data: Vec<f32>,
    /// `panels·NR` biases, zeros past column `n`.
    bias: Vec<f32>,
}

impl Packed {
    /// Packs `w(kk, j)` for `kk < k`, `j < n`.
    pub fn new(k: usize, n: usize, w: impl Fn(usize, usize) -> f32, bias: Option<&[f32]>) -> Self {
        let panels = n.div_ceil(NR);
        let mut data = vec![0.0; panels * k * NR];
        for p in 0..panels {
            for kk in 0..k {
                for c in 0..NR {
                    let j = p * NR + c;
                    if j < n {
                        data[(p * k + kk) * NR + c] = w(kk, j);
                    }
                }
            }
        }
        let mut b = vec![0.0; panels * NR];
        if let Some(bias) = bias {
            b[..n].copy_from_slice(&bias[..n]);
        }
        Packed {
            k,
            n,
            data,
            bias: b,
        }
    }
}

simd_fn!(
    /// `c[i·n + j] = clamp(Σ_kk a[i·lda + kk]·w[kk][j] + bias[j])` for `i < m`, `j < n`.
    pub fn matmul => matmul_with(a: &[f32], lda: usize, m: usize, w: &Packed, c: &mut [f32], lo: f32, hi: f32)
);

#[inline(always)]
fn matmul_with<F: Madd>(
    a: &[f32],
    lda: usize,
    m: usize,
    w: &Packed,
    c: &mut [f32],
    lo: f32,
    hi: f32,
) {
    assert!(lda >= w.k && (m == 0 || a.len() >= (m - 1) * lda + w.k));
    assert!(c.len() >= m * w.n);
    let (k, n) = (w.k, w.n);
    for p in 0..n.div_ceil(NR) {
        let panel = &w.data[p * k * NR..(p + 1) * k * NR];
        let bias: &[f32; NR] = w.bias[p * NR..(p + 1) * NR].try_into().unwrap();
        let cols = NR.min(n - p * NR);
        let mut i = 0;
        while i + MR <= m {
            let acc = block::<F, MR>(a, lda, i, k, panel, bias);
            store(&acc, c, i, n, p * NR, cols, lo, hi);
            i += MR;
        }
        while i < m {
            let acc = block::<F, 1>(a, lda, i, k, panel, bias);
            store(&acc, c, i, n, p * NR, cols, lo, hi);
            i += 1;
        }
    }
}

/// `R` rows from `i` against one panel.
#[inline(always)]
fn block<F: Madd, const R: usize>(
    a: &[f32],
    lda: usize,
    i: usize,
    k: usize,
    panel: &[f32],
    bias: &[f32; NR],
) -> [[f32; NR]; R] {
    let mut acc = [*bias; R];
    let rows: [&[f32]; R] = std::array::from_fn(|r| &a[(i + r) * lda..(i + r) * lda + k]);
    for (kk, b) in panel.chunks_exact(NR).enumerate().take(k) {
        let b: &[f32; NR] = b.try_into().unwrap();
        for r in 0..R {
            let x = rows[r][kk];
            for j in 0..NR {
                acc[r][j] = F::madd(x, b[j], acc[r][j]);
            }
        }
    }
    acc
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn store<const R: usize>(
    acc: &[[f32; NR]; R],
    c: &mut [f32],
    i: usize,
    n: usize,
    j0: usize,
    cols: usize,
    lo: f32,
    hi: f32,
) {
    for r in 0..R {
        let row = &mut c[(i + r) * n + j0..(i + r) * n + j0 + cols];
        for (o, v) in row.iter_mut().zip(&acc[r]) {
            *o = v.max(lo).min(hi);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_naive_product_for_ragged_sizes() {
        for &(m, k, n) in &[(1, 1, 1), (5, 3, 17), (9, 27, 24), (4, 16, 16), (7, 40, 33)] {
            let lda = k + 2;
            let a: Vec<f32> = (0..m * lda).map(|i| ((i * 7) % 11) as f32 - 5.0).collect();
            let w = |kk: usize, j: usize| ((kk * 3 + j * 5) % 7) as f32 - 3.0;
            let bias: Vec<f32> = (0..n).map(|j| j as f32 * 0.5).collect();
            let packed = Packed::new(k, n, w, Some(&bias));
            let mut c = vec![f32::NAN; m * n];
            matmul(&a, lda, m, &packed, &mut c, -20.0, f32::INFINITY);
            for i in 0..m {
                for j in 0..n {
                    let want: f32 =
                        (0..k).map(|kk| a[i * lda + kk] * w(kk, j)).sum::<f32>() + bias[j];
                    assert_eq!(
                        c[i * n + j],
                        want.max(-20.0),
                        "m {m} k {k} n {n} at {i},{j}"
                    );
                }
            }
        }
    }
}
