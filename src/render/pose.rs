//! Pose of the face in front of the camera: a rotation by yaw (about the face's vertical y axis),
//! pitch (about x) and roll (about the viewing axis z), then a translation, in mm.
//! x_eye = T + Rz(roll)·Rx(pitch)·Ry(yaw)·x_model — the head turns (yaw) in its own frame first,
//! so yaw stays a left/right turn whatever the pitch. The model's frame is the morphable model's:
//! x to the face's left as seen by the camera, y up, z out of the face towards the viewer.

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Radians.
    pub yaw: f64,
    pub pitch: f64,
    pub roll: f64,
    /// mm, eye space (the face is in front of the camera at negative z).
    pub translation: [f64; 3],
}

impl Default for Pose {
    /// Frontal, 1 m in front of the camera.
    fn default() -> Self {
        Pose {
            yaw: 0.0,
            pitch: 0.0,
            roll: 0.0,
            translation: [0.0, 0.0, -1000.0],
        }
    }
}

impl Pose {
    pub fn rotation(&self) -> DMat3 {
        DMat3::from_rotation_z(self.roll)
            * DMat3::from_rotation_x(self.pitch)
            * DMat3::from_rotation_y(self.yaw)
    }

    /// Model point → eye space.
    /// ∂ℓ/∂(yaw, pitch, roll) from ∂ℓ/∂R (row i, column j of the rotation).
    pub fn angle_gradient(&self, d_rotation: &[[f64; 3]; 3]) -> [f64; 3] {
        let (cy, sy) = (self.yaw.cos(), self.yaw.sin());
        let (cp, sp) = (self.pitch.cos(), self.pitch.sin());
        let (cr, sr) = (self.roll.cos(), self.roll.sin());
        let rz = DMat3::from_rotation_z(self.roll);
        let rx = DMat3::from_rotation_x(self.pitch);
        let ry = DMat3::from_rotation_y(self.yaw);
        // Derivatives of the elementary rotations (glam's matrices are column-major).
        let dry = DMat3::from_cols(
            DVec3::new(-sy, 0.0, -cy),
            DVec3::ZERO,
            DVec3::new(cy, 0.0, -sy),
        );
        let drx = DMat3::from_cols(
            DVec3::ZERO,
            DVec3::new(0.0, -sp, cp),
            DVec3::new(0.0, -cp, -sp),
        );
        let drz = DMat3::from_cols(
            DVec3::new(-sr, cr, 0.0),
            DVec3::new(-cr, -sr, 0.0),
            DVec3::ZERO,
        );
        let pair = |m: DMat3| -> f64 {
            (0..3)
                .map(|i| (0..3).map(|j| m.col(j)[i] * d_rotation[i][j]).sum::<f64>())
                .sum()
        };
        [
            pair(rz * rx * dry),
            pair(rz * drx * ry),
            pair(drz * rx * ry),
        ]
    }

    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        (self.rotation() * DVec3::from(p) + DVec3::from(self.translation)).to_array()
    }
}

/// yaw, pitch, roll of R = Rz(roll)·Rx(pitch)·Ry(yaw) (`Pose::rotation`).
pub fn angles(r: DMat3) -> (f64, f64, f64) {
    // Row 2 of R is row 2 of Rx·Ry: (−cos p sin y, sin p, cos p cos y).
    let m = |i: usize, j: usize| r.col(j)[i];
    let pitch = m(2, 1).clamp(-1.0, 1.0).asin();
    let yaw = (-m(2, 0)).atan2(m(2, 2));
    let roll = (-m(0, 1)).atan2(m(1, 1));
    (yaw, pitch, roll)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_turns_the_nose_sideways_and_pitch_lifts_it() {
        let nose = [0.0, 0.0, 100.0];
        let mut pose = Pose {
            translation: [0.0; 3],
            ..Pose::default()
        };
        pose.yaw = std::f64::consts::FRAC_PI_2;
        let p = pose.apply(nose);
        assert!((p[0] - 100.0).abs() < 1e-9 && p[2].abs() < 1e-9, "{p:?}");
        pose.yaw = 0.0;
        pose.pitch = -std::f64::consts::FRAC_PI_2;
        let p = pose.apply(nose);
        assert!((p[1] - 100.0).abs() < 1e-9 && p[2].abs() < 1e-9, "{p:?}");
        // A rotation: lengths kept, determinant 1.
        pose.yaw = 0.3;
        pose.roll = -0.7;
        let r = pose.rotation();
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        let q = pose.apply([1.0, 2.0, 3.0]);
        assert!((DVec3::from(q).length() - 14f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn angle_gradient_matches_finite_differences() {
        let pose = Pose {
            yaw: 0.4,
            pitch: -0.2,
            roll: 0.15,
            translation: [0.0; 3],
        };
        // ℓ(R) = Σ_ij W_ij R_ij, so ∂ℓ/∂R = W.
        let w = [[0.3, -1.2, 0.5], [2.0, 0.1, -0.7], [-0.4, 0.9, 1.5]];
        let l = |p: &Pose| {
            let r = p.rotation();
            (0..3)
                .map(|i| (0..3).map(|j| w[i][j] * r.col(j)[i]).sum::<f64>())
                .sum::<f64>()
        };
        let g = pose.angle_gradient(&w);
        let h = 1e-6;
        for (k, gk) in g.iter().enumerate() {
            let (mut a, mut b) = (pose, pose);
            match k {
                0 => (a.yaw += h, b.yaw -= h),
                1 => (a.pitch += h, b.pitch -= h),
                _ => (a.roll += h, b.roll -= h),
            };
            let fd = (l(&a) - l(&b)) / (2.0 * h);
            assert!((fd - gk).abs() < 1e-7, "angle {k}: {gk} vs {fd}");
        }
    }
}
