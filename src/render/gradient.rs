//! The image term's gradient with respect to the instance's vertex positions (model space), vertex
//! colours and the light, for MAP steps of the fit: the adjoint of `shade` at a fixed visibility buffer, plus the two ways
//! a moving surface changes the image that a fixed buffer cannot differentiate.
//!
//! - **Shading**: colour → colour transform → Lambertian SH → interpolated eye normal → vertex
//!   normals → the area-weighted face normals' cross products → positions (exact adjoint).
//! - **Flow**: a surface point moving by d on screen carries its colour, so a pixel then sees
//!   c(x − d) ≈ c(x) − ∇c · d; ∇c by central differences of the rendering over covered
//!   neighbours (across an occluding contour too, where it stands for the contour's motion).
//! - **Silhouette**: where a covered pixel borders an uncovered one, moving the contour outward
//!   by one pixel adds the face term at the contour (the mean of the covered pixel's term and the
//!   term the neighbour would have with the covered pixel's colour) — the edge-sampling estimate
//!   of the coverage derivative.
//!
//! Colours and light enter smoothly (exact adjoint at fixed visibility).
//!
//! Flow and silhouette give a screen-space gradient per pixel, pulled back through the pinhole
//! projection at the pixel's surface point and shared by its triangle's corners by barycentrics.

use super::instance::Adjacency;
use super::likelihood::Target;
use super::morphable::Basis;
use super::raster::{Frame, Visibility};
use super::scene::View;
use super::shade::{self, Shaded, LUMINANCE};
use crate::vec3::{add, cross, dot, scale, sub};
use rayon::prelude::*;

pub struct Inputs<'a> {
    pub view: &'a View,
    pub frame: &'a Frame,
    /// Model-space instance, xyz per vertex.
    pub positions: &'a [f32],
    pub colors: &'a [f32],
    pub triangles: &'a [[u32; 3]],
    pub adjacency: &'a Adjacency,
    pub vis: &'a Visibility,
    pub target: &'a Target,
}

/// What one pixel hands to its triangle's corners (eye space).
struct Share {
    triangle: u32,
    position: [[f64; 3]; 3],
    normal: [[f64; 3]; 3],
    color: [[f64; 3]; 3],
    light: [[f64; 3]; 9],
}

/// ∂ℓ/∂ of everything an image term depends on smoothly.
pub struct Gradient {
    /// Per vertex, model space.
    pub positions: Vec<[f64; 3]>,
    /// Per vertex colour (before shading).
    pub colors: Vec<[f64; 3]>,
    /// Per scene light coefficient (the SH radiance, `ShLight::coefficients`).
    pub light: [[f64; 3]; 9],
    /// ∂ℓ/∂R (row i, column j) and ∂ℓ/∂t of the pose eye = R · model + t.
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
}

fn f64s(v: [f32; 3]) -> [f64; 3] {
    v.map(|x| x as f64)
}

/// ∂ℓ/∂(vertex positions, vertex colours, light) of Σ over face pixels of their term.
pub fn gradient(x: &Inputs) -> Gradient {
    let (w, h) = (x.vis.width, x.vis.height);
    let shaded: Vec<Option<Shaded>> = (0..w * h)
        .into_par_iter()
        .with_min_len(1024)
        .map(|i| shade::shade_pixel(x.view, x.frame, x.colors, x.triangles, x.vis, i))
        .collect();
    let shares: Vec<Share> = (0..w * h)
        .into_par_iter()
        .with_min_len(1024)
        .filter_map(|i| pixel_share(x, &shaded, i))
        .collect();
    let n = x.positions.len() / 3;
    let r = x.view.rotation;
    // Eye → model: the transpose of the pose's rotation.
    let back = |g: [f64; 3]| -> [f64; 3] {
        [0, 1, 2].map(|j| (0..3).map(|i| r[i][j] as f64 * g[i]).sum())
    };
    let mut position = vec![[0.0; 3]; n];
    let mut normal = vec![[0.0; 3]; n];
    let mut colors = vec![[0.0; 3]; n];
    let mut light = [[0.0; 3]; 9];
    for s in &shares {
        let tri = x.triangles[s.triangle as usize];
        for k in 0..3 {
            let v = tri[k] as usize;
            position[v] = add(position[v], s.position[k]);
            normal[v] = add(normal[v], s.normal[k]);
            colors[v] = add(colors[v], s.color[k]);
        }
        for j in 0..9 {
            light[j] = add(light[j], s.light[j]);
        }
    }
    // The pose: eye positions R·x + t and eye normals R·n.
    let mut rotation = [[0.0; 3]; 3];
    let mut translation = [0.0; 3];
    for v in 0..n {
        let xv = f64s([
            x.positions[3 * v],
            x.positions[3 * v + 1],
            x.positions[3 * v + 2],
        ]);
        let nv = back(f64s([
            x.frame.normals[v][0],
            x.frame.normals[v][1],
            x.frame.normals[v][2],
        ]));
        translation = add(translation, position[v]);
        for i in 0..3 {
            for j in 0..3 {
                rotation[i][j] += position[v][i] * xv[j] + normal[v][i] * nv[j];
            }
        }
    }
    let position: Vec<[f64; 3]> = position.into_iter().map(back).collect();
    let normal: Vec<[f64; 3]> = normal.into_iter().map(back).collect();
    // The view's light has the Lambert factors folded in.
    let k = super::sh_light::lambert_constants();
    for (j, l) in light.iter_mut().enumerate() {
        *l = scale(*l, k[j]);
    }
    Gradient {
        positions: add_normal_adjoint(x, &normal, position),
        colors,
        light,
        rotation,
        translation,
    }
}

/// Pulls ∂ℓ/∂(unit vertex normal) back through `instance::normals` onto the positions.
fn add_normal_adjoint(
    x: &Inputs,
    normal: &[[f64; 3]],
    mut position: Vec<[f64; 3]>,
) -> Vec<[f64; 3]> {
    let p = |v: u32| {
        let i = 3 * v as usize;
        f64s([x.positions[i], x.positions[i + 1], x.positions[i + 2]])
    };
    let face = |t: [u32; 3]| {
        let [a, b, c] = t.map(p);
        (sub(b, a), sub(c, a))
    };
    let a = x.adjacency;
    // ∂ℓ/∂s_v for the unnormalised sum s_v of the vertex's face normals.
    let per_sum: Vec<[f64; 3]> = (0..normal.len())
        .into_par_iter()
        .map(|v| {
            let g = normal[v];
            if g == [0.0; 3] {
                return g;
            }
            let mut s = [0.0; 3];
            for &t in &a.triangles[a.offsets[v] as usize..a.offsets[v + 1] as usize] {
                let (e1, e2) = face(x.triangles[t as usize]);
                s = add(s, cross(e1, e2));
            }
            let len = dot(s, s).sqrt();
            if len == 0.0 {
                return [0.0; 3];
            }
            let n = scale(s, 1.0 / len);
            scale(sub(g, scale(n, dot(n, g))), 1.0 / len)
        })
        .collect();
    for &t in x.triangles {
        let g = t
            .iter()
            .fold([0.0; 3], |acc, &v| add(acc, per_sum[v as usize]));
        if g == [0.0; 3] {
            continue;
        }
        let (e1, e2) = face(t);
        // c = e1 × e2: g·(de1 × e2) = de1·(e2 × g), g·(e1 × de2) = de2·(g × e1).
        let d1 = cross(e2, g);
        let d2 = cross(g, e1);
        let [i0, i1, i2] = t.map(|v| v as usize);
        position[i1] = add(position[i1], d1);
        position[i2] = add(position[i2], d2);
        position[i0] = sub(position[i0], add(d1, d2));
    }
    position
}

fn pixel_share(x: &Inputs, shaded: &[Option<Shaded>], i: usize) -> Option<Share> {
    let s = shaded[i]?;
    let v = x.view;
    let (w, h) = (x.vis.width, x.vis.height);
    let observed = x.target.colors[i];
    let background = x.target.background[i];
    let c = f64s(s.color);
    let o = f64s(observed);
    let d2: f64 = (0..3).map(|k| (c[k] - o[k]).powi(2)).sum();
    let fg = v.likelihood[0] as f64 - d2 * v.likelihood[1] as f64;
    let occlusion = v.likelihood[3] != 0.0;
    let active = !occlusion || fg >= background as f64 + v.likelihood[2] as f64;
    // ∂ term / ∂ colour (0 where clamped or where the pixel counts as background).
    let dc: [f64; 3] = std::array::from_fn(|k| {
        let clamped = s.color[k] <= 0.0 || s.color[k] >= 1.0;
        if active && !clamped {
            -2.0 * v.likelihood[1] as f64 * (c[k] - o[k])
        } else {
            0.0
        }
    });
    let term = shade::face_term(v, s.color, observed, background) as f64;

    // Screen-space gradient: flow and silhouette.
    let (px, py) = (i % w, i / w);
    let at = |x: isize, y: isize| -> Option<usize> {
        (x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h)
            .then(|| y as usize * w + x as usize)
    };
    let mut g = [0.0f64; 2];
    for (axis, (ex, ey)) in [(1isize, 0isize), (0, 1)].into_iter().enumerate() {
        let fwd = at(px as isize + ex, py as isize + ey);
        let bwd = at(px as isize - ex, py as isize - ey);
        let colour = |j: Option<usize>| j.and_then(|j| shaded[j].map(|s| f64s(s.color)));
        let grad = match (colour(fwd), colour(bwd)) {
            (Some(a), Some(b)) => Some([0, 1, 2].map(|k| 0.5 * (a[k] - b[k]))),
            (Some(a), None) => Some([0, 1, 2].map(|k| a[k] - c[k])),
            (None, Some(b)) => Some([0, 1, 2].map(|k| c[k] - b[k])),
            (None, None) => None,
        };
        if let Some(grad) = grad {
            g[axis] -= (0..3).map(|k| dc[k] * grad[k]).sum::<f64>();
        }
        for (j, sign) in [(fwd, 1.0), (bwd, -1.0)] {
            let Some(j) = j else { continue };
            if shaded[j].is_some() {
                continue;
            }
            let gained =
                shade::face_term(v, s.color, x.target.colors[j], x.target.background[j]) as f64;
            g[axis] += sign * 0.5 * (term + gained);
        }
    }

    // The pixel's surface point in eye space, where the projection is pulled back.
    let f = v.translation_focal[3] as f64;
    let [cx, cy] = [v.centre_near_far[0] as f64, v.centre_near_far[1] as f64];
    let depth = s.depth as f64;
    let ex = (px as f64 + 0.5 - cx) * depth / f;
    let ey = -(py as f64 + 0.5 - cy) * depth / f;
    let point = super::camera::pull_back(f, [ex, ey, -depth], g);

    // Shading: colour → lit → shading → SH polynomial → unit normal → interpolated normal.
    let [g0, g1, g2, k] = v.gain_contrast.map(|x| x as f64);
    let gain = [g0, g1, g2];
    let lum = LUMINANCE.map(|x| x as f64);
    let through: f64 = (0..3).map(|ch| dc[ch] * gain[ch]).sum::<f64>() * (1.0 - k);
    let dlit: [f64; 3] = std::array::from_fn(|j| dc[j] * gain[j] * k + through * lum[j]);
    let dshade: [f64; 3] = std::array::from_fn(|ch| dlit[ch] * s.albedo[ch] as f64);
    let dalbedo: [f64; 3] = std::array::from_fn(|ch| dlit[ch] * s.shading[ch] as f64);
    let poly = super::sh_light::polynomial(f64s(s.normal));
    let light: [[f64; 3]; 9] = std::array::from_fn(|j| scale(dshade, poly[j]));
    let dpoly: [f64; 9] = std::array::from_fn(|j| {
        (0..3)
            .map(|ch| dshade[ch] * v.light[j][ch] as f64)
            .sum::<f64>()
    });
    let [nx, ny, nz] = f64s(s.normal);
    let dn = [
        dpoly[3] + dpoly[4] * ny + dpoly[7] * nz + 2.0 * dpoly[8] * nx,
        dpoly[1] + dpoly[4] * nx + dpoly[5] * nz - 2.0 * dpoly[8] * ny,
        dpoly[2] + dpoly[5] * ny + 6.0 * dpoly[6] * nz + dpoly[7] * nx,
    ];
    let tri = x.triangles[s.triangle as usize];
    let mut raw = [0.0; 3];
    for kk in 0..3 {
        let nv = x.frame.normals[tri[kk] as usize];
        raw = add(
            raw,
            scale([nv[0], nv[1], nv[2]].map(|x| x as f64), s.bary[kk] as f64),
        );
    }
    let len = dot(raw, raw).sqrt();
    let n = [nx, ny, nz];
    let draw = if len > 0.0 {
        scale(sub(dn, scale(n, dot(n, dn))), 1.0 / len)
    } else {
        [0.0; 3]
    };
    Some(Share {
        triangle: s.triangle,
        position: s.bary.map(|b| scale(point, b as f64)),
        normal: s.bary.map(|b| scale(draw, b as f64)),
        color: s.bary.map(|b| scale(dalbedo, b as f64)),
        light,
    })
}

/// ∂ℓ/∂α for the basis's coefficients from ∂ℓ/∂(vertex position).
pub fn coefficients(basis: &Basis, vertex: &[[f64; 3]]) -> Vec<f64> {
    (0..basis.rank())
        .into_par_iter()
        .map(|k| {
            basis
                .column(k)
                .chunks_exact(3)
                .zip(vertex)
                .map(|(u, g)| u[0] as f64 * g[0] + u[1] as f64 * g[1] + u[2] as f64 * g[2])
                .sum()
        })
        .collect()
}
