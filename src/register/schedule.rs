//! The schedule of Algorithm 1 (from the paper's code): regularisation weights decrease level by
//! level, and from the fourth level on points farther than a threshold from the target are dropped
//! as outliers.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Level {
    /// η, the weight of ‖β‖² against the mean Huber loss.
    pub regularization: f64,
    /// Drop points farther than this (mm) from the target at the start of the level.
    pub outlier_threshold: Option<f64>,
    pub iterations: usize,
}

/// The lowest regularisation of the Gauss–Newton schedule. The paper's last two levels (1e-5,
/// 1e-6) were never reached by its L-BFGS in 20 iterations, which stopped far from their minima;
/// the Gauss–Newton-preconditioned levels reach them, and there the surface term overrides the
/// landmarks (james, Table I: 1.26 → 2.81 mm, though 0.16 mm from the scan). At 1e-4 they keep
/// the landmarks (1.26) and the scan distance improves (0.27 → 0.26 mm).
pub const FLOOR: f64 = 1e-4;

/// The schedule of Gauss–Newton-preconditioned levels: the paper's levels and outlier
/// thresholds, regularisation floored at `FLOOR`.
pub fn gauss_newton_levels() -> Vec<Level> {
    default_levels()
        .into_iter()
        .map(|l| Level {
            regularization: l.regularization.max(FLOOR),
            ..l
        })
        .collect()
}

/// The paper's schedule: 1 … 1e-6, outlier thresholds 4, 2, 1 mm in the last three levels.
pub fn default_levels() -> Vec<Level> {
    [
        (1.0, None),
        (1e-1, None),
        (1e-3, None),
        (1e-4, Some(4.0)),
        (1e-5, Some(2.0)),
        (1e-6, Some(1.0)),
    ]
    .into_iter()
    .map(|(regularization, outlier_threshold)| Level {
        regularization,
        outlier_threshold,
        iterations: 20,
    })
    .collect()
}

/// Landmark noise (mm²) by iBUG id: eyebrows and the upper/lower eyelid points are harder to place.
pub fn ibug_landmark_noise(id: &str) -> f64 {
    match id.parse::<u32>() {
        Ok(17..=26) | Ok(37) | Ok(38) | Ok(40) | Ok(41) | Ok(43) | Ok(44) | Ok(46) | Ok(47) => 3.0,
        _ => 1.0,
    }
}
