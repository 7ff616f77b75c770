//! CPU twin of `shaders/shade_likelihood.wgsl`: per covered pixel, perspective-correct
//! interpolation of the eye-space normal and the albedo, Lambertian SH shading, the colour
//! transform, then the pixel's likelihood term (see `likelihood`). The shader reduces the terms per
//! strip of 8 pixels and 32 strips in f32, and the host adds those in f64; this twin adds pixels
//! in f64. The twin splits a pixel into its `Surface` (barycentrics and normal: geometry only,
//! kept in `Surfaces` until the next rasterization) and `finish` (albedo, light, colour
//! transform), so proposals of light, colour transform or colour coefficients skip the first:
//! the same expressions in the same order as the shader's single pass.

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
    let s = surface_at(frame, triangles, t, i % vis.width, i / vis.width)?;
    Some(finish(view, colors, &s))
}

/// What a covered pixel's shading takes from the geometry alone: it holds until the next
/// rasterization, so a new light, colour transform or albedo re-shades from it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    pub triangle: u32,
    pub vertices: [u32; 3],
    pub bary: [f32; 3],
    pub depth: f32,
    pub normal: [f32; 3],
}

pub fn surface_at(
    frame: &Frame,
    triangles: &[[u32; 3]],
    t: u32,
    x: usize,
    y: usize,
) -> Option<Surface> {
    let tri = triangles[t as usize];
    let s = raster::setup(&frame.screen, tri)?;
    let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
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
    for k in 0..3 {
        let v = tri[k] as usize;
        for ch in 0..3 {
            n[ch] += bary[k] * frame.normals[v][ch];
        }
    }
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    let n = if len > 0.0 {
        n.map(|x| x / len)
    } else {
        [0.0, 0.0, 1.0]
    };
    Some(Surface {
        triangle: t,
        vertices: tri,
        bary,
        depth: 1.0 / sum,
        normal: n,
    })
}

/// Albedo, SH shading and the colour transform on a pixel's surface.
pub fn finish(view: &View, colors: &[f32], s: &Surface) -> Shaded {
    let mut albedo = [0f32; 3];
    for k in 0..3 {
        let v = s.vertices[k] as usize;
        for ch in 0..3 {
            albedo[ch] += s.bary[k] * colors[3 * v + ch];
        }
    }
    let poly = sh_light::polynomial(s.normal);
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
    Shaded {
        triangle: s.triangle,
        bary: s.bary,
        depth: s.depth,
        normal: s.normal,
        albedo,
        shading,
        color,
    }
}

/// Every covered pixel's (index, surface), in bands of `BAND` rows: each band's vector keeps its
/// allocation between rasterizations.
#[derive(Clone, Debug, Default)]
pub struct Surfaces {
    bands: Vec<Vec<(u32, Surface)>>,
}

const BAND: usize = 8;

impl Surfaces {
    pub fn update(&mut self, frame: &Frame, triangles: &[[u32; 3]], vis: &Visibility) {
        let w = vis.width;
        self.bands.resize_with(vis.height.div_ceil(BAND), Vec::new);
        self.bands.par_iter_mut().enumerate().for_each(|(b, band)| {
            band.clear();
            for y in b * BAND..((b + 1) * BAND).min(vis.height) {
                for (x, &id) in vis.ids[y * w..(y + 1) * w].iter().enumerate() {
                    if id == 0 {
                        continue;
                    }
                    if let Some(s) = surface_at(frame, triangles, vis.triangles - id, x, y) {
                        band.push(((y * w + x) as u32, s));
                    }
                }
            }
        });
    }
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

/// Σ over face pixels of their term (f64) and the number of face pixels, from their `surfaces`.
pub fn face_sum(view: &View, colors: &[f32], surfaces: &Surfaces, target: &Target) -> (f64, u32) {
    surfaces
        .bands
        .par_iter()
        .map(|band| {
            let sum: f64 = band
                .iter()
                .map(|(i, s)| {
                    let i = *i as usize;
                    let c = finish(view, colors, s).color;
                    face_term(view, c, target.colors[i], target.background[i]) as f64
                })
                .sum();
            (sum, band.len() as u32)
        })
        .reduce(|| (0.0, 0), |x, y| (x.0 + y.0, x.1 + y.1))
}
