//! Limited-memory BFGS (Nocedal & Wright, Alg. 7.4/7.5) with a line search that satisfies the
//! strong Wolfe conditions (N&W Alg. 3.5/3.6, safeguarded cubic interpolation). Armijo-only
//! backtracking accepts steps that are far too short whenever the first trial is already short
//! (the usual case after a change of regularisation level), so L-BFGS never learns the curvature
//! and crawls; the curvature condition makes the search extrapolate instead. Curvature pairs with
//! sᵀy ≤ 0 are skipped so the inverse-Hessian estimate stays positive definite. Written here
//! rather than taken from `argmin`: the objective is expensive (closest points on every
//! evaluation) and fallible, and we want its evaluation count and stop reason per level.

use serde::Serialize;
use std::collections::VecDeque;

#[derive(Clone, Copy, Debug)]
pub struct Options {
    pub memory: usize,
    pub max_iterations: usize,
    /// Stop when ‖g‖∞ falls below this.
    pub gradient_tolerance: f64,
    /// Stop when the relative decrease of f in an iteration falls below this.
    pub value_tolerance: f64,
    /// Function evaluations allowed in one line search.
    pub max_line_search: usize,
    /// Sufficient decrease (c₁) and curvature (c₂) constants of the strong Wolfe conditions.
    pub c1: f64,
    pub c2: f64,
    /// The variables are preconditioned (their Hessian is near I): the first step is −g itself,
    /// not −g scaled to unit length.
    pub preconditioned: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            memory: 10,
            max_iterations: 20,
            gradient_tolerance: 1e-8,
            value_tolerance: 1e-10,
            max_line_search: 20,
            c1: 1e-4,
            c2: 0.9,
            preconditioned: false,
        }
    }
}

/// Why a minimisation stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stop {
    /// The iteration budget was used up.
    Iterations,
    /// ‖g‖∞ fell below the tolerance.
    Gradient,
    /// An iteration decreased f by less than the relative tolerance.
    Value,
    /// No step along the search direction decreased f (at a kink or at machine precision).
    LineSearch,
}

/// The curvature pairs (s, y, 1/sᵀy) L-BFGS has learnt, newest last; a registration level
/// hands them to the next one.
#[derive(Clone, Debug, Default)]
pub struct Memory {
    pairs: VecDeque<(Vec<f64>, Vec<f64>, f64)>,
}

impl Memory {
    /// The pairs of f + (c/2)‖x‖² from those of f: y gains c·s exactly, as the added term is
    /// quadratic (a change of regularisation weight η adds c = 2Δη). Pairs that lose positive
    /// curvature are dropped.
    pub fn add_quadratic(&mut self, c: f64) {
        let pairs = std::mem::take(&mut self.pairs);
        for (s, mut y, _) in pairs {
            for (yi, si) in y.iter_mut().zip(&s) {
                *yi += c * si;
            }
            let sy = dot(&s, &y);
            if sy > 1e-12 * dot(&y, &y).sqrt() * dot(&s, &s).sqrt() {
                self.pairs.push_back((s, y, 1.0 / sy));
            }
        }
    }

    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }
}

#[derive(Clone, Debug)]
pub struct Outcome {
    pub x: Vec<f64>,
    pub value: f64,
    /// ‖g‖₂ at x.
    pub gradient_norm: f64,
    pub iterations: usize,
    pub evaluations: usize,
    pub stop: Stop,
    /// What was learnt about the curvature, to start a related problem with.
    pub memory: Memory,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// A trial point of a line search: step, value, directional derivative, and what produced them.
struct Trial {
    step: f64,
    value: f64,
    slope: f64,
    x: Vec<f64>,
    grad: Vec<f64>,
}

/// The minimiser of the cubic through (a, fa, da) and (b, fb, db) (N&W eq. 3.59), if it exists.
fn cubic_min(a: f64, fa: f64, da: f64, b: f64, fb: f64, db: f64) -> Option<f64> {
    let d1 = da + db - 3.0 * (fa - fb) / (a - b);
    let disc = d1 * d1 - da * db;
    if disc < 0.0 {
        return None;
    }
    let d2 = (b - a).signum() * disc.sqrt();
    let t = b - (b - a) * (db + d2 - d1) / (db - da + 2.0 * d2);
    t.is_finite().then_some(t)
}

/// The objective along x + t·d.
struct Line<'a, F> {
    f: &'a mut F,
    x: &'a [f64],
    d: &'a [f64],
    evaluations: usize,
}

impl<F: FnMut(&[f64]) -> (f64, Vec<f64>)> Line<'_, F> {
    fn at(&mut self, step: f64) -> Trial {
        let x: Vec<f64> = self
            .x
            .iter()
            .zip(self.d)
            .map(|(a, b)| a + step * b)
            .collect();
        let (value, grad) = (self.f)(&x);
        self.evaluations += 1;
        Trial {
            step,
            value,
            slope: dot(&grad, self.d),
            x,
            grad,
        }
    }
}

/// A step satisfying the strong Wolfe conditions from `start` (value f0, slope s0 < 0), or the
/// best step with sufficient decrease when the evaluation budget runs out first.
fn strong_wolfe<F: FnMut(&[f64]) -> (f64, Vec<f64>)>(
    line: &mut Line<F>,
    f0: f64,
    s0: f64,
    first_step: f64,
    o: &Options,
) -> Option<Trial> {
    let armijo = |t: &Trial| t.value <= f0 + o.c1 * t.step * s0;
    let curvature = |t: &Trial| t.slope.abs() <= -o.c2 * s0;
    let mut prev = Trial {
        step: 0.0,
        value: f0,
        slope: s0,
        x: line.x.to_vec(),
        grad: Vec::new(),
    };
    let mut step = first_step;
    // Bracketing: grow the step until the interval [prev, t] contains a Wolfe point.
    let (mut lo, mut hi) = loop {
        if line.evaluations >= o.max_line_search {
            return None;
        }
        let t = line.at(step);
        // A failed evaluation (outside the objective's domain) bounds the interval like a rise.
        if !t.value.is_finite() || !armijo(&t) || (prev.step > 0.0 && t.value >= prev.value) {
            break (prev, t);
        }
        if curvature(&t) {
            return Some(t);
        }
        if t.slope >= 0.0 {
            break (t, prev);
        }
        let grow = cubic_min(prev.step, prev.value, prev.slope, t.step, t.value, t.slope)
            .filter(|c| *c > t.step)
            .unwrap_or(4.0 * t.step);
        step = grow.clamp(2.0 * t.step, 8.0 * t.step);
        prev = t;
    };
    // Zoom: lo has sufficient decrease and the lowest value so far; hi bounds the interval.
    while line.evaluations < o.max_line_search {
        let (a, b) = (lo.step.min(hi.step), lo.step.max(hi.step));
        let width = b - a;
        if width <= 1e-12 * b.max(1e-300) {
            break;
        }
        let guess = if hi.value.is_finite() && !hi.grad.is_empty() {
            cubic_min(lo.step, lo.value, lo.slope, hi.step, hi.value, hi.slope)
        } else {
            None
        };
        let step = guess
            .filter(|t| *t > a + 0.1 * width && *t < b - 0.1 * width)
            .unwrap_or(0.5 * (a + b));
        let t = line.at(step);
        if !t.value.is_finite() || !armijo(&t) || t.value >= lo.value {
            hi = t;
        } else {
            if curvature(&t) {
                return Some(t);
            }
            if t.slope * (hi.step - lo.step) >= 0.0 {
                hi = std::mem::replace(&mut lo, t);
            } else {
                lo = t;
            }
        }
    }
    (lo.step > 0.0).then_some(lo)
}

/// Minimise f, where `f(x)` returns (value, gradient); a non-finite value marks a failed
/// evaluation, which the line search steps back from.
pub fn minimize(x0: Vec<f64>, opts: &Options, f: impl FnMut(&[f64]) -> (f64, Vec<f64>)) -> Outcome {
    minimize_from(x0, Memory::default(), opts, f)
}

/// `minimize` starting with curvature pairs learnt on a related problem.
pub fn minimize_from(
    x0: Vec<f64>,
    memory: Memory,
    opts: &Options,
    mut f: impl FnMut(&[f64]) -> (f64, Vec<f64>),
) -> Outcome {
    let mut x = x0;
    let (mut fx, mut g) = f(&x);
    let mut evaluations = 1;
    let mut pairs = memory.pairs;
    while pairs.len() > opts.memory {
        pairs.pop_front();
    }
    let mut iterations = 0;
    let stop = loop {
        if iterations >= opts.max_iterations {
            break Stop::Iterations;
        }
        if !fx.is_finite() {
            break Stop::LineSearch;
        }
        if g.iter().fold(0.0f64, |m, v| m.max(v.abs())) < opts.gradient_tolerance {
            break Stop::Gradient;
        }
        // Two-loop recursion: d = −H·g, with H₀ = γI from the newest pair (unit step otherwise).
        let mut q = g.clone();
        let mut alphas = Vec::with_capacity(pairs.len());
        for (s, y, rho) in pairs.iter().rev() {
            let a = rho * dot(s, &q);
            for (qi, yi) in q.iter_mut().zip(y) {
                *qi -= a * yi;
            }
            alphas.push(a);
        }
        let first = if opts.preconditioned {
            1.0
        } else {
            1.0 / dot(&g, &g).sqrt().max(1e-300)
        };
        let gamma = pairs
            .back()
            .map_or(first, |(s, y, _)| dot(s, y) / dot(y, y));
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
        if slope >= 0.0 || !slope.is_finite() {
            // Not a descent direction (the curvature estimate went stale): restart with −g.
            pairs.clear();
            let n = dot(&g, &g).sqrt().max(1e-300);
            d = g.iter().map(|v| -v / n).collect();
            slope = dot(&g, &d);
        }
        // With curvature (a preconditioned problem, or learnt pairs) d is a Newton-like step,
        // whose predicted decrease is about −½gᵀd: below the tolerance there is nothing left to
        // gain, and a line search there only chases rounding and the kinks of the closest points.
        if (opts.preconditioned || !pairs.is_empty())
            && -0.5 * slope <= opts.value_tolerance * fx.abs().max(1e-300)
        {
            break Stop::Value;
        }
        let mut line = Line {
            f: &mut f,
            x: &x,
            d: &d,
            evaluations: 0,
        };
        let found = strong_wolfe(&mut line, fx, slope, 1.0, opts);
        evaluations += line.evaluations;
        let Some(t) = found else {
            break Stop::LineSearch;
        };
        iterations += 1;
        let s: Vec<f64> = t.x.iter().zip(&x).map(|(a, b)| a - b).collect();
        let y: Vec<f64> = t.grad.iter().zip(&g).map(|(a, b)| a - b).collect();
        let sy = dot(&s, &y);
        if sy > 1e-12 * dot(&y, &y).sqrt() * dot(&s, &s).sqrt() {
            if pairs.len() == opts.memory {
                pairs.pop_front();
            }
            pairs.push_back((s, y, 1.0 / sy));
        }
        let decrease = fx - t.value;
        let old = fx;
        (x, fx, g) = (t.x, t.value, t.grad);
        if decrease.abs() <= opts.value_tolerance * old.abs().max(1e-300) {
            break Stop::Value;
        }
    };
    Outcome {
        gradient_norm: dot(&g, &g).sqrt(),
        x,
        value: fx,
        iterations,
        evaluations,
        stop,
        memory: Memory { pairs },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rosenbrock(x: &[f64]) -> (f64, Vec<f64>) {
        // The extended Rosenbrock function (Moré, Garbow & Hillstrom 1981: independent pairs);
        // its only minimum is 0 at x = 1.
        let n = x.len();
        let mut v = 0.0;
        let mut g = vec![0.0; n];
        for i in (0..n - 1).step_by(2) {
            let (a, b) = (x[i], x[i + 1]);
            v += (1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2);
            g[i] += -2.0 * (1.0 - a) - 400.0 * a * (b - a * a);
            g[i + 1] += 200.0 * (b - a * a);
        }
        (v, g)
    }

    /// The search this module had before: halve from a unit step until f decreases enough.
    fn armijo_only(x0: Vec<f64>, iterations: usize, f: impl Fn(&[f64]) -> (f64, Vec<f64>)) -> f64 {
        let mut x = x0;
        let (mut fx, mut g) = f(&x);
        let mut pairs: VecDeque<(Vec<f64>, Vec<f64>)> = VecDeque::new();
        for _ in 0..iterations {
            let mut q = g.clone();
            let mut al = Vec::new();
            for (s, y) in pairs.iter().rev() {
                let a = dot(s, &q) / dot(s, y);
                q.iter_mut().zip(y).for_each(|(qi, yi)| *qi -= a * yi);
                al.push(a);
            }
            let gamma = pairs
                .back()
                .map_or(1.0 / dot(&g, &g).sqrt(), |(s, y)| dot(s, y) / dot(y, y));
            q.iter_mut().for_each(|v| *v *= gamma);
            for ((s, y), a) in pairs.iter().zip(al.iter().rev()) {
                let b = dot(y, &q) / dot(s, y);
                q.iter_mut().zip(s).for_each(|(qi, si)| *qi += (a - b) * si);
            }
            let d: Vec<f64> = q.iter().map(|v| -v).collect();
            let slope = dot(&g, &d);
            let mut step = 1.0;
            let Some((xn, fnew, gnew)) = (0..20).find_map(|_| {
                let xn: Vec<f64> = x.iter().zip(&d).map(|(a, b)| a + step * b).collect();
                let (fv, gv) = f(&xn);
                step *= 0.5;
                (fv <= fx + 1e-4 * 2.0 * step * slope).then_some((xn, fv, gv))
            }) else {
                break;
            };
            let s: Vec<f64> = xn.iter().zip(&x).map(|(a, b)| a - b).collect();
            let y: Vec<f64> = gnew.iter().zip(&g).map(|(a, b)| a - b).collect();
            if dot(&s, &y) > 0.0 {
                if pairs.len() == 10 {
                    pairs.pop_front();
                }
                pairs.push_back((s, y));
            }
            (x, fx, g) = (xn, fnew, gnew);
        }
        fx
    }

    #[test]
    fn minimises_the_rosenbrock_function() {
        let opts = Options {
            max_iterations: 500,
            ..Options::default()
        };
        let r = minimize(vec![-1.2, 1.0], &opts, rosenbrock);
        assert!(
            (r.x[0] - 1.0).abs() < 1e-5 && (r.x[1] - 1.0).abs() < 1e-5,
            "{:?} after {} iterations",
            r.x,
            r.iterations
        );
        assert_ne!(r.stop, Stop::Iterations);
    }

    #[test]
    fn beats_armijo_backtracking_on_rosenbrock_in_100_dimensions() {
        // Rosenbrock in units of 1/100 (minimum at x = 0.01): the first unit-length step is a
        // hundred times too long, as the first step of a registration level often is.
        let f = |x: &[f64]| -> (f64, Vec<f64>) {
            let (v, g) = rosenbrock(&x.iter().map(|a| a * 100.0).collect::<Vec<_>>());
            (v, g.iter().map(|a| a * 100.0).collect())
        };
        let x0: Vec<f64> = (0..100)
            .map(|i| if i % 2 == 0 { -0.012 } else { 0.01 })
            .collect();
        let budget = 20; // the paper's iterations per level
        let opts = Options {
            max_iterations: budget,
            gradient_tolerance: 1e-6,
            ..Options::default()
        };
        let r = minimize(x0.clone(), &opts, f);
        let max_err = r.x.iter().fold(0.0f64, |m, v| m.max((v - 0.01).abs()));
        assert!(
            max_err < 1e-6 && r.value < 1e-10 && r.stop == Stop::Gradient,
            "strong Wolfe: f = {:e}, max |x − x*| = {max_err:e} after {} iterations ({:?})",
            r.value,
            r.iterations,
            r.stop
        );
        // The old search, given the same budget, is still far from the minimum.
        let armijo = armijo_only(x0, budget, f);
        assert!(
            armijo > 1.0,
            "Armijo-only reached f = {armijo:e} in {budget} iterations"
        );
    }

    #[test]
    fn the_steps_it_accepts_satisfy_the_strong_wolfe_conditions() {
        // An ill-conditioned quadratic from a point where the unit step is far too short.
        let diag: Vec<f64> = (0..30)
            .map(|i| 1e-3 * 10f64.powf(i as f64 / 10.0))
            .collect();
        let mut f = |x: &[f64]| -> (f64, Vec<f64>) {
            let v = x.iter().zip(&diag).map(|(a, d)| 0.5 * d * a * a).sum();
            (v, x.iter().zip(&diag).map(|(a, d)| d * a).collect())
        };
        let x0 = vec![100.0; 30];
        let (f0, g0) = f(&x0);
        let n = dot(&g0, &g0).sqrt();
        let d: Vec<f64> = g0.iter().map(|v| -v / n).collect();
        let s0 = dot(&g0, &d);
        let o = Options::default();
        let mut line = Line {
            f: &mut f,
            x: &x0,
            d: &d,
            evaluations: 0,
        };
        let t = strong_wolfe(&mut line, f0, s0, 1.0, &o).expect("a step");
        assert!(t.value <= f0 + o.c1 * t.step * s0, "sufficient decrease");
        assert!(
            t.slope.abs() <= -o.c2 * s0,
            "curvature: {} vs {}",
            t.slope,
            s0
        );
        assert!(t.step > 8.0, "it extrapolated: step {}", t.step);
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

    #[test]
    fn a_converged_problem_stops_before_a_line_search_chases_rounding() {
        // f = 1 + ½‖x‖², its value rounded to 1e-7 (as f32 closest points round a registration's
        // objective), at a point whose Newton step would gain 5e-10: below the rounding, so every
        // trial step ties with f(x) and a line search can only fail, after all its evaluations.
        let f = |x: &[f64]| {
            let v = 1.0 + 0.5 * dot(x, x);
            ((v * 1e7).round() / 1e7, x.to_vec())
        };
        let x0 = vec![1e-5; 10];
        let tolerant = Options {
            preconditioned: true,
            value_tolerance: 1e-6,
            ..Options::default()
        };
        let r = minimize(x0.clone(), &tolerant, f);
        assert_eq!((r.stop, r.iterations, r.evaluations), (Stop::Value, 0, 1));
        // With the default tolerance (below the rounding) it is the line search that gives up.
        let strict = Options {
            preconditioned: true,
            ..Options::default()
        };
        let r = minimize(x0, &strict, f);
        assert_eq!(r.stop, Stop::LineSearch);
        assert!(r.evaluations > 10, "{} evaluations", r.evaluations);
    }

    #[test]
    fn curvature_carried_to_a_reweighted_problem_gets_further_in_the_same_budget() {
        // f_η(x) = ½ xᵀDx − bᵀx + η‖x‖², solved for η = 1e-2, then for η = 1e-4 from the first
        // answer with 20 iterations (as registration levels are): with the pairs corrected by
        // 2Δη the second solve ends closer to its minimum than one from scratch or with the pairs
        // left uncorrected.
        let diag: Vec<f64> = (0..80).map(|i| 1e-2 * 1.1f64.powi(i)).collect();
        let b: Vec<f64> = (0..80).map(|i| 1.0 + (i % 5) as f64).collect();
        let f = |eta: f64| {
            let (diag, b) = (diag.clone(), b.clone());
            move |x: &[f64]| -> (f64, Vec<f64>) {
                let v = (0..x.len())
                    .map(|i| 0.5 * diag[i] * x[i] * x[i] - b[i] * x[i] + eta * x[i] * x[i])
                    .sum();
                let g = (0..x.len())
                    .map(|i| (diag[i] + 2.0 * eta) * x[i] - b[i])
                    .collect();
                (v, g)
            }
        };
        let minimum: f64 = (0..80).map(|i| -0.5 * b[i] * b[i] / (diag[i] + 2e-4)).sum();
        let opts = Options {
            max_iterations: 20,
            ..Options::default()
        };
        let first = minimize(vec![0.0; 80], &opts, f(1e-2));
        let cold = minimize(first.x.clone(), &opts, f(1e-4));
        let mut memory = first.memory.clone();
        memory.add_quadratic(2.0 * (1e-4 - 1e-2));
        assert_eq!(memory.len(), 10);
        let warm = minimize_from(first.x.clone(), memory, &opts, f(1e-4));
        let stale = minimize_from(first.x.clone(), first.memory.clone(), &opts, f(1e-4));
        let (w, c, u) = (
            warm.value - minimum,
            cold.value - minimum,
            stale.value - minimum,
        );
        eprintln!("gap after 20 iterations: warm {w:.4e}, cold {c:.4e}, uncorrected {u:.4e}");
        // Measured: warm 194, cold 205, uncorrected 211.
        assert!(
            w < 0.97 * c && w < 0.97 * u,
            "warm {w} vs cold {c}, uncorrected {u}"
        );
    }

    #[test]
    fn a_failing_evaluation_is_stepped_back_from() {
        // f is undefined (NaN) beyond x = 2; the minimum of (x − 3)² restricted to it is at 2.
        let r = minimize(vec![0.0], &Options::default(), |x| {
            if x[0] > 2.0 {
                (f64::NAN, vec![0.0])
            } else {
                ((x[0] - 3.0).powi(2), vec![2.0 * (x[0] - 3.0)])
            }
        });
        assert!(
            r.value.is_finite() && r.x[0] <= 2.0 && r.x[0] > 1.5,
            "{:?}",
            r
        );
    }
}
