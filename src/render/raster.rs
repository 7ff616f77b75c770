//! CPU twin of `shaders/transform.wgsl` and `shaders/raster.wgsl`: vertices into pixels, then a
//! visibility buffer. The shader's pass 1 keeps each pixel's nearest depth with an atomic max of
//! the interpolated 1/w (positive f32s order as their bits); pass 2 writes the triangle whose
//! depth equals the kept one (ties go to the lowest triangle index); the twin does both in one
//! pass (`raster`). It evaluates the same f32 expressions in the same order as the shader, so the
//! buffers agree except where the device contracts a multiply-add differently — on triangle
//! edges and exact depth ties.
//!
//! A pixel is covered when its centre is inside or on the triangle (all three edge functions
//! ≥ 0). Triangles are two-sided; those with a vertex before the near plane or past the far one
//! are not drawn (no clipping: a face is far from the lens). Each triangle loops over its pixel
//! bounding box, so the work per shader invocation is the triangle's size: fine for face meshes
//! at fitting resolutions.

use super::scene::View;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// Eye-space data per vertex for the raster and shading passes.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// (x px, y px, 1/w, 1 if drawable else 0).
    pub screen: Vec<[f32; 4]>,
    /// Unit normals in eye space (xyz, 0).
    pub normals: Vec<[f32; 4]>,
}

/// Per pixel: the kept depth key (bits of 1/w, 0 = nothing) and the triangle (`count − index`, 0 =
/// nothing, so the buffer clears to zeros and a max keeps the lowest index).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Visibility {
    pub width: usize,
    pub height: usize,
    pub depth: Vec<u32>,
    pub ids: Vec<u32>,
    pub triangles: u32,
}

impl Visibility {
    /// The triangle index covering pixel `i`.
    pub fn triangle(&self, i: usize) -> Option<u32> {
        let v = self.ids[i];
        (v != 0).then(|| self.triangles - v)
    }

    pub fn covered(&self) -> usize {
        self.ids.iter().filter(|&&v| v != 0).count()
    }
}

pub fn transform(view: &View, positions: &[f32], normals: &[[f32; 3]]) -> Frame {
    let r = view.rotation;
    let [tx, ty, tz, f] = view.translation_focal;
    let [cx, cy, near, far] = view.centre_near_far;
    let rot = |p: [f32; 3]| -> [f32; 3] {
        [0, 1, 2].map(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2])
    };
    let (screen, normals) = positions
        .par_chunks_exact(3)
        .zip(normals.par_iter())
        .map(|(p, n)| {
            let q = rot([p[0], p[1], p[2]]);
            let e = [q[0] + tx, q[1] + ty, q[2] + tz];
            let w = -e[2];
            let inv = 1.0 / w;
            let ok = w >= near && w <= far;
            let s = [
                cx + f * e[0] * inv,
                cy - f * e[1] * inv,
                inv,
                if ok { 1.0 } else { 0.0 },
            ];
            let m = rot(*n);
            (s, [m[0], m[1], m[2], 0.0])
        })
        .unzip();
    Frame { screen, normals }
}

/// A triangle ready to scan: corners in the order that makes its area positive, with their
/// vertex slots (0, 1, 2 of the triangle) so interpolation finds the right attributes.
#[derive(Clone, Copy, Debug)]
pub struct Setup {
    pub corners: [[f32; 4]; 3],
    pub slots: [usize; 3],
    pub area: f32,
}

pub fn edge(a: [f32; 4], b: [f32; 4], px: f32, py: f32) -> f32 {
    (b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0])
}

pub fn setup(screen: &[[f32; 4]], tri: [u32; 3]) -> Option<Setup> {
    let [a, b, c] = tri.map(|v| screen[v as usize]);
    if a[3] == 0.0 || b[3] == 0.0 || c[3] == 0.0 {
        return None;
    }
    let area = edge(a, b, c[0], c[1]);
    if area == 0.0 || !area.is_finite() {
        return None;
    }
    Some(if area > 0.0 {
        Setup {
            corners: [a, b, c],
            slots: [0, 1, 2],
            area,
        }
    } else {
        Setup {
            corners: [a, c, b],
            slots: [0, 2, 1],
            area: -area,
        }
    })
}

/// Screen-space barycentrics (λ of corners 0, 1, 2 in setup order) at a pixel centre, or None
/// outside.
pub fn inside(s: &Setup, px: f32, py: f32) -> Option<[f32; 3]> {
    let [a, b, c] = s.corners;
    let e0 = edge(b, c, px, py);
    let e1 = edge(c, a, px, py);
    let e2 = edge(a, b, px, py);
    (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0).then(|| [e0 / s.area, e1 / s.area, e2 / s.area])
}

/// Interpolated 1/w (the depth key, larger = nearer).
pub fn depth_key(s: &Setup, l: [f32; 3]) -> f32 {
    l[0] * s.corners[0][2] + l[1] * s.corners[1][2] + l[2] * s.corners[2][2]
}

/// Inclusive pixel ranges whose centres the triangle's box holds, clamped to the image.
pub fn pixel_box(s: &Setup, width: usize, height: usize) -> Option<[usize; 4]> {
    let xs = s.corners.map(|c| c[0]);
    let ys = s.corners.map(|c| c[1]);
    let lo_x = (xs[0].min(xs[1]).min(xs[2]) - 0.5).ceil().max(0.0);
    let hi_x = (xs[0].max(xs[1]).max(xs[2]) - 0.5)
        .floor()
        .min(width as f32 - 1.0);
    let lo_y = (ys[0].min(ys[1]).min(ys[2]) - 0.5).ceil().max(0.0);
    let hi_y = (ys[0].max(ys[1]).max(ys[2]) - 0.5)
        .floor()
        .min(height as f32 - 1.0);
    (lo_x <= hi_x && lo_y <= hi_y).then_some([
        lo_x as usize,
        hi_x as usize,
        lo_y as usize,
        hi_y as usize,
    ])
}

fn scan(s: &Setup, width: usize, height: usize, mut visit: impl FnMut(usize, u32)) {
    if let Some([x0, x1, y0, y1]) = pixel_box(s, width, height) {
        for y in y0..=y1 {
            for x in x0..=x1 {
                if let Some(l) = inside(s, x as f32 + 0.5, y as f32 + 0.5) {
                    visit(y * width + x, depth_key(s, l).to_bits());
                }
            }
        }
    }
}

/// Both passes of the shader in one: a pixel keeps the largest (depth key, count − index) pair,
/// which is the nearest depth and, among triangles at exactly that depth, the lowest index: what
/// the shader's second pass writes. One 64-bit atomic per pixel halves the scanning (WGSL has no
/// 64-bit atomics, hence two passes there).
pub fn raster(view: &View, screen: &[[f32; 4]], triangles: &[[u32; 3]]) -> Visibility {
    let mut vis = Visibility::default();
    raster_into(view, screen, triangles, &mut vec![], &mut vis);
    vis
}

/// `raster` into `vis`, with `keys` as the per-pixel scratch: both keep their allocations
/// between calls (a fit rasterizes thousands of times; fresh buffers cost page faults).
pub fn raster_into(
    view: &View,
    screen: &[[f32; 4]],
    triangles: &[[u32; 3]],
    keys: &mut Vec<AtomicU64>,
    vis: &mut Visibility,
) {
    let (w, h) = (view.width(), view.height());
    // Zero on entry: new entries are, and the read-out below leaves every key at zero.
    keys.resize_with(w * h, || AtomicU64::new(0));
    let n = triangles.len() as u32;
    triangles
        .par_iter()
        .enumerate()
        .with_min_len(256)
        .for_each(|(ti, t)| {
            if let Some(s) = setup(screen, *t) {
                let id = (n - ti as u32) as u64;
                scan(&s, w, h, |i, key| {
                    keys[i].fetch_max((key as u64) << 32 | id, Ordering::Relaxed);
                });
            }
        });
    vis.width = w;
    vis.height = h;
    vis.triangles = n;
    vis.depth.resize(w * h, 0);
    vis.ids.resize(w * h, 0);
    (&mut vis.depth, &mut vis.ids)
        .into_par_iter()
        .zip(keys.par_iter_mut())
        .with_min_len(4096)
        .for_each(|((d, id), k)| {
            let k = std::mem::take(k.get_mut());
            *d = (k >> 32) as u32;
            *id = k as u32;
        });
}
