//! The 3D view: a camera, the mesh to draw (built from the open document and the UI state), and
//! the CPU preview renderer of the library turning it into an image.
//!
//! Orbit (yaw/pitch) re-renders; zoom renders at a higher resolution (in steps, capped) and pan
//! only moves the window of that image that is shown, so panning never re-renders. Landmarks
//! are projected with the same orthographic fit the renderer uses (its documented rule: the
//! bounding box of the rotated mesh with `MARGIN` on each side).

use facemorph::render::preview::{self, View, MARGIN};
use image::RgbImage;

/// Largest side of a rendered image.
pub const MAX_RENDER: u32 = 2048;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub yaw_deg: f64,
    pub pitch_deg: f64,
    /// ≥ 1: the shown part of the image is 1/zoom of it.
    pub zoom: f64,
    /// Centre of the shown window in image fractions (0.5, 0.5 = centred).
    pub pan: [f64; 2],
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            yaw_deg: 0.0,
            pitch_deg: 0.0,
            zoom: 1.0,
            pan: [0.5, 0.5],
        }
    }
}

impl Camera {
    pub fn view(&self) -> View {
        View {
            yaw_deg: self.yaw_deg,
            pitch_deg: self.pitch_deg,
        }
    }
    pub fn orbit(&mut self, dx_deg: f64, dy_deg: f64) {
        self.yaw_deg = (self.yaw_deg + dx_deg + 180.0).rem_euclid(360.0) - 180.0;
        self.pitch_deg = (self.pitch_deg + dy_deg).clamp(-89.0, 89.0);
    }
    pub fn zoom_by(&mut self, factor: f64) {
        self.zoom = (self.zoom * factor).clamp(1.0, 16.0);
        self.clamp_pan();
    }
    /// Pan by a fraction of the shown window.
    pub fn pan_by(&mut self, dx: f64, dy: f64) {
        self.pan[0] -= dx / self.zoom;
        self.pan[1] -= dy / self.zoom;
        self.clamp_pan();
    }
    fn clamp_pan(&mut self) {
        let h = 0.5 / self.zoom;
        for p in &mut self.pan {
            *p = p.clamp(h, 1.0 - h);
        }
    }
    /// The shown window of the image, [u0, v0, u1, v1] in fractions.
    pub fn uv(&self) -> [f64; 4] {
        let h = 0.5 / self.zoom;
        [
            self.pan[0] - h,
            self.pan[1] - h,
            self.pan[0] + h,
            self.pan[1] + h,
        ]
    }
    /// Render size for a view `panel_px` pixels wide: the zoom is rounded up to a power of two
    /// so that zooming re-renders only at each doubling.
    pub fn render_size(&self, panel_px: u32) -> u32 {
        let z = self.zoom.max(1.0).log2().ceil().exp2();
        ((panel_px.max(16) as f64 * z) as u32).min(MAX_RENDER)
    }
}

/// A mesh ready to draw.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
    pub colours: Option<Vec<[f32; 3]>>,
    /// Vertices used for the projection fit (the renderer fits to all positions).
    pub fit_count: usize,
}

impl Scene {
    pub fn new(
        positions: Vec<[f64; 3]>,
        triangles: Vec<[u32; 3]>,
        colours: Option<Vec<[f32; 3]>>,
    ) -> Self {
        let fit_count = positions.len();
        Scene {
            positions,
            triangles,
            colours,
            fit_count,
        }
    }

    /// Two meshes side by side in the view: `b` moves to the right of `a` (along the camera's
    /// right axis) by `a`'s width plus a 10% gap. Colours default to grey where one is missing.
    pub fn side_by_side(a: Scene, b: Scene, view: &View) -> Scene {
        let r = rotation(view);
        let xs = |s: &Scene| {
            s.positions
                .iter()
                .map(|p| r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2])
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                    (lo.min(x), hi.max(x))
                })
        };
        let (alo, ahi) = xs(&a);
        let (blo, _) = xs(&b);
        let shift = ahi - blo + 0.1 * (ahi - alo);
        let right = [r[0][0], r[0][1], r[0][2]];
        let moved: Vec<[f64; 3]> = b
            .positions
            .iter()
            .map(|p| [0, 1, 2].map(|k| p[k] + shift * right[k]))
            .collect();
        Scene::overlay(
            a,
            Scene {
                positions: moved,
                ..b
            },
        )
    }

    /// Both meshes in one scene (depth-tested against each other).
    pub fn overlay(a: Scene, b: Scene) -> Scene {
        let n = a.positions.len() as u32;
        let grey = [preview::GREY; 3];
        let colours = if a.colours.is_some() || b.colours.is_some() {
            let ca = a.colours.unwrap_or_else(|| vec![grey; a.positions.len()]);
            let cb = b.colours.unwrap_or_else(|| vec![grey; b.positions.len()]);
            Some([ca, cb].concat())
        } else {
            None
        };
        let mut positions = a.positions;
        positions.extend(b.positions);
        let mut triangles = a.triangles;
        triangles.extend(b.triangles.iter().map(|t| t.map(|i| i + n)));
        let fit_count = positions.len();
        Scene {
            positions,
            triangles,
            colours,
            fit_count,
        }
    }

    pub fn render(&self, size: u32, view: &View) -> RgbImage {
        preview::render(
            &self.positions,
            &self.triangles,
            self.colours.as_deref(),
            size,
            view,
        )
    }

    /// Image-fraction coordinates (0..1, y down) of `points` in an image of this scene.
    pub fn project(&self, points: &[[f64; 3]], view: &View) -> Vec<[f64; 2]> {
        let r = rotation(view);
        let rot = |p: &[f64; 3]| [0, 1].map(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2]);
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in self.positions[..self.fit_count]
            .iter()
            .filter(|p| p.iter().all(|c| c.is_finite()))
        {
            let q = rot(p);
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        }
        let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let scale = if extent > 0.0 {
            (1.0 - 2.0 * MARGIN) / extent
        } else {
            1.0
        };
        let c = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        points
            .iter()
            .map(|p| {
                let q = rot(p);
                [0.5 + (q[0] - c[0]) * scale, 0.5 - (q[1] - c[1]) * scale]
            })
            .collect()
    }
}

/// The preview renderer's rotation (documented there as Rx(pitch)·Ry(−yaw)).
pub fn rotation(view: &View) -> [[f64; 3]; 3] {
    let (sy, cy) = view.yaw_deg.to_radians().sin_cos();
    let (sp, cp) = view.pitch_deg.to_radians().sin_cos();
    [
        [cy, 0.0, -sy],
        [-sp * sy, cp, -sp * cy],
        [cp * sy, sp, cp * cy],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zoom_renders_only_at_doublings_and_pan_stays_inside() {
        let mut c = Camera::default();
        assert_eq!(c.render_size(400), 400);
        c.zoom_by(1.5);
        assert_eq!(c.render_size(400), 800);
        c.zoom_by(1.2);
        assert_eq!(c.render_size(400), 800);
        c.pan_by(10.0, -10.0);
        let uv = c.uv();
        assert!(uv[0] >= 0.0 && uv[2] <= 1.0 + 1e-12 && uv[1] >= 0.0 && uv[3] <= 1.0 + 1e-12);
        c.zoom_by(1000.0);
        assert_eq!(c.render_size(400), MAX_RENDER);
    }

    #[test]
    fn projection_matches_the_renderer() {
        // A single triangle; its projected vertices must land on drawn pixels.
        let s = Scene::new(
            vec![[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0]],
            vec![[0, 1, 2]],
            None,
        );
        let view = View::default();
        let img = s.render(100, &view);
        let centroid = s.project(&[[10.0 / 3.0, 10.0 / 3.0, 0.0]], &view)[0];
        let px = img.get_pixel((centroid[0] * 100.0) as u32, (centroid[1] * 100.0) as u32);
        assert_ne!(px.0, preview::BACKGROUND);
        let corner = s.project(&[[0.0, 0.0, 0.0]], &view)[0];
        assert!((corner[0] - MARGIN).abs() < 1e-9 && (corner[1] - (1.0 - MARGIN)).abs() < 1e-9);
    }
}
