//! The ICT FaceKit's own morphable model in its own topology, as a [`Momo`]: the cropped neutral
//! face as the mean, the identity modes as the shape part, the expression blendshapes as the
//! expression part, no colour, the 68 Multi-PIE landmarks. It is made in a second from the kit,
//! with no registration, so tests and benchmarks have a real face model that a face detector
//! reads as a face (the registered model of `scripts/build-model` takes half an hour).

use super::ict::FaceKit;
use crate::error::{Error, Result};
use crate::landmarks::Landmark;
use crate::model::{Momo, Part};
use faer::Mat;

/// σ of a blendshape weight in the expression part: the kit's weights lie in [0, 1], and faces
/// in photos mostly use small ones.
pub const EXPRESSION_SD: f64 = 0.3;

/// The part whose covariance is Σ_k s² m_k m_kᵀ for the modes `modes` (per-vertex displacements
/// at one unit): orthonormal directions and variances from the modes' Gram matrix.
fn part(mean: Vec<f64>, modes: &[Vec<[f64; 3]>], s: f64) -> Result<Part> {
    let m = Mat::<f64>::from_fn(mean.len(), modes.len(), |i, j| s * modes[j][i / 3][i % 3]);
    let (variance, vectors) = crate::model::pca::gram_eigen(&m)
        .map_err(|e| Error::msg(format!("the FaceKit's modes: {}", e.message())))?;
    let basis = crate::model::pca::directions(m, &variance, &vectors, variance.len());
    Ok(Part {
        mean,
        basis,
        variance,
        noise_variance: 0.0,
    })
}

/// The kit as a model: `identity` leading identity modes (all when more) and, when
/// `expressions`, every blendshape.
pub fn momo(kit: &FaceKit, identity: usize, expressions: bool) -> Result<Momo> {
    let mean: Vec<f64> = kit.neutral.positions.iter().flatten().copied().collect();
    let n = identity.min(kit.identity.len());
    if n == 0 {
        return Err(Error::msg("the FaceKit has no identity modes"));
    }
    let shape = part(mean.clone(), &kit.identity[..n], 1.0)?;
    let expression = if expressions && !kit.expressions.is_empty() {
        let modes: Vec<Vec<[f64; 3]>> = kit.expressions.iter().map(|(_, d)| d.clone()).collect();
        Some(part(vec![0.0; mean.len()], &modes, EXPRESSION_SD)?)
    } else {
        None
    };
    Ok(Momo {
        landmarks: kit
            .landmarks
            .iter()
            .map(|(id, v, _)| Landmark {
                id: id.clone(),
                point: kit.neutral.positions[*v as usize],
                noise: None,
            })
            .collect(),
        reference: kit.neutral.clone(),
        shape,
        expression,
        color: None,
        info: Default::default(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two modes at right angles with known lengths: the part's variances are their squared
    /// lengths, its directions theirs, and a third mode in their span adds nothing new.
    #[test]
    fn the_part_has_the_modes_covariance() {
        let a = vec![[3.0, 0.0, 0.0], [0.0, 0.0, 0.0]];
        let b = vec![[0.0, 0.0, 0.0], [0.0, 4.0, 0.0]];
        let p = part(vec![0.0; 6], &[a.clone(), b.clone()], 1.0).unwrap();
        assert_eq!(p.rank(), 2);
        assert!((p.variance[0] - 16.0).abs() < 1e-9 && (p.variance[1] - 9.0).abs() < 1e-9);
        assert!((p.column(0)[4].abs() - 1.0).abs() < 1e-6);
        assert!((p.column(1)[0].abs() - 1.0).abs() < 1e-6);
        let c = vec![[3.0, 0.0, 0.0], [0.0, 4.0, 0.0]];
        let q = part(vec![0.0; 6], &[a, b, c], 0.5).unwrap();
        // Σ = ¼ (a aᵀ + b bᵀ + c cᵀ): its trace is ¼ (9 + 16 + 25).
        let trace: f64 = q.variance.iter().sum();
        assert!((trace - 12.5).abs() < 1e-9, "{:?}", q.variance);
        assert_eq!(q.rank(), 2);
    }
}
