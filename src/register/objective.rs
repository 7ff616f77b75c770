//! The registration objective (paper eq. 8 with the Huber loss of eq. 21):
//! E(β) = (1/n) Σᵢ wᵢ ρ(‖yᵢ(α) − CP(yᵢ(α))‖) + η‖β‖², α = α̂ + Lβ (the landmark posterior),
//! yᵢ(α) = x̄ᵢ + Σₖ √λₖ φₖ(xᵢ) αₖ. The distance to a surface has gradient (y − CP(y))/d almost
//! everywhere, so value and gradient are exact for the closest points found at each evaluation.

use super::huber::huber;
use crate::closest_point::{Closest, ClosestPoints};
use crate::error::Result;
use crate::gp::posterior::CoefficientPosterior;
use crate::gp::LowRankGp;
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

pub struct Evaluation {
    pub value: f64,
    pub grad_beta: Vec<f64>,
    pub data: f64,
    pub closest: Vec<Closest>,
    pub positions: Vec<[f64; 3]>,
}

/// E(β) and ∂E/∂β. `mask[i]` selects the points that count (outliers and holes dropped).
pub fn evaluate(
    points: &ModelPoints,
    post: &CoefficientPosterior,
    beta: &[f64],
    mask: &[bool],
    surface: &ClosestPoints,
    eta: f64,
    k: f64,
) -> Result<Evaluation> {
    let alpha = post.alpha(beta);
    let positions = points.positions(&alpha);
    let closest = surface.closest(&positions)?;
    let n = mask.iter().filter(|m| **m).count().max(1) as f64;
    let mut data = 0.0;
    let mut g = vec![[0.0; 3]; positions.len()];
    for i in 0..positions.len() {
        if !mask[i] {
            continue;
        }
        let c = &closest[i];
        let (rho, drho) = huber(c.distance, k);
        data += rho / n;
        if c.distance > 0.0 {
            let w = drho / (c.distance * n);
            for a in 0..3 {
                g[i][a] = w * (positions[i][a] - c.point[a]);
            }
        }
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
