//! PCA of training shapes (or colours, or expression differences) by the Gram matrix: with n
//! samples of dimension d = 3N and n ≪ d, the n × n matrix YᵀY of the centred data has the same
//! non-zero eigenvalues as the d × d covariance, and its eigenvectors v give the principal
//! directions u = Y·v/√μ. Memory stays O(n·d): the data, the basis and an n × n matrix.
//!
//! Variances are those of the sample covariance with the unbiased 1/(n − 1). The noise of
//! probabilistic PCA (Tipping & Bishop 1999) is the maximum-likelihood σ² = mean of the d − q
//! discarded eigenvalues (most are zero), and the kept variances are λ − σ², as statismo's
//! builder stores them; a fixed σ² can be given instead.

use super::Part;
use crate::error::{Error, Result};
use faer::{Mat, Side};
use serde::Serialize;

/// Which noise variance the model gets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Noise {
    /// Probabilistic PCA's maximum-likelihood σ² from the discarded variance.
    Ppca,
    /// This σ² (units², ≥ 0).
    Fixed(f64),
}

#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// Keep at most this many components (0: every one the data has, n − 1).
    pub max_rank: usize,
    /// Keep the fewest components that capture this fraction of the total variance (1: all).
    pub variance: f64,
    pub noise: Noise,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_rank: 0,
            variance: 1.0,
            noise: Noise::Ppca,
        }
    }
}

/// What the PCA found, for the model's metadata and the compactness curve.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub samples: usize,
    /// Every non-zero eigenvalue of the sample covariance, decreasing (at most n − 1).
    pub eigenvalues: Vec<f64>,
    /// Their sum: the total variance of the training data.
    pub total_variance: f64,
    pub kept: usize,
    /// Fraction of the total variance the kept components capture.
    pub captured: f64,
    pub noise_variance: f64,
}

/// PCA of the columns of `data` (d × n, one sample per column), which it consumes (centred in
/// place, so no second copy of the data exists).
pub fn pca(mut data: Mat<f64>, opts: &Options) -> Result<(Part, Report)> {
    let (d, n) = (data.nrows(), data.ncols());
    if n < 2 {
        return Err(Error::msg(format!("PCA needs at least 2 samples, got {n}")));
    }
    if !(opts.variance > 0.0 && opts.variance <= 1.0) {
        return Err(Error::msg(format!(
            "the variance fraction to keep must be in (0, 1], got {}",
            opts.variance
        )));
    }
    if let Noise::Fixed(s) = opts.noise {
        if !(s.is_finite() && s >= 0.0) {
            return Err(Error::msg(format!(
                "the noise variance must be finite and ≥ 0, got {s}"
            )));
        }
    }
    let mut mean = vec![0.0; d];
    for j in 0..n {
        for (m, x) in mean.iter_mut().zip(data.col_as_slice(j)) {
            *m += x;
        }
    }
    mean.iter_mut().for_each(|m| *m /= n as f64);
    for j in 0..n {
        for (x, m) in data.col_as_slice_mut(j).iter_mut().zip(&mean) {
            *x -= m;
        }
    }
    if let Some(j) = (0..n).find(|&j| data.col_as_slice(j).iter().any(|x| !x.is_finite())) {
        return Err(Error::msg(format!("sample {j} has a non-finite value")));
    }
    let (mut values, vectors) = gram_eigen(&data)?;
    // The centred data has rank ≤ n − 1 (the mean is its null direction).
    values.truncate(n - 1);
    let scale = 1.0 / (n - 1) as f64;
    let eigenvalues: Vec<f64> = values.iter().map(|&v| v * scale).collect();
    let total: f64 = eigenvalues.iter().sum();
    if eigenvalues.is_empty() {
        return Err(Error::msg(format!(
            "the {n} samples are identical: there is no variance to model"
        )));
    }
    let mut q = eigenvalues.len();
    if opts.max_rank > 0 {
        q = q.min(opts.max_rank);
    }
    if opts.variance < 1.0 {
        let mut acc = 0.0;
        let k = eigenvalues
            .iter()
            .position(|l| {
                acc += l;
                acc >= opts.variance * total
            })
            .map_or(eigenvalues.len(), |k| k + 1);
        q = q.min(k);
    }
    let noise = match opts.noise {
        Noise::Fixed(s) => s,
        // max(0): an empty sum is −0.0, which files and listings would show as "-0".
        Noise::Ppca if d > q => (eigenvalues[q..].iter().sum::<f64>() / (d - q) as f64).max(0.0),
        Noise::Ppca => 0.0,
    };
    let basis = directions(data, &values, &vectors, q);
    let variance: Vec<f64> = eigenvalues[..q]
        .iter()
        .map(|l| (l - noise).max(0.0))
        .collect();
    let captured = eigenvalues[..q].iter().sum::<f64>() / total;
    Ok((
        Part {
            mean,
            basis,
            variance,
            noise_variance: noise,
        },
        Report {
            samples: n,
            eigenvalues,
            total_variance: total,
            kept: q,
            captured,
            noise_variance: noise,
        },
    ))
}

/// The eigenpairs of the Gram matrix dataᵀ·data of the columns of `data` (d × n), eigenvalues
/// decreasing, those above 1e-12 of the largest (round-off leaves a null direction at ~1e-16 of
/// the top), and their eigenvectors as the columns of an n × m matrix in the same order.
pub fn gram_eigen(data: &Mat<f64>) -> Result<(Vec<f64>, Mat<f64>)> {
    let n = data.ncols();
    let gram = data.transpose() * data;
    let evd = gram.self_adjoint_eigen(Side::Lower).map_err(|e| {
        Error::msg(format!(
            "eigendecomposition of the Gram matrix failed: {e:?}"
        ))
    })?;
    let s = evd.S().column_vector();
    // faer sorts eigenvalues increasing.
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| s[b].total_cmp(&s[a]));
    let top = order.first().map_or(0.0, |&k| s[k].max(0.0));
    order.retain(|&k| s[k] > 1e-12 * top);
    let u = evd.U();
    let vectors = Mat::<f64>::from_fn(n, order.len(), |r, c| u[(r, order[c])]);
    Ok((order.iter().map(|&k| s[k]).collect(), vectors))
}

/// The unit directions data·v/√μ of the first `q` eigenpairs of [`gram_eigen`], as a column-major
/// d × q basis. Consumes `data`, so that it is gone before the basis is made.
pub fn directions(data: Mat<f64>, values: &[f64], vectors: &Mat<f64>, q: usize) -> Vec<f32> {
    let (d, n) = (data.nrows(), data.ncols());
    let mut vq = Mat::<f64>::zeros(n, q);
    for c in 0..q {
        let inv = 1.0 / values[c].sqrt();
        for r in 0..n {
            vq[(r, c)] = vectors[(r, c)] * inv;
        }
    }
    let u = &data * &vq;
    drop(data);
    let mut basis = vec![0f32; d * q];
    for c in 0..q {
        for (b, x) in basis[c * d..(c + 1) * d].iter_mut().zip(u.col_as_slice(c)) {
            *b = *x as f32;
        }
    }
    basis
}

/// Principal angles (degrees, increasing) between the spans of the first `k` columns of two
/// orthonormal bases of the same dimension: arccos of the singular values of U₁ᵀU₂.
pub fn principal_angles(a: &Part, b: &Part, k: usize) -> Vec<f64> {
    assert_eq!(
        a.dim(),
        b.dim(),
        "principal angles of bases of different dimension"
    );
    let k = k.min(a.rank()).min(b.rank());
    let cols = |p: &Part| Mat::<f64>::from_fn(p.dim(), k, |r, c| p.column(c)[r] as f64);
    angles(cols(a).as_ref(), cols(b).as_ref(), k)
}

/// `principal_angles` of the first `k` columns of two orthonormal matrices.
pub fn angles(a: faer::MatRef<f64>, b: faer::MatRef<f64>, k: usize) -> Vec<f64> {
    let k = k.min(a.ncols()).min(b.ncols());
    let m = a.subcols(0, k).transpose() * b.subcols(0, k);
    let Ok(sv) = m.singular_values() else {
        return vec![f64::NAN; k];
    };
    let mut angles: Vec<f64> = sv
        .iter()
        .map(|c| c.clamp(-1.0, 1.0).acos().to_degrees())
        .collect();
    angles.sort_by(f64::total_cmp);
    angles
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;

    /// A random orthonormal d × r basis (Gram–Schmidt of Gaussian columns).
    fn orthonormal(d: usize, r: usize, rng: &mut impl Rng) -> Vec<f32> {
        let mut cols: Vec<Vec<f64>> = Vec::new();
        while cols.len() < r {
            let mut v: Vec<f64> = (0..d).map(|_| rng.sample(StandardNormal)).collect();
            for _ in 0..2 {
                for c in &cols {
                    let p: f64 = c.iter().zip(&v).map(|(a, b)| a * b).sum();
                    v.iter_mut().zip(c).for_each(|(x, y)| *x -= p * y);
                }
            }
            let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            cols.push(v.iter().map(|x| x / n).collect());
        }
        cols.into_iter().flatten().map(|x| x as f32).collect()
    }

    fn known(d: usize, variance: Vec<f64>, seed: u64) -> Part {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let r = variance.len();
        Part {
            mean: (0..d).map(|i| (i as f64 * 0.37).sin() * 10.0).collect(),
            basis: orthonormal(d, r, &mut rng),
            variance,
            noise_variance: 0.0,
        }
    }

    /// n samples of `m` whose coefficients have exactly zero mean and identity covariance.
    fn whitened_samples(m: &Part, n: usize, seed: u64) -> Mat<f64> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let r = m.rank();
        // Columns of A (n × r): centred, orthogonal, norm √(n − 1), so AᵀA/(n − 1) = I.
        let mut a: Vec<Vec<f64>> = Vec::new();
        while a.len() < r {
            let mut v: Vec<f64> = (0..n).map(|_| rng.sample(StandardNormal)).collect();
            for _ in 0..2 {
                let mu = v.iter().sum::<f64>() / n as f64;
                v.iter_mut().for_each(|x| *x -= mu);
                for c in &a {
                    let p: f64 = c.iter().zip(&v).map(|(x, y)| x * y).sum::<f64>() / (n - 1) as f64;
                    v.iter_mut().zip(c).for_each(|(x, y)| *x -= p * y);
                }
            }
            let norm = (v.iter().map(|x| x * x).sum::<f64>() / (n - 1) as f64).sqrt();
            a.push(v.iter().map(|x| x / norm).collect());
        }
        let mut data = Mat::<f64>::zeros(m.dim(), n);
        for j in 0..n {
            let alpha: Vec<f64> = a.iter().map(|c| c[j]).collect();
            data.col_as_slice_mut(j)
                .copy_from_slice(&m.instance(&alpha));
        }
        data
    }

    #[test]
    fn recovers_a_model_from_samples_with_its_exact_covariance() {
        let m = known(600, (0..12).map(|k| 100.0 * 0.7f64.powi(k)).collect(), 1);
        let (p, r) = pca(whitened_samples(&m, 200, 2), &Options::default()).unwrap();
        assert_eq!(r.kept, 12);
        for (a, b) in p.variance.iter().zip(&m.variance) {
            // The known basis is stored in f32, so it is orthonormal to ~1e-7 only.
            assert!((a - b).abs() < 1e-6 * b, "variance {a} vs {b}");
        }
        assert!(r.noise_variance.abs() < 1e-6, "{}", r.noise_variance);
        let angles = principal_angles(&p, &m, 12);
        // arccos near 1 magnifies the f32 rounding of the bases: 1e-8 in a cosine is 0.008°.
        assert!(angles.iter().all(|&a| a < 0.05), "{angles:?}");
        for (a, b) in p.mean.iter().zip(&m.mean) {
            assert!((a - b).abs() < 1e-6);
        }
    }

    #[test]
    fn recovers_a_known_model_from_200_random_samples() {
        // Issue 11: leading 10 components within 1°, variances within what 200 samples allow.
        // The leading ten are well separated from the tail, as a face's identity modes are from
        // registration noise, so their span is determined; each variance has the relative
        // sampling error √(2/(n − 1)) ≈ 10%, so it is checked against three of those.
        let mut variance: Vec<f64> = (0..10).map(|k| 100.0 * 0.9f64.powi(k)).collect();
        variance.extend((0..20).map(|k| 0.05 * 0.9f64.powi(k)));
        let m = known(900, variance, 3);
        let mut rng = rand::rngs::StdRng::seed_from_u64(4);
        let n = 200;
        let mut data = Mat::<f64>::zeros(m.dim(), n);
        for j in 0..n {
            let alpha: Vec<f64> = (0..m.rank()).map(|_| rng.sample(StandardNormal)).collect();
            data.col_as_slice_mut(j)
                .copy_from_slice(&m.instance(&alpha));
        }
        let (p, _) = pca(data, &Options::default()).unwrap();
        let angles = principal_angles(&p, &m, 10);
        eprintln!("principal angles of the leading 10 (°): {angles:.3?}");
        assert!(angles[9] < 1.0, "{angles:?}");
        let total: (f64, f64) = (p.variance[..10].iter().sum(), m.variance[..10].iter().sum());
        assert!((total.0 / total.1 - 1.0).abs() < 3.0 * (2.0 / (10.0 * 199.0f64)).sqrt());
        for (a, b) in p.variance.iter().zip(&m.variance).take(10) {
            assert!(
                (a / b - 1.0).abs() < 3.0 * (2.0 / 199.0f64).sqrt(),
                "{a} vs {b}"
            );
        }
    }

    #[test]
    fn truncates_by_rank_and_by_variance_and_estimates_the_noise() {
        let m = known(300, vec![50.0, 20.0, 10.0, 5.0, 1.0], 5);
        let data = whitened_samples(&m, 40, 6);
        let (p, r) = pca(
            data.clone(),
            &Options {
                max_rank: 3,
                ..Options::default()
            },
        )
        .unwrap();
        assert_eq!((p.rank(), r.kept, r.eigenvalues.len()), (3, 3, 5));
        // PPCA: the discarded 5 + 1 spread over the 297 discarded dimensions.
        let s2 = 6.0 / 297.0;
        assert!((r.noise_variance - s2).abs() < 1e-6 * s2);
        assert!((p.variance[0] - (50.0 - s2)).abs() < 1e-6 * 50.0);
        let (p, r) = pca(
            data.clone(),
            &Options {
                variance: 0.9,
                noise: Noise::Fixed(0.0),
                ..Options::default()
            },
        )
        .unwrap();
        // 50 + 20 + 10 = 80 of 86 is 93%: three components reach 90%, two (81%) do not.
        assert_eq!(p.rank(), 3);
        assert!((r.captured - 80.0 / 86.0).abs() < 1e-6);
        assert!(pca(Mat::zeros(10, 1), &Options::default()).is_err());
        assert!(pca(Mat::zeros(10, 5), &Options::default()).is_err());
    }
}
