//! The landmarks as a term of their own in the level's objective. Algorithm 1 puts them in the
//! landmark posterior, so their weight against the surface term is the regularisation η, which
//! the schedule lowers to 1e-6: a level that converges then trades the landmarks for a closer
//! surface fit, sliding the model along the target wherever it cannot follow it exactly (low rank,
//! expressions a neutral prior lacks). This term keeps their weight at no less than a floor:
//! E(β) + max(0, floor − η)·Σₗ (uₗ − yₗ)ᵀ Σₗ⁻¹ (uₗ − yₗ), which leaves every level with η ≥ floor
//! as the paper has it.

use crate::error::Result;
use crate::gp::posterior::{CoefficientPosterior, Observation};
use crate::gp::LowRankGp;
use faer::Mat;

pub struct LandmarkTerm {
    /// M = W·L (3L × r): the whitened landmark rows in β (α = α̂ + Lβ).
    m: Mat<f64>,
    /// b − Wα̂, so that the whitened residual is Mβ − b.
    b: Mat<f64>,
}

impl LandmarkTerm {
    pub fn new(gp: &LowRankGp, obs: &[Observation], post: &CoefficientPosterior) -> Result<Self> {
        let (w, b) = gp.whitened_observations(obs)?;
        let mean = Mat::<f64>::from_fn(post.mean.len(), 1, |k, _| post.mean[k]);
        let b = Mat::<f64>::from_fn(b.len(), 1, |i, _| b[i]) - &w * mean;
        Ok(LandmarkTerm {
            m: post.times_l(&w),
            b,
        })
    }

    /// c·‖Mβ − b‖², its gradient added to `grad`.
    pub fn add(&self, beta: &[f64], c: f64, grad: &mut [f64]) -> f64 {
        if c == 0.0 {
            return 0.0;
        }
        let beta = Mat::<f64>::from_fn(beta.len(), 1, |k, _| beta[k]);
        let r = &self.m * beta - &self.b;
        let g = self.m.transpose() * &r;
        for (k, gk) in grad.iter_mut().enumerate() {
            *gk += 2.0 * c * g[(k, 0)];
        }
        c * (0..r.nrows()).map(|i| r[(i, 0)] * r[(i, 0)]).sum::<f64>()
    }

    /// Its Hessian, 2c·MᵀM (r × r).
    pub fn hessian(&self, c: f64) -> Mat<f64> {
        (self.m.transpose() * &self.m) * faer::Scale(2.0 * c)
    }

    /// The weight at regularisation η: what the floor adds to the posterior's η.
    pub fn weight(floor: f64, eta: f64) -> f64 {
        (floor - eta).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gp::posterior::isotropic;
    use crate::mesh::TriangleMesh;
    use faer::linalg::solvers::DenseSolveCore;

    /// A model of 4 points with an identity-like basis: α moves point 0 along x, y, z and
    /// point 1 along x.
    fn model() -> LowRankGp {
        let reference = TriangleMesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            colors: None,
        };
        let n3 = 12;
        let mut basis = vec![0f32; 4 * n3];
        for (k, row) in [0usize, 1, 2, 3].into_iter().enumerate() {
            basis[k * n3 + row] = 1.0;
        }
        LowRankGp {
            reference,
            mean: vec![0.0; n3],
            basis,
            variance: vec![4.0, 1.0, 1.0, 9.0],
            noise_variance: 0.0,
        }
    }

    #[test]
    fn the_term_is_the_whitened_landmark_misfit_with_its_exact_gradient_and_hessian() {
        let gp = model();
        let obs = vec![
            Observation {
                at: vec![(0, 1.0)],
                value: [1.0, -2.0, 0.5],
                noise: [[0.5, 0.1, 0.0], [0.1, 2.0, 0.0], [0.0, 0.0, 1.0]],
            },
            Observation {
                at: vec![(1, 1.0)],
                value: [3.0, 0.0, 0.0],
                noise: isotropic(0.25),
            },
        ];
        let post = gp.coefficient_posterior(&obs).unwrap();
        let term = LandmarkTerm::new(&gp, &obs, &post).unwrap();
        let beta = [0.3, -0.7, 1.1, 0.2];
        let c = 0.7;
        // Brute force: α, the deformation at each landmark, the Mahalanobis misfit.
        let misfit = |beta: &[f64]| -> f64 {
            let a = post.alpha(beta);
            let u = [[2.0 * a[0], a[1], a[2]], [3.0 * a[3], 0.0, 0.0]];
            obs.iter()
                .zip(u)
                .map(|(o, u)| {
                    let r = [u[0] - o.value[0], u[1] - o.value[1], u[2] - o.value[2]];
                    let s = Mat::<f64>::from_fn(3, 3, |i, j| o.noise[i][j]);
                    let inv = s.llt(faer::Side::Lower).unwrap().inverse();
                    (0..3)
                        .map(|i| (0..3).map(|j| r[i] * inv[(i, j)] * r[j]).sum::<f64>())
                        .sum::<f64>()
                })
                .sum()
        };
        let mut g = vec![0.0; 4];
        let v = term.add(&beta, c, &mut g);
        assert!(
            (v - c * misfit(&beta)).abs() < 1e-9 * v.abs().max(1.0),
            "{v}"
        );
        let h = term.hessian(c);
        for k in 0..4 {
            let mut p = beta;
            let mut q = beta;
            p[k] += 1e-5;
            q[k] -= 1e-5;
            let fd = c * (misfit(&p) - misfit(&q)) / 2e-5;
            assert!(
                (g[k] - fd).abs() < 1e-5 * fd.abs().max(1.0),
                "{k}: {} vs {fd}",
                g[k]
            );
            // The gradient is linear in β, so the Hessian is its exact finite difference.
            let (mut gp_, mut gq) = (vec![0.0; 4], vec![0.0; 4]);
            term.add(&p, c, &mut gp_);
            term.add(&q, c, &mut gq);
            for j in 0..4 {
                let fd = (gp_[j] - gq[j]) / 2e-5;
                assert!((h[(j, k)] - fd).abs() < 1e-5 * fd.abs().max(1.0));
            }
        }
        assert_eq!(LandmarkTerm::weight(1e-3, 1e-1), 0.0);
        assert!((LandmarkTerm::weight(1e-3, 1e-5) - 9.9e-4).abs() < 1e-15);
    }
}
