//! MAP steps on shape, expression, colour and light before the image chain. Random walks over a hundred and
//! more shape and expression coefficients barely leave the landmark fit within the chain's
//! budget, while the image prefers the true shape by thousands of ln units; so the chain starts
//! from an L-BFGS ascent of the ln posterior (prior + landmarks + weighted image term), jointly
//! with the appearance (fitted alone, the colour absorbs what the shape gets wrong), whose image
//! gradient comes from `render::gradient` (fixed visibility, flow and silhouette terms) on
//! a CPU rendering at a fraction of the fitting resolution. Each step is kept only when the
//! exact posterior — the chain's own renderer at full resolution — rises (backtracking), so an
//! approximate gradient can slow the ascent but never make the start worse.
//!
//! Off by default (`--refine-steps 0`). Measured on `bench fit` (ICT-built model, 4 faces, 2000 +
//! 4000 steps, no occlusion prior), full − landmark-only shape error: whole mask −0.34 ± 0.18 mm
//! with 60 steps vs −0.40 ± 0.18 without, face region −0.42 ± 0.36 vs −0.12 ± 0.16; 60 steps cost
//! ~2.5 s. Without an occlusion prior the contour's one-pixel jumps cost ~100 ln units each and
//! stop the ascent within ~10 steps; with one (ρ = 0.01) it climbs further (a known face:
//! coefficient error 1.71 → 0.97, yaw error 0.08 → 0.001 rad, `tests/fit.rs`).

use super::face::FitModel;
use super::params::Parameters;
use super::posterior::Posterior;
use super::reduced::Reduced;
use crate::error::Result;
use crate::render::likelihood::PixelModel;
use image::RgbImage;

/// What the ascent did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Report {
    pub iterations: usize,
    /// Exact posterior evaluations (line search included).
    pub evaluations: usize,
    /// ln posterior before and after.
    pub start: f64,
    pub end: f64,
}

pub struct Refine(Reduced);

/// L-BFGS memory.
const MEMORY: usize = 8;

/// The ascent's unit of pose angles (rad): with angles in 0.01 rad and translations in mm, a
/// unit step moves the face by about as much as a unit step of a shape coefficient.
const ANGLE: f64 = 0.01;

impl Refine {
    /// Gradients from `crop_image` downsampled by `factor`.
    pub fn new(model: &FitModel, crop_image: &RgbImage, pixel: PixelModel, factor: u32) -> Self {
        Refine(Reduced::new(model, crop_image, pixel, factor))
    }

    /// ∂ ln posterior / ∂ the ascent's variables at `p`, in `pack`'s order and units.
    fn gradient(&mut self, post: &Posterior, p: &Parameters) -> Result<Vec<f64>> {
        let a = post.model.position_coefficients(&p.shape, &p.expression);
        let (_, image) = self.0.gradient(p)?;
        let w = post.image_weight * self.0.area();
        let (landmarks, lr, lt) = post.landmark_gradient(p);
        let mut g: Vec<f64> = (0..a.len())
            .map(|k| w * image.positions[k] + landmarks[k] - a[k])
            .collect();
        g.extend(
            p.color
                .iter()
                .enumerate()
                .map(|(k, c)| w * image.colors.get(k).copied().unwrap_or(0.0) - c),
        );
        g.extend(image.light.iter().flatten().map(|v| w * v));
        let rotation: [[f64; 3]; 3] =
            std::array::from_fn(|i| std::array::from_fn(|j| w * image.rotation[i][j] + lr[i][j]));
        let angles = p.scene.pose.angle_gradient(&rotation);
        g.extend(angles.map(|v| v * ANGLE));
        g.extend((0..3).map(|i| w * image.translation[i] + lt[i]));
        Ok(g)
    }

    /// Up to `iterations` ascent steps from `start`; the result never scores below it.
    pub fn run(
        &mut self,
        post: &mut Posterior,
        start: Parameters,
        iterations: usize,
    ) -> Result<(Parameters, Report)> {
        let (s, e) = (post.model.shape_rank, post.model.expression_rank);
        let c = start.color.len();
        let with = |p: &Parameters, x: &[f64]| {
            let mut q = p.clone();
            q.shape = x[..s].to_vec();
            q.expression = x[s..s + e].to_vec();
            q.color = x[s + e..s + e + c].to_vec();
            for (j, l) in q.scene.light.coefficients.iter_mut().enumerate() {
                *l = std::array::from_fn(|ch| x[s + e + c + 3 * j + ch]);
            }
            let o = s + e + c + 27;
            let pose = &mut q.scene.pose;
            (pose.yaw, pose.pitch, pose.roll) = (x[o] * ANGLE, x[o + 1] * ANGLE, x[o + 2] * ANGLE);
            pose.translation = [x[o + 3], x[o + 4], x[o + 5]];
            q
        };
        let mut x = post
            .model
            .position_coefficients(&start.shape, &start.expression);
        x.extend(&start.color);
        x.extend(start.scene.light.coefficients.iter().flatten());
        let pose = &start.scene.pose;
        x.extend([pose.yaw, pose.pitch, pose.roll].map(|a| a / ANGLE));
        x.extend(pose.translation);
        let mut fx = post.log_posterior(&start)?;
        let mut report = Report {
            start: fx,
            end: fx,
            evaluations: 1,
            ..Default::default()
        };
        let mut g = self.gradient(post, &start)?;
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        // The blocks' curvatures differ by orders of magnitude (one light coefficient moves
        // every pixel, one colour coefficient a patch): a block-diagonal preconditioner from the
        // gradient's change along each block's own gradient direction.
        let o = s + e + c + 27;
        let blocks = [
            0..s + e,
            s + e..s + e + c,
            s + e + c..o,
            o..o + 3,
            o + 3..o + 6,
        ];
        let mut h0 = vec![1.0; x.len()];
        for b in blocks {
            let norm = g[b.clone()].iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm == 0.0 {
                continue;
            }
            let step = 0.05;
            let mut probe = x.clone();
            for k in b.clone() {
                probe[k] += step * g[k] / norm;
            }
            let gp = self.gradient(post, &with(&start, &probe))?;
            let curvature = -b.clone().map(|k| (gp[k] - g[k]) * g[k] / norm).sum::<f64>() / step;
            if curvature > 1e-3 && curvature.is_finite() {
                h0[b].iter_mut().for_each(|h| *h = 1.0 / curvature);
            }
        }
        let mut memory: Vec<(Vec<f64>, Vec<f64>, f64)> = vec![];
        for _ in 0..iterations {
            // Two-loop recursion on −ln posterior, turned into an ascent direction.
            let mut q: Vec<f64> = g.clone();
            let mut alphas = vec![];
            for (sk, yk, rho) in memory.iter().rev() {
                let al = rho * dot(sk, &q);
                q.iter_mut().zip(yk).for_each(|(v, y)| *v -= al * y);
                alphas.push(al);
            }
            let gamma = match memory.last() {
                Some((sk, yk, _)) => {
                    dot(sk, yk) / yk.iter().zip(&h0).map(|(y, h)| y * y * h).sum::<f64>()
                }
                None => 1.0,
            };
            q.iter_mut().zip(&h0).for_each(|(v, h)| *v *= gamma * h);
            for ((sk, yk, rho), al) in memory.iter().zip(alphas.iter().rev()) {
                let be = rho * dot(yk, &q);
                q.iter_mut().zip(sk).for_each(|(v, s)| *v += (al - be) * s);
            }
            let slope = dot(&g, &q);
            // Not an ascent direction (or NaN): forget the curvature, or stop.
            if slope.is_nan() || slope <= 0.0 {
                if memory.is_empty() {
                    break;
                }
                memory.clear();
                continue;
            }
            let mut t = 1.0;
            let mut found = None;
            for _ in 0..6 {
                let trial: Vec<f64> = x.iter().zip(&q).map(|(a, d)| a + t * d).collect();
                let p = with(&start, &trial);
                let f = post.log_posterior(&p)?;
                report.evaluations += 1;
                if f > fx + 1e-4 * t * slope {
                    found = Some((trial, p, f));
                    break;
                }
                t *= 0.3;
            }
            let Some((trial, p, f)) = found else {
                if memory.is_empty() {
                    break;
                }
                memory.clear();
                continue;
            };
            let g_new = self.gradient(post, &p)?;
            let sk: Vec<f64> = trial.iter().zip(&x).map(|(a, b)| a - b).collect();
            let yk: Vec<f64> = g.iter().zip(&g_new).map(|(a, b)| a - b).collect();
            let sy = dot(&sk, &yk);
            if sy > 1e-12 {
                if memory.len() == MEMORY {
                    memory.remove(0);
                }
                memory.push((sk, yk, 1.0 / sy));
            }
            x = trial;
            fx = f;
            g = g_new;
            report.iterations += 1;
            report.end = fx;
        }
        Ok((with(&start, &x), report))
    }
}
