//! The Gauss–Newton preconditioner of a registration level. In β the level's objective is badly
//! conditioned: the data term's curvature along a mode scales with its variance λₖ, and
//! deformations that slide the model along the target surface have none at all, only the
//! regulariser's 2η (1e-6 at the last level). L-BFGS with a memory of 10 learns a few of those
//! directions in 20 iterations and leaves the rest where the strongly regularised first levels put
//! them: the registration shrinks from the target's border wherever the true deformation is
//! tangential (a bend of the cheeks), though the model holds the truth to 0.02 mm. So each level
//! first builds the Gauss–Newton Hessian H = (1/n) Σᵢ wᵢ Jᵢᵀ Jᵢ + 2ηI, Jᵢ = nᵢᵀ ∂yᵢ/∂β (point to
//! plane, nᵢ the target's normal at the closest point, wᵢ the Huber loss's IRLS weight), and
//! L-BFGS runs in z = Rᵀβ with H = RRᵀ, where the Hessian is close to I and the first unit step is
//! the Gauss–Newton step.

use super::huber::huber;
use super::objective::ModelPoints;
use crate::closest_point::Closest;
use crate::error::Result;
use crate::gp::posterior::CoefficientPosterior;
use crate::mesh::TriangleMesh;
use crate::vec3::{cross, norm, scale, sub};
use faer::{Mat, Side};

/// At most this many points build the Hessian.
pub const MAX_ROWS: usize = 4000;

pub struct Preconditioner {
    /// R, lower triangular, row-major r × r.
    r: Vec<f64>,
    n: usize,
}

impl Preconditioner {
    /// H at the closest points `closest` of the forward points `forward` (indices into `points`)
    /// where `mask` is set; `weight` scales the data term (½ when the reverse term shares it);
    /// `extra` is the Hessian in β of other terms of the level (the landmark term).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        points: &ModelPoints,
        forward: &[usize],
        post: &CoefficientPosterior,
        closest: &[Closest],
        mask: &[bool],
        target: &TriangleMesh,
        eta: f64,
        k: f64,
        weight: f64,
        extra: Option<Mat<f64>>,
    ) -> Result<Self> {
        let used = mask.iter().filter(|m| **m).count().max(1);
        // Every stride-th point: the Hessian costs rows × rank², and a preconditioner needs its
        // shape, not every point's share of it (at rank 1000 and 20k points the full one took a
        // second per level).
        let stride = used.div_ceil(MAX_ROWS).max(1);
        let share = stride as f64 / used as f64;
        let rows: Vec<(usize, [f64; 3], f64)> = forward
            .iter()
            .zip(closest.iter().zip(mask))
            .filter(|(_, (_, m))| **m)
            .step_by(stride)
            .map(|(&i, (c, _))| {
                let t = target.triangles[c.triangle as usize];
                let p = t.map(|v| target.positions[v as usize]);
                let e = cross(sub(p[1], p[0]), sub(p[2], p[0]));
                let n = scale(e, 1.0 / norm(e).max(1e-300));
                // IRLS weight ρ'(d)/d: 1 inside the Huber loss's quadratic part.
                let w = if c.distance > k {
                    huber(c.distance, k).1 / c.distance
                } else {
                    1.0
                };
                (i, n, weight * w * share)
            })
            .collect();
        let h_alpha = points.normal_gram(&rows);
        let r = h_alpha.nrows();
        // In β: α = α̂ + Lβ with L symmetric, so H_β = L H_α L = ((H_α L)ᵀ L)ᵀ.
        let hl = post.times_l(&h_alpha);
        let mut h = post
            .times_l(&hl.transpose().to_owned())
            .transpose()
            .to_owned();
        if let Some(x) = extra {
            h += x;
        }
        for i in 0..r {
            h[(i, i)] += 2.0 * eta;
        }
        Self::from_hessian(&h)
    }

    /// The preconditioner of a quadratic with Hessian `h` (symmetric positive definite).
    pub fn from_hessian(h: &Mat<f64>) -> Result<Self> {
        let r = h.nrows();
        let chol = h.llt(Side::Lower).map_err(|_| {
            crate::Error::msg(
                "the registration level's Gauss–Newton Hessian is not positive definite",
            )
        })?;
        let lo = chol.L();
        let mut out = vec![0.0; r * r];
        for i in 0..r {
            for j in 0..=i {
                out[i * r + j] = lo[(i, j)];
            }
        }
        Ok(Preconditioner { r: out, n: r })
    }

    /// z = Rᵀβ.
    pub fn to_z(&self, beta: &[f64]) -> Vec<f64> {
        let n = self.n;
        (0..n)
            .map(|j| (j..n).map(|i| self.r[i * n + j] * beta[i]).sum())
            .collect()
    }

    /// β from z: solve Rᵀβ = z (Rᵀ upper triangular).
    pub fn to_beta(&self, z: &[f64]) -> Vec<f64> {
        let n = self.n;
        let mut b = z.to_vec();
        for j in (0..n).rev() {
            let s: f64 = (j + 1..n).map(|i| self.r[i * n + j] * b[i]).sum();
            b[j] = (b[j] - s) / self.r[j * n + j];
        }
        b
    }

    /// ∂f/∂z = R⁻¹ ∂f/∂β (solve R·g_z = g_β).
    pub fn gradient(&self, g_beta: &[f64]) -> Vec<f64> {
        let n = self.n;
        let mut g = g_beta.to_vec();
        for i in 0..n {
            let s: f64 = (0..i).map(|j| self.r[i * n + j] * g[j]).sum();
            g[i] = (g[i] - s) / self.r[i * n + i];
        }
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn in_z_a_quadratic_has_the_identity_hessian() {
        // f(β) = ½βᵀHβ: ∂f/∂z = R⁻¹Hβ must equal z = Rᵀβ, and β must come back from z.
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let n = 12;
        let a = Mat::<f64>::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        let mut h = a.transpose() * &a;
        for i in 0..n {
            h[(i, i)] += 1e-3;
        }
        let p = Preconditioner::from_hessian(&h).unwrap();
        let beta: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let hb: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| h[(i, j)] * beta[j]).sum())
            .collect();
        let z = p.to_z(&beta);
        for (g, zi) in p.gradient(&hb).iter().zip(&z) {
            assert!((g - zi).abs() < 1e-9 * (1.0 + zi.abs()), "{g} vs {zi}");
        }
        for (b, b0) in p.to_beta(&z).iter().zip(&beta) {
            assert!((b - b0).abs() < 1e-9, "{b} vs {b0}");
        }
        let mut bad = h.clone();
        bad[(0, 0)] = -1.0;
        assert!(Preconditioner::from_hessian(&bad).is_err());
    }
}
