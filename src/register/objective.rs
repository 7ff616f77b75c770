//! The registration objective (paper eq. 8 with the Huber loss of eq. 21):
//! E(β) = (1/n) Σᵢ wᵢ ρ(‖yᵢ(α) − CP(yᵢ(α))‖) + η‖β‖², α = α̂ + Lβ (the landmark posterior),
//! yᵢ(α) = x̄ᵢ + Σₖ √λₖ φₖ(xᵢ) αₖ. The distance to a surface has gradient (y − CP(y))/d almost
//! everywhere, so value and gradient are exact for the closest points found at each evaluation.
//!
//! With `Reverse` the data term is symmetric: ½ of the model → target mean above plus ½ of the
//! target → model mean, each target point pulling its closest point on the current model surface.
//! The forward term alone cannot see target surface the model does not reach, so the model's border
//! band shrinks away from the target's border wherever points near it are dropped; the reverse term
//! pulls it back out, and drops only target points whose closest model point is on the model's own
//! border (target surface the reference does not cover: neck, ears, forehead).

use super::huber::huber;
use crate::closest_point::{Closest, ClosestPoints, SurfaceIndex};
use crate::error::Result;
use crate::gp::posterior::CoefficientPosterior;
use crate::gp::LowRankGp;
use crate::mesh::TriangleMesh;
use faer::Mat;
use rayon::prelude::*;

/// The model restricted to the vertices the data term uses, basis rows pre-scaled by √λ.
pub struct ModelPoints {
    pub vertices: Vec<u32>,
    /// Mean positions x̄ = reference + μ at those vertices.
    pub mean: Vec<[f64; 3]>,
    /// 3n × r, column-major: √λₖ φₖ at the chosen vertices.
    basis: Vec<f32>,
    rank: usize,
}

impl ModelPoints {
    pub fn new(gp: &LowRankGp, vertices: Vec<u32>) -> Self {
        let n3 = gp.dim();
        let m3 = 3 * vertices.len();
        let rank = gp.rank();
        let mut basis = vec![0f32; m3 * rank];
        basis
            .par_chunks_mut(m3.max(1))
            .enumerate()
            .for_each(|(k, col)| {
                let s = gp.variance[k].sqrt() as f32;
                let src = &gp.basis[k * n3..(k + 1) * n3];
                for (i, &v) in vertices.iter().enumerate() {
                    for a in 0..3 {
                        col[3 * i + a] = s * src[3 * v as usize + a];
                    }
                }
            });
        let mean = vertices
            .iter()
            .map(|&v| {
                let (p, m) = (
                    gp.reference.positions[v as usize],
                    &gp.mean[3 * v as usize..3 * v as usize + 3],
                );
                [p[0] + m[0], p[1] + m[1], p[2] + m[2]]
            })
            .collect();
        ModelPoints {
            vertices,
            mean,
            basis,
            rank,
        }
    }

    pub fn len(&self) -> usize {
        self.vertices.len()
    }
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }

    /// yᵢ(α) for every chosen vertex.
    pub fn positions(&self, alpha: &[f64]) -> Vec<[f64; 3]> {
        let m3 = 3 * self.len();
        const CHUNK: usize = 3 * 1024;
        let mut flat = vec![0.0f64; m3];
        flat.par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(ci, chunk)| {
                let r0 = ci * CHUNK;
                for (k, &a) in alpha.iter().enumerate().take(self.rank) {
                    if a == 0.0 {
                        continue;
                    }
                    let col = &self.basis[k * m3 + r0..k * m3 + r0 + chunk.len()];
                    for (o, b) in chunk.iter_mut().zip(col) {
                        *o += a * *b as f64;
                    }
                }
            });
        self.mean
            .iter()
            .enumerate()
            .map(|(i, m)| {
                [
                    m[0] + flat[3 * i],
                    m[1] + flat[3 * i + 1],
                    m[2] + flat[3 * i + 2],
                ]
            })
            .collect()
    }

    /// ∂/∂α of Σᵢ gᵢ·yᵢ(α): gₖ = Σᵢ gᵢ · √λₖ φₖ(xᵢ).
    pub fn pull_back(&self, g: &[[f64; 3]]) -> Vec<f64> {
        let m3 = 3 * self.len();
        let flat: Vec<f64> = g.iter().flatten().copied().collect();
        (0..self.rank)
            .into_par_iter()
            .map(|k| {
                self.basis[k * m3..(k + 1) * m3]
                    .iter()
                    .zip(&flat)
                    .map(|(b, x)| *b as f64 * x)
                    .sum()
            })
            .collect()
    }
}

impl ModelPoints {
    /// Σ wᵢ aᵢaᵢᵀ (r × r) with aᵢ = nᵢᵀ ∂yᵢ/∂α, for rows (model point i, direction nᵢ, wᵢ).
    pub fn normal_gram(&self, rows: &[(usize, [f64; 3], f64)]) -> Mat<f64> {
        let m3 = 3 * self.len();
        let mut a = Mat::<f64>::zeros(rows.len(), self.rank);
        for k in 0..self.rank {
            let col = &self.basis[k * m3..(k + 1) * m3];
            for (j, &(i, n, w)) in rows.iter().enumerate() {
                let b = &col[3 * i..3 * i + 3];
                a[(j, k)] =
                    w.sqrt() * (n[0] * b[0] as f64 + n[1] * b[1] as f64 + n[2] * b[2] as f64);
            }
        }
        a.transpose() * &a
    }
}

pub struct Evaluation {
    pub value: f64,
    pub grad_beta: Vec<f64>,
    pub data: f64,
    pub closest: Vec<Closest>,
    pub positions: Vec<[f64; 3]>,
}

/// The target → model term: each target point pulls its closest point on the current model
/// surface, unless that point is on the model's border (the target reaches beyond the model
/// there) or farther than the level's outlier threshold. Without it, nothing pulls the model's
/// border band out to the target's border, and nothing pulls model points over a hole in the
/// target, so the prior alone places them (and a registration shrinks from its border).
///
/// Which target points take part is decided once per level (`select`), as the forward term's
/// mask is: a set that changed with every evaluation would make the objective jump, and the line
/// search would fail on the jumps.
pub struct Reverse {
    /// Target points in the reference frame.
    pub points: Vec<[f64; 3]>,
    /// The model surface (reference topology), refitted to the current shape at each evaluation.
    model: SurfaceIndex,
    /// The points that take part (all until `select` is called).
    used: Vec<bool>,
}

impl Reverse {
    /// `reference` is the model's topology; the model points must be all its vertices, in order.
    pub fn new(reference: &TriangleMesh, points: Vec<[f64; 3]>) -> Result<Self> {
        let used = vec![true; points.len()];
        Ok(Reverse {
            points,
            model: SurfaceIndex::new(reference)?,
            used,
        })
    }

    /// Chooses the points of the coming level on the model shape `positions`: those whose
    /// closest model point is not on the model's border and within `outlier_threshold`.
    /// Returns how many take part.
    pub fn select(
        &mut self,
        positions: &[[f64; 3]],
        outlier_threshold: Option<f64>,
    ) -> Result<usize> {
        self.model.refit(positions)?;
        let closest = self.model.closest_all(&self.points);
        self.used = closest
            .iter()
            .map(|c| {
                !c.on_boundary
                    && c.distance.is_finite()
                    && outlier_threshold.is_none_or(|t| c.distance <= t)
            })
            .collect();
        Ok(self.used.iter().filter(|u| **u).count())
    }

    /// The mean Huber loss over the chosen points, with its gradient added to `g` (per model
    /// vertex).
    fn term(&mut self, positions: &[[f64; 3]], k: f64, g: &mut [[f64; 3]]) -> Result<f64> {
        self.model.refit(positions)?;
        let chosen: Vec<[f64; 3]> = self
            .points
            .iter()
            .zip(&self.used)
            .filter(|(_, u)| **u)
            .map(|(p, _)| *p)
            .collect();
        let closest = self.model.closest_all(&chosen);
        let n = chosen.len().max(1) as f64;
        let mut value = 0.0;
        let triangles = &self.model.mesh().triangles;
        for (c, p) in closest.iter().zip(&chosen) {
            let (rho, drho) = huber(c.distance, k);
            value += rho / n;
            if c.distance > 0.0 {
                let w = drho / (c.distance * n);
                for (corner, &v) in triangles[c.triangle as usize].iter().enumerate() {
                    for a in 0..3 {
                        g[v as usize][a] += c.bary[corner] * w * (c.point[a] - p[a]);
                    }
                }
            }
        }
        Ok(value)
    }
}

/// E(β) and ∂E/∂β. The model→target term uses the model points `forward` (indices into
/// `points`) where `mask` (one per forward point) is set: outliers and holes are dropped.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    points: &ModelPoints,
    forward: &[usize],
    post: &CoefficientPosterior,
    beta: &[f64],
    mask: &[bool],
    surface: &ClosestPoints,
    eta: f64,
    k: f64,
    reverse: Option<&mut Reverse>,
) -> Result<Evaluation> {
    let alpha = post.alpha(beta);
    let positions = points.positions(&alpha);
    let queries: Vec<[f64; 3]> = forward.iter().map(|&i| positions[i]).collect();
    let closest = surface.closest(&queries)?;
    let n = mask.iter().filter(|m| **m).count().max(1) as f64;
    let mut data = 0.0;
    let mut g = vec![[0.0; 3]; positions.len()];
    for (j, &i) in forward.iter().enumerate() {
        if !mask[j] {
            continue;
        }
        let c = &closest[j];
        let (rho, drho) = huber(c.distance, k);
        data += rho / n;
        if c.distance > 0.0 {
            let w = drho / (c.distance * n);
            for a in 0..3 {
                g[i][a] = w * (queries[j][a] - c.point[a]);
            }
        }
    }
    if let Some(r) = reverse {
        // The two directions share the data term's weight.
        for gi in g.iter_mut() {
            *gi = gi.map(|x| 0.5 * x);
        }
        let mut gr = vec![[0.0; 3]; positions.len()];
        let v = r.term(&positions, k, &mut gr)?;
        for (gi, ri) in g.iter_mut().zip(&gr) {
            for a in 0..3 {
                gi[a] += 0.5 * ri[a];
            }
        }
        data = 0.5 * data + 0.5 * v;
    }
    let reg: f64 = beta.iter().map(|b| b * b).sum();
    let mut grad_beta = post.pull_back(&points.pull_back(&g));
    for (gb, b) in grad_beta.iter_mut().zip(beta) {
        *gb += 2.0 * eta * b;
    }
    Ok(Evaluation {
        value: data + eta * reg,
        grad_beta,
        data,
        closest,
        positions,
    })
}
