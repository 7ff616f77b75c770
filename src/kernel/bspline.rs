//! Cubic B-spline basis on the integer knot grid, as scalismo's `BSplineKernel3D(3, level)` uses it:
//! k(x, y) = Σ_k β(c·x − k) β(c·y − k) with c = 2^level, a product over the three axes.
//!
//! A point's four non-zero basis values per axis are its *features*: the kernel entry is then a
//! handful of products instead of eight cubic evaluations per axis, on the CPU and the GPU alike.

/// Uniform cubic B-spline β₃(t), support (−2, 2).
pub fn beta3(t: f64) -> f64 {
    let a = t.abs();
    if a < 1.0 {
        2.0 / 3.0 - a * a + 0.5 * a * a * a
    } else if a < 2.0 {
        let b = 2.0 - a;
        b * b * b / 6.0
    } else {
        0.0
    }
}

/// The first knot k₀ whose basis function β(c·x − k) can be non-zero, and the values for k₀..k₀+3.
/// `c` is a power of two, so c·x is exact and t stays accurate in f32 too.
pub fn basis(x: f64, c: f64) -> (f64, [f64; 4]) {
    let u = c * x;
    let k0 = u.floor() - 1.0;
    let t = u - k0; // in [1, 2)
    let b = [beta3(t), beta3(t - 1.0), beta3(t - 2.0), beta3(t - 3.0)];
    (k0, b)
}

/// Σ_k bx[k − kx] · by[k − ky] over the knots both windows share.
pub fn window_dot(kx: f64, bx: &[f64], ky: f64, by: &[f64]) -> f64 {
    let o = (ky - kx) as i64;
    let mut s = 0.0;
    for (a, &va) in bx.iter().enumerate().take(4) {
        let b = a as i64 - o;
        if (0..4).contains(&b) {
            s += va * by[b as usize];
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force sum over all knots, as scalismo writes it.
    fn brute(x: f64, y: f64, c: f64) -> f64 {
        let lo = (x.min(y) * c).floor() as i64 - 3;
        let hi = (x.max(y) * c).ceil() as i64 + 3;
        (lo..=hi)
            .map(|k| beta3(c * x - k as f64) * beta3(c * y - k as f64))
            .sum()
    }

    #[test]
    fn window_dot_equals_full_knot_sum() {
        for &c in &[1.0 / 64.0, 1.0 / 8.0, 0.25, 1.0] {
            for i in 0..200 {
                let x = -90.0 + i as f64 * 0.913;
                let y = 40.0 - i as f64 * 0.377;
                let (kx, bx) = basis(x, c);
                let (ky, by) = basis(y, c);
                let got = window_dot(kx, &bx, ky, &by);
                assert!((got - brute(x, y, c)).abs() < 1e-14, "c={c} x={x} y={y}");
            }
        }
    }

    #[test]
    fn basis_is_a_partition_of_unity() {
        for i in 0..100 {
            let (_, b) = basis(i as f64 * 0.731 - 30.0, 0.5);
            assert!((b.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        }
    }
}
