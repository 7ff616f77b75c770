//! Low-rank Gaussian processes of deformations on a reference mesh (Karhunen–Loève expansion):
//! u(α) = μ + Σᵢ αᵢ √λᵢ φᵢ with α ~ N(0, I), φᵢ orthonormal over the 3N vertex coordinates.
//! Registration and fitting are written against this type and never see the kernel that built it.

pub mod factor;
pub mod file;
pub mod nystrom;
pub mod pivoted_cholesky;
pub mod posterior;
pub mod prior;
pub mod sample;
pub mod sum;

use crate::error::{Error, Result};
use crate::gpu::Backend;
use crate::kernel::matrix::KernelMatrix;
use crate::kernel::{vertex_points, Kernel};
use crate::mesh::TriangleMesh;
use rand::Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

#[derive(Clone, Debug, PartialEq)]
pub struct LowRankGp {
    pub reference: TriangleMesh,
    /// Mean deformation, 3N interleaved.
    pub mean: Vec<f64>,
    /// Orthonormal basis φ, 3N × rank, column-major.
    pub basis: Vec<f32>,
    /// Eigenvalues λ, decreasing (mm²).
    pub variance: Vec<f64>,
    /// Isotropic observation noise variance of the model (statismo's noiseVariance).
    pub noise_variance: f64,
}

/// What a factorisation reports besides the GP.
#[derive(Clone, Debug)]
pub struct BuildReport {
    pub rank: usize,
    /// trace(K) over the 3N coordinates.
    pub total_variance: f64,
    /// Σλ / trace(K).
    pub captured_fraction: f64,
    pub backend: String,
}

impl LowRankGp {
    /// Pivoted Cholesky of `kernel` on the reference vertices, then its eigenbasis.
    pub fn pivoted_cholesky(
        kernel: &Kernel,
        reference: &TriangleMesh,
        stop: pivoted_cholesky::Stop,
        backend: Backend,
        progress: impl FnMut(&pivoted_cholesky::Progress),
    ) -> Result<(Self, BuildReport)> {
        let km = KernelMatrix::new(kernel, &vertex_points(&reference.positions), backend)?;
        let diag_total = trace(&km);
        let factor = pivoted_cholesky::pivoted_cholesky(&km, stop, progress)?;
        let eig = factor.into_eigen(1e-12);
        Self::from_eigen(reference, eig, diag_total, km.backend_name())
    }

    /// Nyström approximation from `inducing` random vertices, truncated to `rank`.
    pub fn nystrom(
        kernel: &Kernel,
        reference: &TriangleMesh,
        inducing: usize,
        rank: usize,
        backend: Backend,
        rng: &mut impl Rng,
    ) -> Result<(Self, BuildReport)> {
        let km = KernelMatrix::new(kernel, &vertex_points(&reference.positions), backend)?;
        let diag_total = trace(&km);
        let factor = nystrom::nystrom(&km, inducing, rng)?;
        let (mut gp, mut report) = Self::from_eigen(
            reference,
            factor.into_eigen(1e-12),
            diag_total,
            km.backend_name(),
        )?;
        gp.truncate(rank);
        report.rank = gp.rank();
        report.captured_fraction = gp.variance.iter().sum::<f64>() / diag_total;
        Ok((gp, report))
    }

    fn from_eigen(
        reference: &TriangleMesh,
        eig: factor::Eigen,
        total: f64,
        backend: String,
    ) -> Result<(Self, BuildReport)> {
        let captured: f64 = eig.variance.iter().sum();
        let gp = LowRankGp {
            reference: reference.clone(),
            mean: vec![0.0; 3 * reference.positions.len()],
            basis: eig.basis,
            variance: eig.variance,
            noise_variance: 0.0,
        };
        let report = BuildReport {
            rank: gp.rank(),
            total_variance: total,
            captured_fraction: if total > 0.0 { captured / total } else { 0.0 },
            backend,
        };
        Ok((gp, report))
    }

    pub fn rank(&self) -> usize {
        self.variance.len()
    }
    pub fn n_points(&self) -> usize {
        self.reference.positions.len()
    }
    pub fn dim(&self) -> usize {
        3 * self.n_points()
    }

    pub fn phi(&self, k: usize) -> &[f32] {
        let n3 = self.dim();
        &self.basis[k * n3..(k + 1) * n3]
    }

    /// Check internal consistency (after reading a file, say).
    pub fn validate(&self) -> Result<()> {
        let n3 = self.dim();
        if self.mean.len() != n3 || self.basis.len() != n3 * self.rank() {
            return Err(Error::msg(format!(
                "model sizes disagree: {} points, mean {}, basis {} for rank {}",
                self.n_points(),
                self.mean.len(),
                self.basis.len(),
                self.rank()
            )));
        }
        if self.variance.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return Err(Error::msg(
                "model variances must be finite and non-negative",
            ));
        }
        Ok(())
    }

    /// u(α) = μ + Σ αᵢ √λᵢ φᵢ.
    pub fn instance(&self, alpha: &[f64]) -> Vec<f64> {
        let w: Vec<f64> = alpha
            .iter()
            .zip(&self.variance)
            .map(|(a, l)| a * l.sqrt())
            .collect();
        let n3 = self.dim();
        let mut out = self.mean.clone();
        out.par_chunks_mut(4096)
            .enumerate()
            .for_each(|(ci, chunk)| {
                let r0 = ci * 4096;
                for (k, wk) in w.iter().enumerate() {
                    if *wk == 0.0 {
                        continue;
                    }
                    let col = &self.basis[k * n3 + r0..k * n3 + r0 + chunk.len()];
                    for (o, p) in chunk.iter_mut().zip(col) {
                        *o += wk * *p as f64;
                    }
                }
            });
        out
    }

    /// Reference positions moved by the deformation u.
    pub fn warp(&self, u: &[f64]) -> TriangleMesh {
        let mut m = self.reference.clone();
        for (i, p) in m.positions.iter_mut().enumerate() {
            for a in 0..3 {
                p[a] += u[3 * i + a];
            }
        }
        m
    }

    pub fn sample(&self, rng: &mut impl Rng) -> Vec<f64> {
        let alpha: Vec<f64> = (0..self.rank())
            .map(|_| rng.sample(StandardNormal))
            .collect();
        self.instance(&alpha)
    }

    /// Coefficients of the model instance closest to deformation u: αᵢ = φᵢᵀ(u − μ)/√λᵢ.
    pub fn coefficients(&self, u: &[f64]) -> Vec<f64> {
        let d: Vec<f64> = u.iter().zip(&self.mean).map(|(a, b)| a - b).collect();
        (0..self.rank())
            .into_par_iter()
            .map(|k| {
                let dot: f64 = self.phi(k).iter().zip(&d).map(|(p, x)| *p as f64 * x).sum();
                if self.variance[k] > 0.0 {
                    dot / self.variance[k].sqrt()
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// The model instance closest to u.
    pub fn project(&self, u: &[f64]) -> Vec<f64> {
        self.instance(&self.coefficients(u))
    }

    /// log N(α; 0, I) of the coefficients, the density scalismo's low-rank GP reports.
    pub fn logpdf(&self, alpha: &[f64]) -> f64 {
        let q: f64 = alpha.iter().map(|a| a * a).sum();
        -0.5 * q - 0.5 * alpha.len() as f64 * (2.0 * std::f64::consts::PI).ln()
    }

    /// Per-vertex marginal variance of each coordinate: Σᵢ λᵢ φᵢ(v)².
    pub fn marginal_variance(&self) -> Vec<[f64; 3]> {
        let mut out = vec![[0.0; 3]; self.n_points()];
        for k in 0..self.rank() {
            let l = self.variance[k];
            for (o, c) in out.iter_mut().zip(self.phi(k).chunks_exact(3)) {
                for a in 0..3 {
                    o[a] += l * (c[a] as f64).powi(2);
                }
            }
        }
        out
    }

    /// Keep the leading `r` components.
    pub fn truncate(&mut self, r: usize) {
        let r = r.min(self.rank());
        self.variance.truncate(r);
        self.basis.truncate(r * self.dim());
    }
}

pub use pivoted_cholesky::Stop;

/// Total prior variance: the trace of the 3N × 3N kernel matrix.
fn trace(km: &KernelMatrix) -> f64 {
    km.diagonal()
        .iter()
        .map(|m| m[0][0] + m[1][1] + m[2][2])
        .sum()
}
