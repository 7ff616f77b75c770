//! Limited-memory BFGS (Nocedal & Wright, Alg. 7.4/7.5) with a backtracking line search on the
//! Armijo condition; curvature pairs with sᵀy ≤ 0 are skipped so the inverse-Hessian estimate stays
//! positive definite. Small and self-contained: the objective is expensive (closest points on every
//! evaluation) and the dimension moderate (≤ a few thousand coefficients).

use std::collections::VecDeque;

#[derive(Clone, Copy, Debug)]
pub struct Options {
    pub memory: usize,
    pub max_iterations: usize,
    /// Stop when ‖g‖∞ falls below this.
    pub gradient_tolerance: f64,
    /// Stop when the relative decrease of f in an iteration falls below this.
    pub value_tolerance: f64,
    pub max_line_search: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            memory: 10,
            max_iterations: 20,
            gradient_tolerance: 1e-8,
            value_tolerance: 1e-10,
            max_line_search: 20,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Outcome {
    pub x: Vec<f64>,
    pub value: f64,
    pub iterations: usize,
    pub evaluations: usize,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Minimise f, where `f(x)` returns (value, gradient).
pub fn minimize(
    x0: Vec<f64>,
    opts: &Options,
    mut f: impl FnMut(&[f64]) -> (f64, Vec<f64>),
) -> Outcome {
    let mut x = x0;
    let (mut fx, mut g) = f(&x);
    let mut evaluations = 1;
    let mut pairs: VecDeque<(Vec<f64>, Vec<f64>, f64)> = VecDeque::new(); // (s, y, 1/(yᵀs))
    let mut iterations = 0;
    while iterations < opts.max_iterations {
        if g.iter().fold(0.0f64, |m, v| m.max(v.abs())) < opts.gradient_tolerance {
            break;
        }
        // Two-loop recursion: d = −H·g.
        let mut q = g.clone();
        let mut alphas = Vec::with_capacity(pairs.len());
        for (s, y, rho) in pairs.iter().rev() {
            let a = rho * dot(s, &q);
            for (qi, yi) in q.iter_mut().zip(y) {
                *qi -= a * yi;
            }
            alphas.push(a);
        }
        let gamma = pairs.back().map_or(
            1.0 / g.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300),
            |(s, y, _)| dot(s, y) / dot(y, y),
        );
        for qi in q.iter_mut() {
            *qi *= gamma;
        }
        for ((s, y, rho), a) in pairs.iter().zip(alphas.iter().rev()) {
            let b = rho * dot(y, &q);
            for (qi, si) in q.iter_mut().zip(s) {
                *qi += (a - b) * si;
            }
        }
        let mut d: Vec<f64> = q.iter().map(|v| -v).collect();
        let mut slope = dot(&g, &d);
        if slope >= 0.0 {
            // Not a descent direction (the curvature estimate went stale): restart with −g.
            pairs.clear();
            let n = g.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
            d = g.iter().map(|v| -v / n).collect();
            slope = dot(&g, &d);
        }
        let mut step = 1.0;
        let mut accepted = None;
        for _ in 0..opts.max_line_search {
            let xn: Vec<f64> = x.iter().zip(&d).map(|(a, b)| a + step * b).collect();
            let (fnew, gnew) = f(&xn);
            evaluations += 1;
            if fnew.is_finite() && fnew <= fx + 1e-4 * step * slope {
                accepted = Some((xn, fnew, gnew));
                break;
            }
            step *= 0.5;
        }
        let Some((xn, fnew, gnew)) = accepted else {
            break;
        };
        iterations += 1;
        let s: Vec<f64> = xn.iter().zip(&x).map(|(a, b)| a - b).collect();
        let y: Vec<f64> = gnew.iter().zip(&g).map(|(a, b)| a - b).collect();
        let sy = dot(&s, &y);
        if sy > 1e-12 * dot(&y, &y).sqrt() * dot(&s, &s).sqrt() {
            if pairs.len() == opts.memory {
                pairs.pop_front();
            }
            pairs.push_back((s, y, 1.0 / sy));
        }
        let decrease = fx - fnew;
        x = xn;
        g = gnew;
        let old = fx;
        fx = fnew;
        if decrease.abs() <= opts.value_tolerance * old.abs().max(1e-300) {
            break;
        }
    }
    Outcome {
        x,
        value: fx,
        iterations,
        evaluations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimises_the_rosenbrock_function() {
        let opts = Options {
            max_iterations: 500,
            ..Options::default()
        };
        let r = minimize(vec![-1.2, 1.0], &opts, |x| {
            let (a, b) = (x[0], x[1]);
            let v = (1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2);
            (
                v,
                vec![
                    -2.0 * (1.0 - a) - 400.0 * a * (b - a * a),
                    200.0 * (b - a * a),
                ],
            )
        });
        assert!(
            (r.x[0] - 1.0).abs() < 1e-5 && (r.x[1] - 1.0).abs() < 1e-5,
            "{:?} after {} iterations",
            r.x,
            r.iterations
        );
    }

    #[test]
    fn solves_an_ill_conditioned_quadratic_in_few_iterations() {
        let n = 50;
        let diag: Vec<f64> = (0..n).map(|i| 1.0 + i as f64 * 20.0).collect();
        let opts = Options {
            max_iterations: 200,
            gradient_tolerance: 1e-10,
            ..Options::default()
        };
        let r = minimize(vec![1.0; n], &opts, |x| {
            let v = x.iter().zip(&diag).map(|(a, d)| 0.5 * d * a * a).sum();
            (v, x.iter().zip(&diag).map(|(a, d)| d * a).collect())
        });
        assert!(
            r.value < 1e-14,
            "value {} after {} iterations",
            r.value,
            r.iterations
        );
    }
}
