//! The schedule of Algorithm 1 and its defaults (from the paper's code): regularisation weights
//! decrease level by level, and from the fourth level on points farther than a threshold from the
//! target are dropped as outliers.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Level {
    /// η, the weight of ‖β‖² against the mean Huber loss.
    pub regularization: f64,
    /// Drop points farther than this (mm) from the target at the start of the level.
    pub outlier_threshold: Option<f64>,
    pub iterations: usize,
}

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
