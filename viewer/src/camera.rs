//! The orbit camera: a perspective view of a bounding sphere (the [`Frame`]), turned by yaw and
//! pitch, zoomed by narrowing the field of view and panned in the image plane.
//!
//! The matrices here are what the shader multiplies by (`shaders/mesh.wgsl`); [`Camera::project`]
//! is their host twin, used to place landmark labels on the rendered image.

use glam::{DMat4, DVec3, DVec4, Mat4};

/// Vertical field of view at zoom 1 (degrees): narrow enough that a face is not distorted.
pub const FOV_DEG: f64 = 30.0;

/// What the camera looks at: positions are uploaded relative to `centre` (f32 keeps sub-µm
/// precision near the face that way), and the view fits a sphere of `radius`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub centre: [f64; 3],
    pub radius: f64,
}

impl Frame {
    /// Bounding sphere (box centre, farthest point) of the finite points.
    pub fn fit<'a>(points: impl Iterator<Item = &'a [f64; 3]> + Clone) -> Frame {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points.clone().filter(|p| p.iter().all(|c| c.is_finite())) {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if lo[0] > hi[0] {
            return Frame {
                centre: [0.0; 3],
                radius: 1.0,
            };
        }
        let centre = [0, 1, 2].map(|k| (lo[k] + hi[k]) / 2.0);
        let radius = points
            .filter(|p| p.iter().all(|c| c.is_finite()))
            .map(|p| {
                (0..3)
                    .map(|k| (p[k] - centre[k]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max);
        Frame {
            centre,
            radius: if radius > 0.0 { radius } else { 1.0 },
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub yaw_deg: f64,
    pub pitch_deg: f64,
    /// > 0; 2 shows half the field of view.
    pub zoom: f64,
    /// Image-plane shift of the view centre, in units of the frame radius.
    pub pan: [f64; 2],
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            yaw_deg: 0.0,
            pitch_deg: 0.0,
            zoom: 1.0,
            pan: [0.0, 0.0],
        }
    }
}

impl Camera {
    pub fn orbit(&mut self, dx_deg: f64, dy_deg: f64) {
        self.yaw_deg = (self.yaw_deg + dx_deg + 180.0).rem_euclid(360.0) - 180.0;
        self.pitch_deg = (self.pitch_deg + dy_deg).clamp(-89.0, 89.0);
    }

    pub fn zoom_by(&mut self, factor: f64) {
        self.zoom = (self.zoom * factor).clamp(0.25, 50.0);
    }

    /// Pan by a drag of (dx, dy) fractions of the view's height, so that the surface at the
    /// frame centre follows the pointer.
    pub fn pan_by(&mut self, dx: f64, dy: f64) {
        // The view is 2·tan(fov/2)·distance high at the centre's depth, in radius units.
        let height = 2.0 * half_tan(self.zoom) * distance(1.0);
        self.pan[0] -= dx * height;
        self.pan[1] += dy * height;
        let limit = 2.0;
        for p in &mut self.pan {
            *p = p.clamp(-limit, limit);
        }
    }

    /// World (relative to the frame centre) to camera: Rx(pitch)·Ry(−yaw), then back by the
    /// viewing distance and the pan. The camera looks down −z, y up; yaw 0 sees the face's +z side.
    pub fn view(&self, frame: &Frame) -> DMat4 {
        let r = DMat4::from_rotation_x(self.pitch_deg.to_radians())
            * DMat4::from_rotation_y(-self.yaw_deg.to_radians());
        let t = DMat4::from_translation(DVec3::new(
            -self.pan[0] * frame.radius,
            -self.pan[1] * frame.radius,
            -distance(frame.radius),
        ));
        t * r
    }

    /// Perspective for a view `aspect` = width / height wide, depth 0..1 as wgpu wants.
    pub fn projection(&self, frame: &Frame, aspect: f64) -> DMat4 {
        // Narrow views keep the whole sphere: fit the smaller of the two angles.
        let t = half_tan(self.zoom) / aspect.min(1.0);
        let d = distance(frame.radius);
        let near = (d - 2.0 * frame.radius).max(0.05 * frame.radius);
        let far = d + 2.0 * frame.radius;
        // Right-handed, looking down −z, depth 0 at `near` and 1 at `far`.
        let r = far / (near - far);
        DMat4::from_cols(
            DVec4::new(1.0 / (t * aspect), 0.0, 0.0, 0.0),
            DVec4::new(0.0, 1.0 / t, 0.0, 0.0),
            DVec4::new(0.0, 0.0, r, -1.0),
            DVec4::new(0.0, 0.0, r * near, 0.0),
        )
    }

    /// Host twin of the vertex shader: the image position (fractions, y down) of `p` (relative
    /// to the frame centre) shifted by `shift` in camera space, or None behind the camera.
    pub fn project(
        &self,
        frame: &Frame,
        aspect: f64,
        p: [f64; 3],
        shift: [f64; 3],
    ) -> Option<[f64; 2]> {
        let cam = self.view(frame) * DVec4::new(p[0], p[1], p[2], 1.0)
            + DVec4::new(shift[0], shift[1], shift[2], 0.0);
        let clip = self.projection(frame, aspect) * cam;
        (clip.w > 0.0).then(|| [0.5 + 0.5 * clip.x / clip.w, 0.5 - 0.5 * clip.y / clip.w])
    }

    /// The two matrices as the shader's f32 uniforms.
    pub fn matrices(&self, frame: &Frame, aspect: f64) -> (Mat4, Mat4) {
        (
            self.view(frame).as_mat4(),
            self.projection(frame, aspect).as_mat4(),
        )
    }
}

/// tan of half the vertical field of view at `zoom`.
fn half_tan(zoom: f64) -> f64 {
    (FOV_DEG.to_radians() / 2.0).tan() / zoom
}

/// Viewing distance at which a sphere of `radius` fills the zoom-1 view with a 5% margin.
pub fn distance(radius: f64) -> f64 {
    1.05 * radius / (FOV_DEG.to_radians() / 2.0).sin()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_frame_sphere_fills_the_view_and_orbiting_keeps_the_centre() {
        let frame = Frame::fit([[0.0, 0.0, 0.0], [10.0, 20.0, 4.0]].iter());
        assert_eq!(frame.centre, [5.0, 10.0, 2.0]);
        let mut c = Camera::default();
        for aspect in [0.5, 1.0, 2.0] {
            // The sphere's top (or side, for tall views) lands inside the image, near its edge.
            let top = c
                .project(&frame, aspect, [0.0, frame.radius, 0.0], [0.0; 3])
                .unwrap();
            let side = c
                .project(&frame, aspect, [frame.radius, 0.0, 0.0], [0.0; 3])
                .unwrap();
            let inner = (0.5 - top[1]).max(side[0] - 0.5);
            assert!(
                top[1] > 0.0 && side[0] < 1.0 && inner > 0.4,
                "{aspect}: {top:?} {side:?}"
            );
        }
        c.orbit(35.0, -20.0);
        let centre = c.project(&frame, 1.5, [0.0; 3], [0.0; 3]).unwrap();
        assert!((centre[0] - 0.5).abs() < 1e-12 && (centre[1] - 0.5).abs() < 1e-12);
        // Positive yaw brings the +x side towards the viewer.
        let mut c = Camera::default();
        c.orbit(90.0, 0.0);
        let v = c.view(&frame) * DVec4::new(frame.radius, 0.0, 0.0, 1.0);
        assert!(v.z > -distance(frame.radius) + 0.99 * frame.radius);
    }

    #[test]
    fn zoom_and_pan_move_points_as_the_pointer_does() {
        let frame = Frame::fit([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]].iter());
        let mut c = Camera::default();
        let p = [0.3, 0.2, 0.0];
        let a = c.project(&frame, 1.0, p, [0.0; 3]).unwrap();
        c.zoom_by(2.0);
        let b = c.project(&frame, 1.0, p, [0.0; 3]).unwrap();
        assert!(((b[0] - 0.5) / (a[0] - 0.5) - 2.0).abs() < 1e-9);
        // A drag of 10% of the height to the right moves the centre 10% right.
        c.pan_by(0.1, -0.05);
        let m = c.project(&frame, 1.0, [0.0; 3], [0.0; 3]).unwrap();
        assert!(
            (m[0] - 0.6).abs() < 1e-9 && (m[1] - 0.45).abs() < 1e-9,
            "{m:?}"
        );
    }
}
