//! Huber loss (paper eq. 21): quadratic near zero, linear beyond k, so far-away closest points
//! (spikes, wrong correspondences) pull with bounded force. Value and derivative are written
//! together so they cannot drift apart.

/// The paper's tuning constant (95% efficiency under Gaussian noise).
pub const K: f64 = 1.345;

/// ρ(d) and ρ'(d).
pub fn huber(d: f64, k: f64) -> (f64, f64) {
    let a = d.abs();
    if a <= k {
        (0.5 * d * d, d)
    } else {
        (k * a - 0.5 * k * k, k * d.signum())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivative_matches_finite_differences_and_is_continuous() {
        for i in -400..=400 {
            let d = i as f64 * 0.01 + 0.003;
            let h = 1e-6;
            let fd = (huber(d + h, K).0 - huber(d - h, K).0) / (2.0 * h);
            assert!((fd - huber(d, K).1).abs() < 1e-6, "d = {d}");
        }
        let (below, above) = (huber(K - 1e-12, K), huber(K + 1e-12, K));
        assert!((below.0 - above.0).abs() < 1e-9 && (below.1 - above.1).abs() < 1e-9);
    }
}
