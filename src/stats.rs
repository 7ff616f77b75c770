//! Summary statistics of error samples, one definition for reports and evaluations.

use serde::Serialize;

/// The nearest-rank `p`-quantile (0 ≤ p ≤ 1) of `v`; NaN for no samples.
pub fn percentile(mut v: Vec<f64>, p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    nearest_rank(&v, p)
}

/// The nearest-rank `p`-quantile of an ascending sample; NaN for none.
fn nearest_rank(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Count, mean, median, 95th percentile and maximum of a sample (nearest rank).
#[derive(Clone, Debug, Serialize)]
pub struct ErrorStats {
    pub n: usize,
    pub mean: f64,
    pub median: f64,
    pub p95: f64,
    pub max: f64,
}

impl ErrorStats {
    pub fn of(v: &[f64]) -> ErrorStats {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let n = s.len();
        ErrorStats {
            n,
            mean: if n == 0 {
                f64::NAN
            } else {
                s.iter().sum::<f64>() / n as f64
            },
            median: nearest_rank(&s, 0.5),
            p95: nearest_rank(&s, 0.95),
            max: s.last().copied().unwrap_or(f64::NAN),
        }
    }
}
