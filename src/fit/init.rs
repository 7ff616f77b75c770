//! A first pose from the 2-D landmarks and the model's mean landmarks in 3-D, without hand work:
//! an affine camera by least squares (the scaled-orthographic rows give the rotation, their scale
//! the distance), then Levenberg–Marquardt on the perspective reprojection error over yaw, pitch,
//! roll and translation. The landmark chain starts here.

use crate::render::camera::Camera;
use crate::render::pose::Pose;
use glam::{DMat3, DVec3};

pub use crate::render::pose::angles;

fn residuals(camera: &Camera, pose: &Pose, model: &[[f64; 3]], image: &[[f64; 2]]) -> Vec<f64> {
    let mut r = Vec::with_capacity(2 * model.len());
    for (x, u) in model.iter().zip(image) {
        match camera.project(pose.apply(*x)) {
            Some((p, _)) => r.extend([p[0] - u[0], p[1] - u[1]]),
            None => r.extend([1e4, 1e4]),
        }
    }
    r
}

fn with(p: [f64; 6]) -> Pose {
    Pose {
        yaw: p[0],
        pitch: p[1],
        roll: p[2],
        translation: [p[3], p[4], p[5]],
    }
}

/// The affine estimate refined by Levenberg–Marquardt; at least 4 correspondences.
pub fn pose_from_landmarks(
    camera: &Camera,
    model: &[[f64; 3]],
    image: &[[f64; 2]],
) -> Option<Pose> {
    if model.len() < 4 || model.len() != image.len() {
        return None;
    }
    let c = camera.centre_px();
    let f = camera.focal_px();
    let mut ata = [[0.0; 4]; 4];
    let (mut bu, mut bv) = ([0.0; 4], [0.0; 4]);
    for (x, u) in model.iter().zip(image) {
        let row = [x[0], x[1], x[2], 1.0];
        let (du, dv) = (u[0] - c[0], -(u[1] - c[1]));
        for i in 0..4 {
            for j in 0..4 {
                ata[i][j] += row[i] * row[j];
            }
            bu[i] += row[i] * du;
            bv[i] += row[i] * dv;
        }
    }
    let a1 = crate::dense::solve(ata, bu)?;
    let a2 = crate::dense::solve(ata, bv)?;
    let (v1, v2) = (
        DVec3::new(a1[0], a1[1], a1[2]),
        DVec3::new(a2[0], a2[1], a2[2]),
    );
    let s = 0.5 * (v1.length() + v2.length());
    if s.is_nan() || s <= 0.0 {
        return None;
    }
    let mut r1 = v1.normalize();
    let mut r2 = (v2 - v2.dot(r1) * r1).normalize();
    // The face's +z must point at the camera; the affine fit cannot tell, so choose that.
    if r1.cross(r2).z < 0.0 {
        r1.z = -r1.z;
        r2.z = -r2.z;
    }
    let r3 = r1.cross(r2);
    let r = DMat3::from_cols(r1, r2, r3).transpose();
    let (yaw, pitch, roll) = angles(r);
    let w = f / s;
    let mut p = [yaw, pitch, roll, a1[3] / s, a2[3] / s, -w];
    // Levenberg–Marquardt with a forward-difference Jacobian.
    let cost = |p: &[f64; 6]| {
        residuals(camera, &with(*p), model, image)
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
    };
    let mut lambda = 1e-3;
    let mut current = cost(&p);
    for _ in 0..100 {
        let r0 = residuals(camera, &with(p), model, image);
        let steps = [
            1e-6,
            1e-6,
            1e-6,
            1e-4 * w.abs().max(1.0),
            1e-4 * w.abs().max(1.0),
            1e-4 * w.abs().max(1.0),
        ];
        let mut jac = vec![[0.0; 6]; r0.len()];
        for k in 0..6 {
            let mut q = p;
            q[k] += steps[k];
            let rk = residuals(camera, &with(q), model, image);
            for (i, row) in jac.iter_mut().enumerate() {
                row[k] = (rk[i] - r0[i]) / steps[k];
            }
        }
        let mut jtj = [[0.0; 6]; 6];
        let mut jtr = [0.0; 6];
        for (row, ri) in jac.iter().zip(&r0) {
            for a in 0..6 {
                jtr[a] += row[a] * ri;
                for b in 0..6 {
                    jtj[a][b] += row[a] * row[b];
                }
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut m = jtj;
            for a in 0..6 {
                m[a][a] *= 1.0 + lambda;
                m[a][a] += 1e-12;
            }
            let Some(d) = crate::dense::solve(m, jtr.map(|v| -v)) else {
                break;
            };
            let mut q = p;
            for k in 0..6 {
                q[k] += d[k];
            }
            let cq = cost(&q);
            if cq < current {
                let rel = (current - cq) / current.max(1e-300);
                p = q;
                current = cq;
                lambda = (lambda * 0.3).max(1e-9);
                improved = rel > 1e-10;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let pose = with(p);
    (pose.translation[2] < 0.0 && p.iter().all(|v| v.is_finite())).then_some(pose)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_turned_pose_from_its_projections() {
        let model: Vec<[f64; 3]> = (0..30)
            .map(|i| {
                let t = i as f64 * 0.7;
                [
                    60.0 * t.sin(),
                    70.0 * (1.3 * t).cos(),
                    30.0 * (0.5 * t).sin() + 20.0,
                ]
            })
            .collect();
        let cam = Camera::new(384, 384);
        for (yaw, pitch, roll) in [(0.6, -0.1, 0.05), (-0.75, 0.2, -0.1), (0.0, 0.0, 0.0)] {
            let truth = Pose {
                yaw,
                pitch,
                roll,
                translation: [10.0, -5.0, -600.0],
            };
            let image: Vec<[f64; 2]> = model
                .iter()
                .map(|x| cam.project(truth.apply(*x)).unwrap().0)
                .collect();
            let p = pose_from_landmarks(&cam, &model, &image).unwrap();
            assert!((p.yaw - yaw).abs() < 1e-4, "{p:?}");
            assert!(
                (p.pitch - pitch).abs() < 1e-4 && (p.roll - roll).abs() < 1e-4,
                "{p:?}"
            );
            assert!((p.translation[2] + 600.0).abs() < 0.1, "{p:?}");
            let r = Pose {
                yaw,
                pitch,
                roll,
                translation: [0.0; 3],
            }
            .rotation();
            let (y, pi, ro) = angles(r);
            assert!(
                (y - yaw).abs() < 1e-12 && (pi - pitch).abs() < 1e-12 && (ro - roll).abs() < 1e-12
            );
        }
    }
}
