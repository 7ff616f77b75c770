//! Similarity transforms x ↦ s·R·x + t: the least-squares fit between corresponding points
//! (Umeyama 1991), applying one and inverting it.

use crate::error::{Error, Result};
use faer::Mat;

/// (R, s, t): rotation (row-major), scale and translation.
pub type Similarity = ([[f64; 3]; 3], f64, [f64; 3]);

/// Least-squares similarity (Umeyama 1991): x ↦ s·R·x + t mapping `from` onto `to`.
pub fn similarity(from: &[[f64; 3]], to: &[[f64; 3]]) -> Result<Similarity> {
    umeyama(from, to, true)
}

/// Least-squares rigid motion x ↦ R·x + t (Umeyama with s = 1).
pub fn rigid(from: &[[f64; 3]], to: &[[f64; 3]]) -> Result<Similarity> {
    umeyama(from, to, false)
}

/// The rotation by `angle` (radians) about the unit `axis` (Rodrigues).
pub fn rotation(axis: [f64; 3], angle: f64) -> [[f64; 3]; 3] {
    let (c, s) = (angle.cos(), angle.sin());
    let [x, y, z] = axis;
    [
        [
            c + x * x * (1.0 - c),
            x * y * (1.0 - c) - z * s,
            x * z * (1.0 - c) + y * s,
        ],
        [
            y * x * (1.0 - c) + z * s,
            c + y * y * (1.0 - c),
            y * z * (1.0 - c) - x * s,
        ],
        [
            z * x * (1.0 - c) - y * s,
            z * y * (1.0 - c) + x * s,
            c + z * z * (1.0 - c),
        ],
    ]
}

/// The points' standard deviations along their principal axes, largest first (mm for mm).
pub fn spread(points: &[[f64; 3]]) -> [f64; 3] {
    let n = points.len().max(1) as f64;
    let mut m = [0.0; 3];
    for q in points {
        for a in 0..3 {
            m[a] += q[a] / n;
        }
    }
    let mut cov = Mat::<f64>::zeros(3, 3);
    for q in points {
        for a in 0..3 {
            for b in 0..3 {
                cov[(a, b)] += (q[a] - m[a]) * (q[b] - m[b]) / n;
            }
        }
    }
    let mut s = match cov.svd() {
        Ok(svd) => {
            let s = svd.S().column_vector();
            [s[0], s[1], s[2]].map(|v| v.max(0.0).sqrt())
        }
        Err(_) => [f64::NAN; 3],
    };
    s.sort_by(|a, b| b.total_cmp(a));
    s
}

/// Why `points` cannot fix a similarity (all at one point, or on a line), or None. A spread
/// below a thousandth of the largest (0.1 mm across 100 mm) counts as none.
pub fn degenerate(points: &[[f64; 3]]) -> Option<&'static str> {
    let s = spread(points);
    let size = points.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    if !s.iter().all(|v| v.is_finite()) {
        Some("have no finite spread")
    } else if s[0] <= 1e-9 * size.max(1e-300) || s[0] == 0.0 {
        Some("all lie at one point")
    } else if s[1] < 1e-3 * s[0] {
        Some("all lie on a line")
    } else {
        None
    }
}

fn umeyama(from: &[[f64; 3]], to: &[[f64; 3]], with_scale: bool) -> Result<Similarity> {
    if from.len() != to.len() || from.len() < 3 {
        return Err(Error::msg(
            "a similarity needs at least three corresponding points",
        ));
    }
    for (which, p) in [("source", from), ("target", to)] {
        if let Some(why) = degenerate(p) {
            return Err(Error::msg(format!(
                "the {which} points of a similarity {why}: it needs three points not on a line"
            )));
        }
    }
    let n = from.len() as f64;
    let mean = |p: &[[f64; 3]]| {
        let mut m = [0.0; 3];
        for q in p {
            for a in 0..3 {
                m[a] += q[a] / n;
            }
        }
        m
    };
    let (mf, mt) = (mean(from), mean(to));
    let mut cov = Mat::<f64>::zeros(3, 3);
    let mut var = 0.0;
    for (f, t) in from.iter().zip(to) {
        for a in 0..3 {
            var += (f[a] - mf[a]).powi(2) / n;
            for b in 0..3 {
                cov[(a, b)] += (t[a] - mt[a]) * (f[b] - mf[b]) / n;
            }
        }
    }
    let svd = cov
        .svd()
        .map_err(|_| Error::msg("similarity: SVD failed"))?;
    let (u, v, s) = (svd.U(), svd.V(), svd.S().column_vector());
    let det = |m: faer::MatRef<f64>| {
        m[(0, 0)] * (m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(2, 1)])
            - m[(0, 1)] * (m[(1, 0)] * m[(2, 2)] - m[(1, 2)] * m[(2, 0)])
            + m[(0, 2)] * (m[(1, 0)] * m[(2, 1)] - m[(1, 1)] * m[(2, 0)])
    };
    let sign = if det(u) * det(v) < 0.0 { -1.0 } else { 1.0 };
    let d = [1.0, 1.0, sign];
    let mut r = [[0.0; 3]; 3];
    for (a, row) in r.iter_mut().enumerate() {
        for (b, e) in row.iter_mut().enumerate() {
            *e = (0..3).map(|k| u[(a, k)] * d[k] * v[(b, k)]).sum();
        }
    }
    let scale = if with_scale {
        (s[0] + s[1] + sign * s[2]) / var
    } else {
        1.0
    };
    let mut t = [0.0; 3];
    for a in 0..3 {
        t[a] = mt[a] - scale * (0..3).map(|b| r[a][b] * mf[b]).sum::<f64>();
    }
    Ok((r, scale, t))
}

/// s·R·p + t.
pub fn apply(sim: &Similarity, p: [f64; 3]) -> [f64; 3] {
    let (r, s, t) = sim;
    let mut o = [0.0; 3];
    for a in 0..3 {
        o[a] = s * (0..3).map(|b| r[a][b] * p[b]).sum::<f64>() + t[a];
    }
    o
}

/// The inverse map x ↦ R^T·(x − t)/s.
pub fn invert(s: &Similarity) -> Similarity {
    let (r, sc, t) = s;
    let mut rt = [[0.0; 3]; 3];
    for a in 0..3 {
        for b in 0..3 {
            rt[a][b] = r[b][a];
        }
    }
    let inv = 1.0 / sc;
    let mut ti = [0.0; 3];
    for a in 0..3 {
        ti[a] = -inv * (0..3).map(|b| rt[a][b] * t[b]).sum::<f64>();
    }
    (rt, inv, ti)
}

/// A covariance of points mapped by the similarity: (sR)·C·(sR)ᵀ.
pub fn transform_covariance(sim: &Similarity, c: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let (r, s, _) = sim;
    let mut rc = [[0.0; 3]; 3];
    for a in 0..3 {
        for b in 0..3 {
            rc[a][b] = (0..3).map(|k| r[a][k] * c[k][b]).sum::<f64>();
        }
    }
    let mut o = [[0.0; 3]; 3];
    for a in 0..3 {
        for b in 0..3 {
            o[a][b] = s * s * (0..3).map(|k| rc[a][k] * r[b][k]).sum::<f64>();
        }
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invert_undoes_apply_and_covariances_scale_with_the_square() {
        let from = [
            [0.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [0.0, 10.0, 0.0],
            [0.0, 0.0, 10.0],
        ];
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let to: Vec<[f64; 3]> = from
            .iter()
            .map(|p| {
                [
                    2.0 * (c * p[0] - s * p[1]) + 1.0,
                    2.0 * (s * p[0] + c * p[1]) - 4.0,
                    2.0 * p[2] + 7.0,
                ]
            })
            .collect();
        let sim = similarity(&from, &to).unwrap();
        assert!((sim.1 - 2.0).abs() < 1e-12);
        let back = invert(&sim);
        for (p, q) in from.iter().zip(&to) {
            let r = apply(&back, *q);
            assert!((0..3).all(|a| (r[a] - p[a]).abs() < 1e-9));
        }
        // An isotropic 1 mm² covariance at the target is (1/2)² mm² in the source frame.
        let cv = transform_covariance(&back, &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        for a in 0..3 {
            for b in 0..3 {
                let want = if a == b { 0.25 } else { 0.0 };
                assert!((cv[a][b] - want).abs() < 1e-12);
            }
        }
    }
}
