//! Matrix-valued positive-definite kernels k(x, y) ∈ ℝ³ˣ³ as values with an algebra (scalismo's idea):
//! sums, Hadamard products and positive scalings of Gaussian, cubic B-spline, spatially varying and
//! mirror-symmetric kernels. The sample-covariance (expression) part of a prior is low rank by
//! construction and joins a prior's low-rank factor directly (`gp::sum`), not as a kernel.
//!
//! Evaluation is split in two so the CPU and GPU share one definition: `features` maps a point to a
//! short vector (positions, B-spline basis windows, region weights), and `eval`
//! combines the features of x and y. The GPU stage (`kernel::matrix`) receives the features and
//! runs WGSL generated from the same tree (`wgsl.rs`); `eval` here is its CPU twin.

pub mod bspline;
pub mod config;
pub mod matrix;
pub mod region;
pub mod wgsl;

use crate::error::{Error, Result};
use region::Region;
use std::sync::Arc;

pub type M3 = [[f64; 3]; 3];

#[derive(Clone, Debug, PartialEq)]
pub enum Kernel {
    /// scalismo's `GaussianKernel3D(σ, s)` times I: s²·exp(−r²/σ²).
    Gaussian {
        sigma: f64,
        scale: f64,
    },
    /// scalismo's `BSplineKernel3D(3, level)` times I (knot spacing 2^−level; no level factor).
    BSpline {
        level: i32,
    },
    Scaled(f64, Box<Kernel>),
    Sum(Vec<Kernel>),
    /// Entry-wise (Hadamard) product, positive definite by Schur's theorem.
    Product(Box<Kernel>, Box<Kernel>),
    /// w(x)·w(y)·k(x, y) with w a smooth region indicator (eq. 13).
    Weighted(Arc<Region>, Box<Kernel>),
    /// k(x, y) + R·k(x, ȳ), with ȳ and R the reflection about the plane n·p = offset (eq. 14–15).
    Symmetric {
        normal: [f64; 3],
        offset: f64,
        inner: Box<Kernel>,
    },
}

/// A point as a kernel sees it.
#[derive(Clone, Copy, Debug)]
pub struct Point {
    pub p: [f64; 3],
}

impl std::ops::Add for Kernel {
    type Output = Kernel;
    fn add(self, o: Kernel) -> Kernel {
        match self {
            Kernel::Sum(mut v) => {
                v.push(o);
                Kernel::Sum(v)
            }
            k => Kernel::Sum(vec![k, o]),
        }
    }
}

impl std::ops::Mul for Kernel {
    type Output = Kernel;
    fn mul(self, o: Kernel) -> Kernel {
        Kernel::Product(Box::new(self), Box::new(o))
    }
}

impl std::ops::Mul<Kernel> for f64 {
    type Output = Kernel;
    fn mul(self, k: Kernel) -> Kernel {
        Kernel::Scaled(self, Box::new(k))
    }
}

pub(crate) fn reflection(n: [f64; 3]) -> M3 {
    let mut r = [[0.0; 3]; 3];
    for (a, row) in r.iter_mut().enumerate() {
        for (b, e) in row.iter_mut().enumerate() {
            *e = if a == b { 1.0 } else { 0.0 } - 2.0 * n[a] * n[b];
        }
    }
    r
}

fn mirror(p: [f64; 3], n: [f64; 3], offset: f64) -> [f64; 3] {
    let d = p[0] * n[0] + p[1] * n[1] + p[2] * n[2] - offset;
    [
        p[0] - 2.0 * d * n[0],
        p[1] - 2.0 * d * n[1],
        p[2] - 2.0 * d * n[2],
    ]
}

fn diag(v: f64) -> M3 {
    [[v, 0.0, 0.0], [0.0, v, 0.0], [0.0, 0.0, v]]
}

impl Kernel {
    pub fn gaussian(sigma: f64, scale: f64) -> Kernel {
        Kernel::Gaussian { sigma, scale }
    }
    pub fn bspline(level: i32) -> Kernel {
        Kernel::BSpline { level }
    }
    pub fn weighted(region: Region, k: Kernel) -> Kernel {
        Kernel::Weighted(Arc::new(region), Box::new(k))
    }
    /// Mirror symmetry about x = 0, the paper's diag(−1, 1, 1).
    pub fn symmetric_x(k: Kernel) -> Kernel {
        Kernel::Symmetric {
            normal: [1.0, 0.0, 0.0],
            offset: 0.0,
            inner: Box::new(k),
        }
    }

    /// Reject kernels that are not positive definite by construction, or cannot be evaluated.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::config(m));
        match self {
            Kernel::Gaussian { sigma, scale } => {
                if !(sigma.is_finite() && *sigma > 0.0 && scale.is_finite() && *scale > 0.0) {
                    return bad(format!("gaussian kernel needs sigma > 0 and scale > 0, got sigma={sigma} scale={scale}"));
                }
            }
            Kernel::BSpline { level } => {
                if !(-20..=10).contains(level) {
                    return bad(format!("b-spline level {level} is out of range -20..10"));
                }
            }
            Kernel::Scaled(s, k) => {
                if !(s.is_finite() && *s > 0.0) {
                    return bad(format!("kernel scale factors must be positive, got {s}"));
                }
                k.validate()?;
            }
            Kernel::Sum(ks) => {
                if ks.is_empty() {
                    return bad("an empty kernel sum".into());
                }
                ks.iter().try_for_each(Kernel::validate)?;
            }
            Kernel::Product(a, b) => {
                a.validate()?;
                b.validate()?;
            }
            Kernel::Weighted(r, k) => {
                if !(r.falloff.is_finite() && r.falloff > 0.0) {
                    return bad(format!("region '{}' needs a positive fall-off", r.name));
                }
                if r.balls.iter().any(|(c, rad)| {
                    !(c.iter().all(|v| v.is_finite()) && rad.is_finite() && *rad >= 0.0)
                }) {
                    return bad(format!(
                        "region '{}' has a non-finite centre or a negative radius",
                        r.name
                    ));
                }
                k.validate()?;
            }
            Kernel::Symmetric {
                normal,
                offset,
                inner,
            } => {
                let len = (normal[0].powi(2) + normal[1].powi(2) + normal[2].powi(2)).sqrt();
                if !((len - 1.0).abs() < 1e-9 && offset.is_finite()) {
                    return bad(format!(
                        "symmetry plane normal must have unit length, got {normal:?}"
                    ));
                }
                inner.validate()?;
            }
        }
        Ok(())
    }

    /// Whether every k(x, y) is diagonal, so the 3N×3N matrix splits into three N×N blocks.
    pub fn is_diagonal(&self) -> bool {
        match self {
            Kernel::Gaussian { .. } | Kernel::BSpline { .. } => true,
            Kernel::Scaled(_, k) | Kernel::Weighted(_, k) => k.is_diagonal(),
            Kernel::Sum(ks) => ks.iter().all(Kernel::is_diagonal),
            Kernel::Product(a, b) => a.is_diagonal() || b.is_diagonal(),
            Kernel::Symmetric { normal, inner, .. } => {
                inner.is_diagonal() && normal.iter().filter(|v| **v != 0.0).count() == 1
            }
        }
    }

    pub fn feature_len(&self) -> usize {
        match self {
            Kernel::Gaussian { .. } => 3,
            Kernel::BSpline { .. } => 15,
            Kernel::Scaled(_, k) => k.feature_len(),
            Kernel::Sum(ks) => ks.iter().map(Kernel::feature_len).sum(),
            Kernel::Product(a, b) => a.feature_len() + b.feature_len(),
            Kernel::Weighted(_, k) => 1 + k.feature_len(),
            Kernel::Symmetric { inner, .. } => 2 * inner.feature_len(),
        }
    }

    /// Append the features of `x` to `out` (exactly `feature_len` values).
    pub fn features(&self, x: Point, out: &mut Vec<f64>) {
        match self {
            Kernel::Gaussian { .. } => out.extend_from_slice(&x.p),
            Kernel::BSpline { level } => {
                let c = 2f64.powi(*level);
                for &v in &x.p {
                    let (k0, b) = bspline::basis(v, c);
                    out.push(k0);
                    out.extend_from_slice(&b);
                }
            }
            Kernel::Scaled(_, k) => k.features(x, out),
            Kernel::Sum(ks) => ks.iter().for_each(|k| k.features(x, out)),
            Kernel::Product(a, b) => {
                a.features(x, out);
                b.features(x, out);
            }
            Kernel::Weighted(r, k) => {
                out.push(r.weight(x.p));
                k.features(x, out);
            }
            Kernel::Symmetric {
                normal,
                offset,
                inner,
            } => {
                inner.features(x, out);
                inner.features(
                    Point {
                        p: mirror(x.p, *normal, *offset),
                    },
                    out,
                );
            }
        }
    }

    /// k(x, y) from the features of x and y: the CPU twin of the generated WGSL.
    pub fn eval(&self, fx: &[f64], fy: &[f64]) -> M3 {
        match self {
            Kernel::Gaussian { sigma, scale } => {
                let r2 =
                    (fx[0] - fy[0]).powi(2) + (fx[1] - fy[1]).powi(2) + (fx[2] - fy[2]).powi(2);
                diag(scale * scale * (-r2 / (sigma * sigma)).exp())
            }
            Kernel::BSpline { .. } => {
                let mut v = 1.0;
                for d in 0..3 {
                    let (a, b) = (&fx[5 * d..5 * d + 5], &fy[5 * d..5 * d + 5]);
                    v *= bspline::window_dot(a[0], &a[1..], b[0], &b[1..]);
                }
                diag(v)
            }
            Kernel::Scaled(s, k) => map(k.eval(fx, fy), |v| s * v),
            Kernel::Sum(ks) => {
                let mut acc = [[0.0; 3]; 3];
                let mut o = 0;
                for k in ks {
                    let n = k.feature_len();
                    let m = k.eval(&fx[o..o + n], &fy[o..o + n]);
                    acc = zip(acc, m, |a, b| a + b);
                    o += n;
                }
                acc
            }
            Kernel::Product(a, b) => {
                let n = a.feature_len();
                zip(
                    a.eval(&fx[..n], &fy[..n]),
                    b.eval(&fx[n..], &fy[n..]),
                    |p, q| p * q,
                )
            }
            Kernel::Weighted(_, k) => {
                let w = fx[0] * fy[0];
                map(k.eval(&fx[1..], &fy[1..]), |v| w * v)
            }
            Kernel::Symmetric { normal, inner, .. } => {
                let n = inner.feature_len();
                let direct = inner.eval(&fx[..n], &fy[..n]);
                let mirrored = matmul(reflection(*normal), inner.eval(&fx[..n], &fy[n..]));
                zip(direct, mirrored, |a, b| a + b)
            }
        }
    }

    /// k(x, y) for two points directly (features computed on the fly).
    pub fn k(&self, x: Point, y: Point) -> M3 {
        let (mut fx, mut fy) = (Vec::new(), Vec::new());
        self.features(x, &mut fx);
        self.features(y, &mut fy);
        self.eval(&fx, &fy)
    }

    /// A one-line description for `facemorph info` and logs. Operators are ASCII (`*` as in the
    /// code, `a * b`, `2.0 * k`) because it is stored in statismo files, whose strings readers
    /// take as ASCII; region names are the config's own.
    pub fn describe(&self) -> String {
        match self {
            Kernel::Gaussian { sigma, scale } => format!("gaussian(sigma={sigma}, scale={scale})"),
            Kernel::BSpline { level } => format!("bspline3(level={level})"),
            Kernel::Scaled(s, k) => format!("{s}*{}", k.describe()),
            Kernel::Sum(ks) => format!(
                "({})",
                ks.iter()
                    .map(Kernel::describe)
                    .collect::<Vec<_>>()
                    .join(" + ")
            ),
            Kernel::Product(a, b) => format!("{}*{}", a.describe(), b.describe()),
            Kernel::Weighted(r, k) => format!("w[{}]*{}", r.name, k.describe()),
            Kernel::Symmetric {
                normal,
                offset,
                inner,
            } => {
                format!("sym(n={normal:?}, c={offset}; {})", inner.describe())
            }
        }
    }
}

fn map(m: M3, f: impl Fn(f64) -> f64) -> M3 {
    m.map(|r| r.map(&f))
}

fn zip(a: M3, b: M3, f: impl Fn(f64, f64) -> f64) -> M3 {
    let mut o = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            o[r][c] = f(a[r][c], b[r][c]);
        }
    }
    o
}

fn matmul(a: M3, b: M3) -> M3 {
    let mut o = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            o[r][c] = (0..3).map(|k| a[r][k] * b[k][c]).sum();
        }
    }
    o
}

/// Features of every point, row-major (N × feature_len).
pub fn feature_matrix(k: &Kernel, points: &[Point]) -> Vec<f64> {
    let mut out = Vec::with_capacity(points.len() * k.feature_len());
    for &p in points {
        k.features(p, &mut out);
    }
    out
}

/// Vertices as kernel points.
pub fn vertex_points(positions: &[[f64; 3]]) -> Vec<Point> {
    positions.iter().map(|&p| Point { p }).collect()
}
