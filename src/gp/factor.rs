//! A low-rank factor L with K ≈ L·Lᵀ of a 3N×3N kernel matrix, and the step every factorisation
//! (pivoted Cholesky, Nyström) ends with: the eigenbasis of L·Lᵀ from the small Gram matrix LᵀL.
//!
//! Columns of a diagonal kernel's factor live in one coordinate only (the matrix splits into three
//! N×N blocks), so they are stored as N-vectors tagged with their coordinate: a third of the memory
//! and of the work, and the eigenvectors stay in one coordinate too.

use faer::{Mat, Side};

#[derive(Clone, Debug)]
pub struct Column {
    /// Some(c): the column is zero outside coordinate c and `data` has N entries; None: 3N entries.
    pub comp: Option<u8>,
    pub data: Vec<f64>,
}

impl Column {
    /// Entry at row 3·i + a of the 3N vector.
    pub fn at(&self, i: usize, a: usize) -> f64 {
        match self.comp {
            Some(c) if c as usize == a => self.data[i],
            Some(_) => 0.0,
            None => self.data[3 * i + a],
        }
    }
}

#[derive(Clone, Debug, Default)]
pub struct Factor {
    pub n_points: usize,
    pub cols: Vec<Column>,
}

/// Orthonormal eigenbasis (3N × r, column-major f32) and eigenvalues (decreasing) of L·Lᵀ.
pub struct Eigen {
    pub basis: Vec<f32>,
    pub variance: Vec<f64>,
}

impl Factor {
    pub fn rank(&self) -> usize {
        self.cols.len()
    }

    /// trace(L·Lᵀ): the variance the factor captures.
    pub fn captured(&self) -> f64 {
        self.cols
            .iter()
            .map(|c| c.data.iter().map(|v| v * v).sum::<f64>())
            .sum()
    }

    /// Eigen-decompose L·Lᵀ, keeping eigenvalues above `rel_tol` times the largest. Consumes the
    /// factor group by group so its memory is released as the basis fills.
    pub fn into_eigen(self, rel_tol: f64) -> Eigen {
        let n3 = 3 * self.n_points;
        let mut groups: Vec<(Option<u8>, Vec<Column>)> = Vec::new();
        for col in self.cols {
            match groups.iter_mut().find(|(c, _)| *c == col.comp) {
                Some((_, g)) => g.push(col),
                None => groups.push((col.comp, vec![col])),
            }
        }
        // Per group: vectors (in the group's own length) and values.
        let mut pairs: Vec<(f64, Option<u8>, Vec<f64>)> = Vec::new();
        for (comp, cols) in groups {
            let len = cols[0].data.len();
            let r = cols.len();
            let mut l = Mat::<f64>::zeros(len, r);
            for (j, c) in cols.into_iter().enumerate() {
                l.col_as_slice_mut(j).copy_from_slice(&c.data);
            }
            let gram = l.transpose() * &l;
            let Ok(evd) = gram.self_adjoint_eigen(Side::Lower) else {
                continue; // a Gram matrix of finite columns always decomposes; NaNs are caught earlier
            };
            let s = evd.S().column_vector();
            let v = evd.U();
            let phi = &l * v;
            for k in 0..r {
                let lam = s[k];
                if lam > 0.0 {
                    let inv = 1.0 / lam.sqrt();
                    pairs.push((
                        lam,
                        comp,
                        phi.col_as_slice(k).iter().map(|x| x * inv).collect(),
                    ));
                }
            }
        }
        pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
        let top = pairs.first().map_or(0.0, |p| p.0);
        pairs.retain(|p| p.0 > rel_tol * top);
        let mut basis = vec![0f32; n3 * pairs.len()];
        let mut variance = Vec::with_capacity(pairs.len());
        for (k, (lam, comp, vec)) in pairs.into_iter().enumerate() {
            let dst = &mut basis[k * n3..(k + 1) * n3];
            match comp {
                Some(c) => {
                    for (i, v) in vec.iter().enumerate() {
                        dst[3 * i + c as usize] = *v as f32;
                    }
                }
                None => {
                    for (d, v) in dst.iter_mut().zip(&vec) {
                        *d = *v as f32;
                    }
                }
            }
            variance.push(lam);
        }
        Eigen { basis, variance }
    }
}
