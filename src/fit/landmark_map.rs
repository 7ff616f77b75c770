//! The maximum of p(shape, expression, pose | landmarks): Levenberg–Marquardt on the landmark
//! term and the coefficients' N(0, I) prior together, with the focal length held. A random walk's
//! best sample lies, in the many directions the landmarks leave free, as far out as any prior
//! sample (|α| ~ √n), which adds a random face's worth of shape; the maximum leaves them at the
//! mean.

use super::params::Parameters;
use super::posterior::Posterior;
use crate::render::pose::Pose;

/// Pose parameters solved beside the coefficients: yaw, pitch, roll, translation. Not the
/// perspective (distance with the focal length scaled alike): left free, the maximum runs off to
/// an orthographic camera (focal lengths 7000× james's), since the landmarks hardly tell it.
const POSE: usize = 6;

fn with_pose(p: &Parameters, x: &[f64]) -> Parameters {
    let mut q = p.clone();
    q.scene.pose = Pose {
        yaw: x[0],
        pitch: x[1],
        roll: x[2],
        translation: [x[3], x[4], x[5]],
    };
    q
}

fn pose_vector(p: &Parameters) -> [f64; POSE] {
    let o = &p.scene.pose;
    [
        o.yaw,
        o.pitch,
        o.roll,
        o.translation[0],
        o.translation[1],
        o.translation[2],
    ]
}

/// ½ Σ |q − l|² / σ² + ½ |α|² + the prior's other terms: −ln posterior without the image.
fn cost(post: &Posterior, p: &Parameters) -> f64 {
    -post.filter_terms(p).filter()
}

/// Weighted landmark residuals (q − l)/σᵢ, two per landmark; None when one is behind the camera.
fn residuals(post: &Posterior, p: &Parameters) -> Option<Vec<f64>> {
    let mut r = Vec::with_capacity(2 * post.landmarks.len());
    for (q, l) in post.project(p).iter().zip(&post.landmarks) {
        let q = (*q)?;
        let d = [q[0] - l.target[0], q[1] - l.target[1]];
        r.extend(l.noise.rows(post.sigma).map(|w| w[0] * d[0] + w[1] * d[1]));
    }
    Some(r)
}

/// `p` moved to the posterior's maximum over shape, expression and pose, from `p`; at most
/// `iterations` accepted steps.
pub fn solve(post: &Posterior, p: &Parameters, iterations: usize) -> Parameters {
    let (ns, ne) = (post.model.shape_rank, post.model.expression_rank);
    let k = ns + ne;
    let n = k + POSE;
    let mut current = p.clone();
    let mut c0 = cost(post, &current);
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        let Some(r0) = residuals(post, &current) else {
            break;
        };
        // Jacobian of the whitened residuals: the coefficients' columns (shape, then
        // expression) analytically, the pose's by central differences.
        let m = r0.len();
        let mut jac = faer::Mat::<f64>::zeros(m, n);
        let columns = post.landmark_jacobian(&current);
        for (l, landmark) in post.landmarks.iter().enumerate() {
            let (jx, jy) = (&columns[2 * l], &columns[2 * l + 1]);
            for (w, row) in landmark.noise.rows(post.sigma).iter().enumerate() {
                for c in 0..k {
                    jac[(2 * l + w, c)] = row[0] * jx[c] + row[1] * jy[c];
                }
            }
        }
        let x0 = pose_vector(&current);
        for j in 0..POSE {
            let h = if j < 3 { 1e-5 } else { 1e-3 };
            let mut xp = x0;
            let mut xm = x0;
            xp[j] += h;
            xm[j] -= h;
            let (Some(rp), Some(rm)) = (
                residuals(post, &with_pose(&current, &xp)),
                residuals(post, &with_pose(&current, &xm)),
            ) else {
                continue;
            };
            for i in 0..m {
                jac[(i, k + j)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        // Normal equations of ½|r + Jδ|² + ½|α + δ_α|².
        let r = faer::Mat::<f64>::from_fn(m, 1, |i, _| r0[i]);
        let mut jtj = jac.transpose() * &jac;
        let jtr = jac.transpose() * &r;
        let alpha: Vec<f64> = current
            .shape
            .iter()
            .chain(&current.expression)
            .copied()
            .collect();
        let mut g: Vec<f64> = (0..n).map(|a| jtr[(a, 0)]).collect();
        for a in 0..k {
            jtj[(a, a)] += 1.0;
            g[a] += alpha[a];
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut h = jtj.clone();
            for a in 0..n {
                h[(a, a)] += lambda * jtj[(a, a)].max(1e-9);
            }
            let Ok(chol) = h.llt(faer::Side::Lower) else {
                lambda *= 10.0;
                continue;
            };
            let rhs = faer::Mat::<f64>::from_fn(n, 1, |i, _| -g[i]);
            let d = faer::linalg::solvers::Solve::solve(&chol, &rhs);
            let mut next = current.clone();
            for a in 0..ns {
                next.shape[a] += d[(a, 0)];
            }
            for a in 0..ne {
                next.expression[a] += d[(ns + a, 0)];
            }
            let mut x = x0;
            for (j, v) in x.iter_mut().enumerate() {
                *v += d[(k + j, 0)];
            }
            next = with_pose(&next, &x);
            let c1 = cost(post, &next);
            if c1 < c0 {
                improved = (c0 - c1) > 1e-9 * c0.abs().max(1.0);
                current = next;
                c0 = c1;
                lambda = (lambda * 0.3).max(1e-9);
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    current
}
