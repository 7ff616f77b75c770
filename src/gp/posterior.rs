//! Posterior of a low-rank GP given noisy observations of the deformation at points on the
//! reference (paper eq. 20), itself a low-rank GP on the same basis.
//!
//! With Q the rows of Φ·Λ^½ at the observed points and Σ the noise, the coefficient posterior is
//! N(Qᵀ(QQᵀ + Σ)⁻¹(y − μ_L), I − Qᵀ(QQᵀ + Σ)⁻¹Q). This observation-space form stays well
//! conditioned as the noise goes to zero, where the posterior interpolates the landmarks.

use super::LowRankGp;
use crate::error::{Error, Result};
use crate::kernel::M3;
use faer::linalg::solvers::{Llt, Solve};
use faer::{Mat, Side};

/// An observed deformation at a point of the reference surface, given as a barycentric
/// combination of vertices.
#[derive(Clone, Debug)]
pub struct Observation {
    pub at: Vec<(u32, f64)>,
    pub value: [f64; 3],
    /// Noise covariance (mm²), positive definite.
    pub noise: M3,
}

pub fn isotropic(var: f64) -> M3 {
    [[var, 0.0, 0.0], [0.0, var, 0.0], [0.0, 0.0, var]]
}

/// The posterior over the coefficients, α = α̂ + L·β with β ~ N(0, I): the same model without
/// rotating its basis, which is what registration needs at every level. L = (I − AAᵀ)^½ with
/// A = Qᵀ C⁻ᵀ (K_L = CCᵀ); from the thin SVD A = UΣVᵀ, L = I − U·diag(1 − √(1 − σ²))·Uᵀ.
#[derive(Clone, Debug)]
pub struct CoefficientPosterior {
    pub mean: Vec<f64>,
    u: Mat<f64>,
    c: Vec<f64>,
}

impl CoefficientPosterior {
    /// The prior itself: α = β.
    pub fn identity(rank: usize) -> Self {
        CoefficientPosterior {
            mean: vec![0.0; rank],
            u: Mat::zeros(rank, 0),
            c: Vec::new(),
        }
    }

    fn apply_l(&self, v: &[f64]) -> Vec<f64> {
        let mut out = v.to_vec();
        for j in 0..self.c.len() {
            let p: f64 = (0..v.len()).map(|i| self.u[(i, j)] * v[i]).sum::<f64>() * self.c[j];
            for (i, o) in out.iter_mut().enumerate() {
                *o -= p * self.u[(i, j)];
            }
        }
        out
    }

    /// α for β.
    pub fn alpha(&self, beta: &[f64]) -> Vec<f64> {
        self.apply_l(beta)
            .iter()
            .zip(&self.mean)
            .map(|(a, m)| a + m)
            .collect()
    }

    /// ∂f/∂β from ∂f/∂α (L is symmetric).
    pub fn pull_back(&self, grad_alpha: &[f64]) -> Vec<f64> {
        self.apply_l(grad_alpha)
    }

    /// X·L for a matrix X with one column per coefficient: `pull_back` of each of its rows, as
    /// two products with U (L = I − U·diag(c)·Uᵀ) instead of r products with L.
    pub fn times_l(&self, x: &Mat<f64>) -> Mat<f64> {
        let mut xu = x * &self.u;
        for (j, c) in self.c.iter().enumerate() {
            for i in 0..xu.nrows() {
                xu[(i, j)] *= c;
            }
        }
        x - xu * self.u.transpose()
    }

    /// β whose α is closest to `alpha` (exact where L is invertible).
    pub fn beta_for(&self, alpha: &[f64]) -> Vec<f64> {
        let mut d: Vec<f64> = alpha.iter().zip(&self.mean).map(|(a, m)| a - m).collect();
        // L⁻¹ = I − U·diag(1 − 1/√(1 − σ²))·Uᵀ, capped where σ → 1 (directions pinned exactly).
        for j in 0..self.c.len() {
            let s = 1.0 - self.c[j];
            let inv = if s > 1e-6 { 1.0 - 1.0 / s } else { 1.0 - 1e6 };
            let p: f64 = (0..d.len()).map(|i| self.u[(i, j)] * d[i]).sum::<f64>() * inv;
            for i in 0..d.len() {
                d[i] -= p * self.u[(i, j)];
            }
        }
        d
    }
}

impl LowRankGp {
    /// The mean deformation at the observations (3L), without Q.
    fn mean_at(&self, obs: &[Observation]) -> Vec<f64> {
        let mut mu = vec![0.0; 3 * obs.len()];
        for (l, o) in obs.iter().enumerate() {
            for &(v, w) in &o.at {
                for a in 0..3 {
                    mu[3 * l + a] += w * self.mean.get(3 * v as usize + a).copied().unwrap_or(0.0);
                }
            }
        }
        mu
    }

    /// Q (3L × r) and the prior mean at the observations.
    fn at_observations(&self, obs: &[Observation]) -> (Mat<f64>, Vec<f64>) {
        let r = self.rank();
        let n3 = self.dim();
        let mut q = Mat::<f64>::zeros(3 * obs.len(), r);
        let mut mu = vec![0.0; 3 * obs.len()];
        for (l, o) in obs.iter().enumerate() {
            for &(v, w) in &o.at {
                for a in 0..3 {
                    let row = 3 * v as usize + a;
                    mu[3 * l + a] += w * self.mean[row];
                    for k in 0..r {
                        q[(3 * l + a, k)] +=
                            w * self.basis[k * n3 + row] as f64 * self.variance[k].sqrt();
                    }
                }
            }
        }
        (q, mu)
    }

    /// The observations as a least-squares term in the coefficients: W (3L × r) and b with
    /// ‖Wα − b‖² = Σₗ (uₗ(α) − yₗ)ᵀ Σₗ⁻¹ (uₗ(α) − yₗ), i.e. Q and the residual of the prior mean,
    /// whitened by each observation's noise.
    pub fn whitened_observations(&self, obs: &[Observation]) -> Result<(Mat<f64>, Vec<f64>)> {
        self.check_observations(obs)?;
        let (mut q, mu) = self.at_observations(obs);
        let mut b: Vec<f64> = (0..3 * obs.len())
            .map(|i| obs[i / 3].value[i % 3] - mu[i])
            .collect();
        for (l, o) in obs.iter().enumerate() {
            let s = Mat::<f64>::from_fn(3, 3, |a, c| o.noise[a][c]);
            let Ok(chol) = s.llt(Side::Lower) else {
                crate::bail!("observation {l}'s noise covariance is not positive definite");
            };
            // Σ = CCᵀ: rows of C⁻¹Q and C⁻¹(y − μ).
            let mut block = Mat::<f64>::from_fn(3, q.ncols() + 1, |a, k| {
                if k < q.ncols() {
                    q[(3 * l + a, k)]
                } else {
                    b[3 * l + a]
                }
            });
            chol.L().solve_lower_triangular_in_place(block.as_mut());
            for a in 0..3 {
                for k in 0..q.ncols() {
                    q[(3 * l + a, k)] = block[(a, k)];
                }
                b[3 * l + a] = block[(a, q.ncols())];
            }
        }
        Ok((q, b))
    }

    /// Posterior over the coefficients given the observations (see `CoefficientPosterior`).
    pub fn coefficient_posterior(&self, obs: &[Observation]) -> Result<CoefficientPosterior> {
        if obs.is_empty() {
            return Ok(CoefficientPosterior::identity(self.rank()));
        }
        self.check_observations(obs)?;
        let m = 3 * obs.len();
        let (q, mu) = self.at_observations(obs);
        let chol = self.observation_cholesky(&q, obs)?;
        let resid = Mat::<f64>::from_fn(m, 1, |i, _| obs[i / 3].value[i % 3] - mu[i]);
        let mean = q.transpose() * chol.solve(&resid);
        // A = Qᵀ C⁻ᵀ: solve C·X = Q, A = Xᵀ.
        let mut x = q.clone();
        chol.L().solve_lower_triangular_in_place(x.as_mut());
        let a = x.transpose().to_owned();
        let Ok(svd) = a.thin_svd() else {
            crate::bail!("the landmark posterior could not be decomposed");
        };
        let s = svd.S().column_vector();
        let k = s.nrows();
        let c = (0..k)
            .map(|j| 1.0 - (1.0 - (s[j] * s[j]).min(1.0)).sqrt())
            .collect();
        Ok(CoefficientPosterior {
            mean: (0..self.rank()).map(|i| mean[(i, 0)]).collect(),
            u: svd.U().to_owned(),
            c,
        })
    }

    fn check_observations(&self, obs: &[Observation]) -> Result<()> {
        for (l, o) in obs.iter().enumerate() {
            if o.at.iter().any(|(v, _)| *v as usize >= self.n_points()) {
                crate::bail!("observation {l} refers to a vertex outside the model");
            }
            if o.value
                .iter()
                .chain(o.noise.iter().flatten())
                .any(|v| !v.is_finite())
            {
                crate::bail!("observation {l} has a non-finite value or noise");
            }
        }
        Ok(())
    }

    /// Cholesky of K_L = QQᵀ + Σ.
    fn observation_cholesky(&self, q: &Mat<f64>, obs: &[Observation]) -> Result<Llt<f64>> {
        let mut kl = q * q.transpose();
        for (l, o) in obs.iter().enumerate() {
            for a in 0..3 {
                for b in 0..3 {
                    kl[(3 * l + a, 3 * l + b)] += o.noise[a][b];
                }
            }
        }
        kl.llt(Side::Lower).map_err(|_| {
            crate::Error::msg(
                "the landmark covariance is not positive definite: give each landmark some noise, or remove duplicate landmarks",
            )
        })
    }

    /// The posterior GP given the observations.
    pub fn posterior(&self, obs: &[Observation]) -> Result<LowRankGp> {
        if obs.is_empty() {
            return Ok(self.clone());
        }
        self.check_observations(obs)?;
        let r = self.rank();
        let m = 3 * obs.len();
        let (q, mu) = self.at_observations(obs);
        let chol = self.observation_cholesky(&q, obs)?;
        let resid = Mat::<f64>::from_fn(m, 1, |i, _| {
            let (l, a) = (i / 3, i % 3);
            obs[l].value[a] - mu[i]
        });
        let alpha_hat = q.transpose() * chol.solve(&resid);
        // S = I − Qᵀ K_L⁻¹ Q; the posterior covariance in the old basis is Λ^½ S Λ^½ = W D Wᵀ.
        let kq = chol.solve(&q);
        let s = Mat::<f64>::identity(r, r) - q.transpose() * &kq;
        let c = Mat::<f64>::from_fn(r, r, |i, j| {
            0.5 * (s[(i, j)] + s[(j, i)]) * (self.variance[i] * self.variance[j]).sqrt()
        });
        let Ok(evd) = c.self_adjoint_eigen(Side::Lower) else {
            crate::bail!("the posterior covariance could not be decomposed");
        };
        let d = evd.S().column_vector();
        let w = evd.U();
        let top = (0..r).map(|k| d[k]).fold(0.0, f64::max);
        let mut keep: Vec<usize> = (0..r).filter(|&k| d[k] > 1e-12 * top).collect();
        keep.sort_by(|&a, &b| d[b].total_cmp(&d[a]));
        let w_keep = Mat::<f64>::from_fn(r, keep.len(), |i, j| w[(i, keep[j])]);

        let mut post = self.clone();
        let shift: Vec<f64> = (0..r).map(|k| alpha_hat[(k, 0)]).collect();
        post.mean = self.instance(&shift);
        post.variance = keep.iter().map(|&k| d[k]).collect();
        post.basis = self.rotate_basis(&w_keep);
        Ok(post)
    }

    /// Φ·W for an r × r' matrix W, in row blocks so no 3N × r f64 copy of the basis is made.
    pub(crate) fn rotate_basis(&self, w: &Mat<f64>) -> Vec<f32> {
        let n3 = self.dim();
        let (r, r2) = (w.nrows(), w.ncols());
        const ROWS: usize = 4096;
        let mut out = vec![0f32; n3 * r2];
        for r0 in (0..n3).step_by(ROWS) {
            let nr = ROWS.min(n3 - r0);
            let phi = Mat::<f64>::from_fn(nr, r, |i, k| self.basis[k * n3 + r0 + i] as f64);
            let m = &phi * w;
            for k in 0..r2 {
                for (i, v) in m.col_as_slice(k).iter().enumerate() {
                    out[k * n3 + r0 + i] = *v as f32;
                }
            }
        }
        out
    }
}

/// Observations pinning each reference landmark to the target landmark of the same id. Reference
/// landmarks are placed at their closest surface point (barycentric in a triangle); the noise is
/// the target's own covariance if its file gives one, else `noise` mm² isotropic. `path` names the
/// target file in errors.
pub fn landmark_observations(
    gp: &LowRankGp,
    reference: &[crate::landmarks::Landmark],
    targets: &[crate::landmarks::Landmark],
    noise: f64,
    path: &std::path::Path,
) -> Result<Vec<Observation>> {
    let mut obs = Vec::new();
    for t in targets {
        let Some(r) = crate::landmarks::find(reference, &t.id) else {
            return Err(Error::file(
                path,
                format!(
                    "target landmark '{}' has no reference landmark of that id",
                    t.id
                ),
            ));
        };
        let s = gp.reference.locate(r.point);
        let q = s.point;
        // The observed deformation moves the reference surface point to the target.
        let value = [t.point[0] - q[0], t.point[1] - q[1], t.point[2] - q[2]];
        obs.push(Observation {
            at: s.vertices.into_iter().zip(s.weights).collect(),
            value,
            noise: t.noise.unwrap_or(isotropic(noise)),
        });
    }
    if obs.is_empty() {
        return Err(Error::file(path, "no landmarks"));
    }
    Ok(obs)
}

/// The largest distance (mm) a face's landmark plausibly lies from a face model's mean.
pub const PLAUSIBLE_RESIDUAL_MM: f64 = 100.0;

/// Targets farther than this from the model mean (mm, 10 km: no unit mix-up of a face's
/// landmarks gets there) are refused, not warned about, and nothing is written.
pub const MAX_RESIDUAL_MM: f64 = 1e7;

/// Per observation: the distance (mm) from the observed point to the model's mean there (target
/// − model mean at the landmark).
pub fn landmark_residuals(gp: &LowRankGp, obs: &[Observation]) -> Vec<f64> {
    let mu = gp.mean_at(obs);
    obs.iter()
        .enumerate()
        .map(|(l, o)| {
            (0..3)
                .map(|a| (o.value[a] - mu[3 * l + a]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect()
}

/// Err with one line when a target landmark lies more than `PLAUSIBLE_RESIDUAL_MM` from the
/// model's mean (`targets` in the order `landmark_observations` took them): a posterior would
/// follow it into nonsense, usually because the targets are in other units or another frame.
pub fn check_residuals(
    gp: &LowRankGp,
    targets: &[crate::landmarks::Landmark],
    obs: &[Observation],
) -> std::result::Result<(), String> {
    let r = landmark_residuals(gp, obs);
    let far: Vec<usize> = (0..r.len())
        .filter(|&i| r[i] > PLAUSIBLE_RESIDUAL_MM || r[i].is_nan())
        .collect();
    let Some(&worst) = far.iter().max_by(|&&a, &&b| r[a].total_cmp(&r[b])) else {
        return Ok(());
    };
    Err(format!(
        "landmark '{}' is {} mm from the model mean ({} of {} landmarks farther than {} mm): \
         implausible for a face; are the units mm?",
        targets.get(worst).map_or("?", |t| t.id.as_str()),
        crate::landmarks::size::mm(r[worst]),
        far.len(),
        r.len(),
        PLAUSIBLE_RESIDUAL_MM
    ))
}

/// Mean distance (mm) between the observed values and a mean deformation at the observations.
pub fn mean_residual(mean: &[f64], obs: &[Observation]) -> f64 {
    obs.iter()
        .map(|o| {
            let mut d = 0.0;
            for a in 0..3 {
                let m: f64 =
                    o.at.iter()
                        .map(|&(v, w)| w * mean[3 * v as usize + a])
                        .sum();
                d += (m - o.value[a]).powi(2);
            }
            d.sqrt()
        })
        .sum::<f64>()
        / obs.len() as f64
}

/// What `condition_files` did.
pub struct FileOutcome {
    pub landmarks: usize,
    pub rank_before: usize,
    pub rank_after: usize,
    /// Mean distance of the posterior mean's landmarks to their targets (mm).
    pub mean_residual: f64,
    /// Doubts about the inputs (implausible face sizes or residuals), each naming its file.
    pub warnings: Vec<String>,
}

/// `facemorph posterior`: the model at `model` conditioned on its reference landmarks
/// (`landmarks`) being observed at `targets` (noise variance `noise` mm² where the targets give
/// none), written to `output` as a statismo file.
pub fn condition_files(
    model: &std::path::Path,
    landmarks: &std::path::Path,
    targets: &std::path::Path,
    noise: f64,
    output: &std::path::Path,
) -> Result<FileOutcome> {
    use crate::landmarks::size::check_face_size;
    crate::output::guard::apart(
        &[("-o", output)],
        &[
            ("MODEL", model),
            ("--landmarks", landmarks),
            ("--targets", targets),
        ],
    )?;
    if !(noise.is_finite() && noise > 0.0) {
        crate::bail!("--noise must be a positive variance in mm², got {noise}");
    }
    let (gp, mut info) = super::file::read_gp(model)?;
    let r = crate::landmarks::read_3d(landmarks)?;
    crate::landmarks::check_on_mesh(landmarks, &r, &gp.reference, 5.0)?;
    let t = crate::landmarks::read_3d(targets)?;
    let mut warnings = vec![];
    if let Err(w) = check_face_size(Some(&gp.reference), Some(&r)) {
        warnings.push(format!("{}: {w}", model.display()));
    }
    if let Err(w) = check_face_size(None, Some(&t)) {
        warnings.push(format!("{}: {w}", targets.display()));
    }
    let obs = landmark_observations(&gp, &r, &t, noise, targets)?;
    let residuals = landmark_residuals(&gp, &obs);
    if let Some(i) =
        (0..residuals.len()).find(|&i| residuals[i].is_nan() || residuals[i] > MAX_RESIDUAL_MM)
    {
        return Err(Error::file(
            targets,
            format!(
                "landmark '{}' is {} mm from the model mean, farther than {MAX_RESIDUAL_MM} mm: \
                 not a face in the model's millimetres",
                t.get(i).map_or("?", |t| t.id.as_str()),
                crate::landmarks::size::mm(residuals[i]),
            ),
        ));
    }
    if let Err(w) = check_residuals(&gp, &t, &obs) {
        warnings.push(format!("{}: {w}", targets.display()));
    }
    let post = gp.posterior(&obs)?;
    info.builder_name = format!("facemorph {} posterior", env!("CARGO_PKG_VERSION"));
    info.parameters
        .push(("posterior_targets".into(), targets.display().to_string()));
    let outcome = FileOutcome {
        landmarks: obs.len(),
        rank_before: gp.rank(),
        rank_after: post.rank(),
        mean_residual: mean_residual(&post.mean, &obs),
        warnings,
    };
    super::file::write_gp(output, post, info)?;
    Ok(outcome)
}
