//! CPU twin of `shaders/shade_likelihood.wgsl`: per covered pixel, perspective-correct
//! interpolation of the eye-space normal and the albedo, Lambertian SH shading, the colour
//! transform, then the pixel's likelihood term (see `likelihood`). The shader reduces the terms per
//! strip of 8 pixels and 32 strips in f32, and the host adds those in f64; this twin adds pixels
//! in f64.

use super::likelihood::Target;
use super::raster::{self, Frame, Visibility};
use super::scene::View;
use super::sh_light;
use rayon::prelude::*;

/// Everything known about one covered pixel (the EXR layers).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shaded {
    pub triangle: u32,
    /// Perspective-correct barycentrics of the triangle's vertices 0, 1, 2.
    pub bary: [f32; 3],
    /// Distance along the view axis (mm).
    pub depth: f32,
    pub normal: [f32; 3],
    pub albedo: [f32; 3],
    pub shading: [f32; 3],
    /// After the colour transform, clamped to [0, 1].
    pub color: [f32; 3],
}

pub const LUMINANCE: [f32; 3] = [0.299, 0.587, 0.114];

pub fn shade_pixel(
    view: &View,
    frame: &Frame,
    colors: &[f32],
    triangles: &[[u32; 3]],
    vis: &Visibility,
    i: usize,
) -> Option<Shaded> {
    let t = vis.triangle(i)?;
    let tri = triangles[t as usize];
    let s = raster::setup(&frame.screen, tri)?;
    let (px, py) = ((i % vis.width) as f32 + 0.5, (i / vis.width) as f32 + 0.5);
    let [a, b, c] = s.corners;
    let l = [
        raster::edge(b, c, px, py) / s.area,
        raster::edge(c, a, px, py) / s.area,
        raster::edge(a, b, px, py) / s.area,
    ];
    let q = [l[0] * a[2], l[1] * b[2], l[2] * c[2]];
    let sum = q[0] + q[1] + q[2];
    let mut bary = [0f32; 3];
    for k in 0..3 {
        bary[s.slots[k]] = q[k] / sum;
    }
    let mut n = [0f32; 3];
    let mut albedo = [0f32; 3];
    for k in 0..3 {
        let v = tri[k] as usize;
        for ch in 0..3 {
            n[ch] += bary[k] * frame.normals[v][ch];
            albedo[ch] += bary[k] * colors[3 * v + ch];
        }
    }
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    let n = if len > 0.0 {
        n.map(|x| x / len)
    } else {
        [0.0, 0.0, 1.0]
    };
    let poly = sh_light::polynomial(n);
    let mut shading = [0f32; 3];
    for j in 0..9 {
        for ch in 0..3 {
            shading[ch] += poly[j] * view.light[j][ch];
        }
    }
    let lit = [0, 1, 2].map(|ch| albedo[ch] * shading[ch]);
    let lum = LUMINANCE[0] * lit[0] + LUMINANCE[1] * lit[1] + LUMINANCE[2] * lit[2];
    let [g0, g1, g2, contrast] = view.gain_contrast;
    let gain = [g0, g1, g2];
    let color = [0, 1, 2].map(|ch| {
        (gain[ch] * (contrast * lit[ch] + (1.0 - contrast) * lum) + view.offset[ch]).clamp(0.0, 1.0)
    });
    Some(Shaded {
        triangle: t,
        bary,
        depth: 1.0 / sum,
        normal: n,
        albedo,
        shading,
        color,
    })
}

/// The face pixels' likelihood term of one pixel (0 for background), from the view's constants.
pub fn face_term(view: &View, color: [f32; 3], observed: [f32; 3], background: f32) -> f32 {
    let d = [0, 1, 2].map(|ch| color[ch] - observed[ch]);
    let fg = view.likelihood[0] - (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) * view.likelihood[1];
    if view.likelihood[3] != 0.0 {
        fg.max(background + view.likelihood[2]) - background
    } else {
        fg - background
    }
}

/// Σ over face pixels of their term (f64) and the number of face pixels.
pub fn face_sum(
    view: &View,
    frame: &Frame,
    colors: &[f32],
    triangles: &[[u32; 3]],
    vis: &Visibility,
    target: &Target,
) -> (f64, u32) {
    (0..vis.ids.len())
        .into_par_iter()
        .with_min_len(1024)
        .filter_map(|i| {
            let s = shade_pixel(view, frame, colors, triangles, vis, i)?;
            Some(face_term(view, s.color, target.colors[i], target.background[i]) as f64)
        })
        .fold(|| (0.0, 0u32), |(a, n), v| (a + v, n + 1))
        .reduce(|| (0.0, 0), |x, y| (x.0 + y.0, x.1 + y.1))
}
