//! The colour model from colours with missing data (paper eqs. 22–24), as the Basel pipeline
//! builds it (`ReducedEntryKernel` in basel-face-pipeline's `modelbuilding/ModelBuilding.scala`).
//!
//! - Mean (eq. 22): μᵢ = Σₛ zₛᵢ cₛᵢ / Σₛ zₛᵢ, over the samples that observe vertex i. A vertex no
//!   sample observes gets the prior mean (a skin tone; the original leaves it black).
//! - Covariance (eqs. 23–24): with dₛᵢ = cₛᵢ − μᵢ and mᵢⱼ = Σₛ zₛᵢ zₛⱼ the number of samples that
//!   observe both points, k(xᵢ, xⱼ) = Σₛ zₛᵢ zₛⱼ dₛᵢ dₛⱼᵀ / (mᵢⱼ − 1) where mᵢⱼ ≥ `min_shared`,
//!   and the prior kernel (default 0.1 · Gaussian(σ = 5 mm) per channel, the original's backup
//!   kernel) elsewhere. The blocks are full 3×3: the channels of skin colour vary together.
//!   Departures from the original, both so that complete data gives exactly the PCA of
//!   `model::pca` (which the shape model uses): the normaliser is mᵢⱼ − 1, not mᵢⱼ, and so the
//!   empirical part needs mᵢⱼ ≥ 2 (the original takes any mᵢⱼ > 0); the original's low rank is
//!   Nyström from 500 random points, here it is the engine's pivoted Cholesky of this kernel.
//!
//! The kernel is evaluated on the fly: one column of 3×3 blocks costs O(n·N), so pivoted Cholesky
//! at rank r costs O(r·n·N) time. Memory is the observations (O(n·N)), the per-vertex mean, one
//! kernel column per pivot and the factor (O(r·N)); no N×N matrix exists. This pairwise estimate
//! is not guaranteed positive semi-definite; pivoted Cholesky clamps the residual variances at 0
//! and the eigenbasis keeps positive eigenvalues only.

use super::observations::Observations;
use super::prior::SKIN_TONE;
use crate::error::{Error, Result};
use crate::gp::pivoted_cholesky::{pivoted_cholesky, Covariance, Stop};
use crate::kernel::{feature_matrix, vertex_points, Kernel, M3};
use crate::model::Part;
use rayon::prelude::*;

#[derive(Clone, Debug)]
pub struct Options {
    /// The covariance where too few samples observe both points.
    pub prior: Kernel,
    /// The mean where no sample observes a vertex.
    pub prior_mean: [f64; 3],
    /// Fewest samples observing both points for the empirical covariance (≥ 2).
    pub min_shared: usize,
    /// Keep at most this many components (0: n − 1, as the original).
    pub max_rank: usize,
    /// Stop once this fraction of the kernel's trace is captured (1: up to the rank).
    pub variance: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            prior: 0.1 * Kernel::gaussian(5.0, 1.0),
            prior_mean: SKIN_TONE,
            min_shared: 2,
            max_rank: 0,
            variance: 1.0,
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Report {
    pub samples: usize,
    pub rank: usize,
    /// Fraction of the (sample, vertex) colours that were missing.
    pub missing: f64,
    /// Vertices no sample observes (prior mean and kernel only).
    pub unobserved: usize,
    /// Vertices observed fewer than `min_shared` times (their variance is the prior's).
    pub sparse: usize,
    /// trace of the kernel over the 3N coordinates, and the fraction the model keeps.
    pub total_variance: f64,
    pub captured: f64,
}

/// The kernel of eqs. 23–24 on the reference vertices, from the observations.
struct MissingDataCovariance<'a> {
    obs: &'a Observations,
    mean: Vec<[f64; 3]>,
    prior: &'a Kernel,
    feats: Vec<f64>,
    feat_len: usize,
    min_shared: usize,
}

impl MissingDataCovariance<'_> {
    fn prior_at(&self, i: usize, j: usize) -> M3 {
        let f = |k: usize| &self.feats[k * self.feat_len..(k + 1) * self.feat_len];
        self.prior.eval(f(i), f(j))
    }

    fn centred(&self, s: usize, i: usize) -> [f64; 3] {
        let c = self.obs.raw(s, i);
        let m = self.mean[i];
        [c[0] as f64 - m[0], c[1] as f64 - m[1], c[2] as f64 - m[2]]
    }
}

const CHUNK: usize = 1024;

impl Covariance for MissingDataCovariance<'_> {
    fn n_points(&self) -> usize {
        self.obs.n_points()
    }

    fn is_diagonal(&self) -> bool {
        false
    }

    fn diagonal(&self) -> Vec<M3> {
        (0..self.n_points())
            .into_par_iter()
            .map(|i| {
                let mut acc = [[0.0; 3]; 3];
                let mut m = 0;
                for s in (0..self.obs.n_samples()).filter(|&s| self.obs.is_observed(s, i)) {
                    let d = self.centred(s, i);
                    for a in 0..3 {
                        for b in 0..3 {
                            acc[a][b] += d[a] * d[b];
                        }
                    }
                    m += 1;
                }
                if m < self.min_shared {
                    return self.prior_at(i, i);
                }
                acc.map(|row| row.map(|v| v / (m - 1) as f64))
            })
            .collect()
    }

    fn column(&self, i: usize) -> Result<Vec<f64>> {
        let n = self.n_points();
        let samples: Vec<(usize, [f64; 3])> = (0..self.obs.n_samples())
            .filter(|&s| self.obs.is_observed(s, i))
            .map(|s| (s, self.centred(s, i)))
            .collect();
        let mut out = vec![0.0; 9 * n];
        out.par_chunks_mut(9 * CHUNK)
            .enumerate()
            .for_each(|(ci, chunk)| {
                let r0 = ci * CHUNK;
                let rows = chunk.len() / 9;
                let mut shared = vec![0usize; rows];
                for &(s, w) in &samples {
                    for (q, (blk, m)) in chunk.chunks_exact_mut(9).zip(&mut shared).enumerate() {
                        let j = r0 + q;
                        if self.obs.is_observed(s, j) {
                            let d = self.centred(s, j);
                            for a in 0..3 {
                                for b in 0..3 {
                                    blk[3 * a + b] += d[a] * w[b];
                                }
                            }
                            *m += 1;
                        }
                    }
                }
                for (q, (blk, &m)) in chunk.chunks_exact_mut(9).zip(&shared).enumerate() {
                    if m >= self.min_shared {
                        let inv = 1.0 / (m - 1) as f64;
                        blk.iter_mut().for_each(|v| *v *= inv);
                    } else {
                        let k = self.prior_at(r0 + q, i);
                        for a in 0..3 {
                            blk[3 * a..3 * a + 3].copy_from_slice(&k[a]);
                        }
                    }
                }
            });
        Ok(out)
    }
}

/// The colour part from observations on the reference vertices `points` (mm).
pub fn build(obs: &Observations, points: &[[f64; 3]], opts: &Options) -> Result<(Part, Report)> {
    let (n, np) = (obs.n_samples(), obs.n_points());
    if n == 0 {
        return Err(Error::msg("the colour model has no samples"));
    }
    if n < 2 {
        return Err(Error::msg(format!(
            "the colour model needs at least 2 samples, got {n}"
        )));
    }
    if points.len() != np {
        return Err(Error::msg(format!(
            "the colour samples have {np} vertices, the reference has {}",
            points.len()
        )));
    }
    if opts.min_shared < 2 {
        return Err(Error::config(format!(
            "a covariance needs at least 2 shared samples, min_shared is {}",
            opts.min_shared
        )));
    }
    if !(opts.variance > 0.0 && opts.variance <= 1.0) {
        return Err(Error::config(format!(
            "the variance fraction to keep must be in (0, 1], got {}",
            opts.variance
        )));
    }
    if opts.prior_mean.iter().any(|v| !v.is_finite()) {
        return Err(Error::config(format!(
            "the prior mean colour {:?} is not finite",
            opts.prior_mean
        )));
    }
    opts.prior.validate()?;
    let counts = obs.counts();
    let mean: Vec<[f64; 3]> = (0..np)
        .into_par_iter()
        .map(|i| {
            if counts[i] == 0 {
                return opts.prior_mean;
            }
            let mut acc = [0.0; 3];
            for s in (0..n).filter(|&s| obs.is_observed(s, i)) {
                let c = obs.raw(s, i);
                (0..3).for_each(|a| acc[a] += c[a] as f64);
            }
            acc.map(|v| v / counts[i] as f64)
        })
        .collect();
    let feats = feature_matrix(&opts.prior, &vertex_points(points));
    let cov = MissingDataCovariance {
        obs,
        mean,
        prior: &opts.prior,
        feat_len: opts.prior.feature_len(),
        feats,
        min_shared: opts.min_shared,
    };
    let total: f64 = cov
        .diagonal()
        .iter()
        .map(|k| k[0][0] + k[1][1] + k[2][2])
        .sum();
    let max_rank = match opts.max_rank {
        0 => n - 1,
        r => r,
    };
    let stop = Stop {
        max_rank,
        variance: opts.variance,
    };
    let factor = pivoted_cholesky(&cov, stop, |_| {})?;
    let eig = factor.into_eigen(1e-12);
    let mut variance = eig.variance;
    let mut basis = eig.basis;
    variance.truncate(max_rank);
    basis.truncate(3 * np * variance.len());
    let captured = variance.iter().sum::<f64>() / total;
    let report = Report {
        samples: n,
        rank: variance.len(),
        missing: obs.missing_fraction(),
        unobserved: counts.iter().filter(|&&c| c == 0).count(),
        sparse: counts.iter().filter(|&&c| c < opts.min_shared).count(),
        total_variance: total,
        captured,
    };
    let part = Part {
        mean: cov.mean.into_iter().flatten().collect(),
        basis,
        variance,
        noise_variance: 0.0,
    };
    Ok((part, report))
}
