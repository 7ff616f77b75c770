//! Pinhole camera (scalismo-faces' `Camera`): focal length and sensor width in mm, principal point
//! as a pixel offset from the image centre, near/far clip distances. The camera sits at the origin
//! looking down −z with y up (OpenGL's eye space); image pixels run x right, y down, with the
//! origin at the top-left corner of the top-left pixel, so pixel (i, j) has its centre at
//! (i + ½, j + ½).

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Focal length in mm.
    pub focal_length: f64,
    /// Sensor width in mm; the height follows from the image's aspect (square pixels).
    pub sensor_width: f64,
    /// Principal point, pixels right / down of the image centre.
    pub principal_point: [f64; 2],
    /// Clip distances in mm: points nearer than `near` or farther than `far` are not drawn.
    pub near: f64,
    pub far: f64,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// scalismo-faces' default lens (7.5 mm on a 7.2 mm-wide sensor) for an image of this size.
    pub fn new(width: u32, height: u32) -> Self {
        Camera {
            focal_length: 7.5,
            sensor_width: 7.2,
            principal_point: [0.0, 0.0],
            near: 10.0,
            far: 1e7,
            width,
            height,
        }
    }

    /// A camera with the given focal length and principal point in pixels (sensor width kept at
    /// the default, the focal length in mm following from it).
    pub fn from_pixels(width: u32, height: u32, focal_px: f64, centre: [f64; 2]) -> Self {
        let mut c = Camera::new(width, height);
        c.focal_length = focal_px * c.sensor_width / width as f64;
        c.principal_point = [
            centre[0] - 0.5 * width as f64,
            centre[1] - 0.5 * height as f64,
        ];
        c
    }

    /// Focal length in pixels.
    pub fn focal_px(&self) -> f64 {
        self.focal_length / self.sensor_width * self.width as f64
    }

    /// Principal point in pixel coordinates.
    pub fn centre_px(&self) -> [f64; 2] {
        [
            0.5 * self.width as f64 + self.principal_point[0],
            0.5 * self.height as f64 + self.principal_point[1],
        ]
    }

    /// Pixel coordinates and distance along the view axis of an eye-space point; None behind the
    /// near plane or past the far plane.
    pub fn project(&self, p: [f64; 3]) -> Option<([f64; 2], f64)> {
        let w = -p[2];
        if !(w >= self.near && w <= self.far) {
            return None;
        }
        let f = self.focal_px();
        let c = self.centre_px();
        Some(([c[0] + f * p[0] / w, c[1] - f * p[1] / w], w))
    }

    /// The same camera for an image scaled by `s` (a crop's resampling).
    /// ∂ℓ/∂(eye-space point) from ∂ℓ/∂(pixel position) of the projection at eye point `e`.
    pub fn pull_back(&self, e: [f64; 3], d: [f64; 2]) -> [f64; 3] {
        pull_back(self.focal_px(), e, d)
    }

    pub fn scaled(&self, s: f64) -> Self {
        Camera {
            principal_point: [self.principal_point[0] * s, self.principal_point[1] * s],
            width: (self.width as f64 * s).round().max(1.0) as u32,
            height: (self.height as f64 * s).round().max(1.0) as u32,
            ..*self
        }
    }
}

/// `Camera::pull_back` for a focal length in pixels: x = c + f·e_x/w, y = c − f·e_y/w, w = −e_z.
pub fn pull_back(focal_px: f64, e: [f64; 3], d: [f64; 2]) -> [f64; 3] {
    let (f, w) = (focal_px, -e[2]);
    [
        d[0] * f / w,
        -d[1] * f / w,
        (d[0] * e[0] - d[1] * e[1]) * f / (w * w),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projects_the_optical_axis_to_the_principal_point_and_scales_with_distance() {
        let mut c = Camera::new(200, 100);
        c.principal_point = [3.0, -2.0];
        let (p, w) = c.project([0.0, 0.0, -500.0]).unwrap();
        assert_eq!(p, [103.0, 48.0]);
        assert_eq!(w, 500.0);
        // 10 mm right and up at 500 mm: f·10/500 pixels right and up (y down in the image).
        let (q, _) = c.project([10.0, 10.0, -500.0]).unwrap();
        let f = 7.5 / 7.2 * 200.0;
        assert!((q[0] - (103.0 + f * 0.02)).abs() < 1e-12);
        assert!((q[1] - (48.0 - f * 0.02)).abs() < 1e-12);
        assert!(c.project([0.0, 0.0, 5.0]).is_none());
        assert!(c.project([0.0, 0.0, -1.0]).is_none());
    }
}
