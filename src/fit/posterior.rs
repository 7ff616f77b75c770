//! ln p(parameters | photo, landmarks) up to a constant, in the three parts the chains need:
//! the prior (N(0, I) on every model coefficient; the colour transform near identity; pose,
//! camera and light flat), the landmark term (isotropic Gaussian, σ = 4 px, on the projected
//! model vertices of the photo's landmarks, in fitting-image pixels) and the image term
//! (`render::likelihood`, on the device or its CPU twin).
//!
//! Landmarks are scored whether or not their vertex is self-occluded: iBUG-68 annotators place
//! hidden contour points where they guess them, which is near the projection of the hidden vertex
//! for the inner points and on the silhouette for the jaw line; scoring all keeps the term smooth
//! in the pose, and σ = 4 px absorbs the difference at moderate turns.

use super::face::FitModel;
use super::params::Parameters;
use crate::error::Result;
use crate::render::engine::Renderer;
use crate::render::morphable::Basis;

pub struct Landmark2d {
    pub id: String,
    /// Fitting-image pixels.
    pub target: [f64; 2],
    pub vertex: u32,
    /// This landmark's uncertainty in multiples of the posterior's σ.
    pub noise: super::landmark_noise::Noise,
}

pub struct Posterior<'a> {
    pub model: &'a FitModel,
    pub landmarks: Vec<Landmark2d>,
    rows: Basis,
    pub sigma: f64,
    pub renderer: Box<dyn Renderer + 'a>,
    /// Weight of the image term (1 = the independent-pixel likelihood as it is).
    pub image_weight: f64,
    /// ln distance ~ N(ln mean, σ²): (mean mm, σ).
    pub distance_prior: Option<(f64, f64)>,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Terms {
    pub prior: f64,
    pub landmarks: f64,
    /// NaN where not evaluated (the landmark chain).
    pub image: f64,
}

impl Terms {
    pub fn filter(&self) -> f64 {
        self.prior + self.landmarks
    }

    pub fn total(&self) -> f64 {
        self.prior + self.landmarks + self.image
    }
}

impl<'a> Posterior<'a> {
    pub fn new(
        model: &'a FitModel,
        landmarks: Vec<Landmark2d>,
        sigma: f64,
        renderer: Box<dyn Renderer + 'a>,
    ) -> Self {
        let vertices: Vec<u32> = landmarks.iter().map(|l| l.vertex).collect();
        let rows = model.full.positions.rows(&vertices);
        Posterior {
            model,
            landmarks,
            rows,
            sigma,
            renderer,
            image_weight: 1.0,
            distance_prior: None,
        }
    }

    pub fn prior(&self, p: &Parameters) -> f64 {
        let sq = |v: &[f64]| -0.5 * v.iter().map(|a| a * a).sum::<f64>();
        let ct = &p.scene.color_transform;
        let gauss = |x: f64, m: f64, s: f64| -0.5 * ((x - m) / s).powi(2);
        let mut lp = sq(&p.shape) + sq(&p.expression) + sq(&p.color);
        for c in 0..3 {
            lp += gauss(ct.gain[c], 1.0, 0.25) + gauss(ct.offset[c], 0.0, 0.1);
        }
        lp += gauss(ct.contrast, 1.0, 0.25);
        if let Some((mean, s)) = self.distance_prior {
            let d = -p.scene.pose.translation[2];
            if d > 0.0 {
                lp += gauss(d.ln(), mean.ln(), s);
            }
        }
        let cam = &p.scene.camera;
        if !(cam.focal_length > 0.0 && -p.scene.pose.translation[2] > cam.near) {
            return f64::NEG_INFINITY;
        }
        lp
    }

    /// The fitted landmarks in fitting-image pixels (None behind the camera).
    pub fn project(&self, p: &Parameters) -> Vec<Option<[f64; 2]>> {
        let a = self.model.position_coefficients(&p.shape, &p.expression);
        let x = self.rows.instance(&a);
        x.chunks_exact(3)
            .map(|v| {
                let e = p.scene.pose.apply([v[0] as f64, v[1] as f64, v[2] as f64]);
                p.scene.camera.project(e).map(|(q, _)| q)
            })
            .collect()
    }

    /// ∂(landmark term)/∂(shape and expression coefficients, as one vector), ∂/∂R and ∂/∂t of
    /// the pose.
    pub fn landmark_gradient(&self, p: &Parameters) -> (Vec<f64>, [[f64; 3]; 3], [f64; 3]) {
        let a = self.model.position_coefficients(&p.shape, &p.expression);
        let x = self.rows.instance(&a);
        let r = p.scene.pose.rotation();
        let cam = &p.scene.camera;
        let mut g = vec![0.0; a.len()];
        let mut rotation = [[0.0; 3]; 3];
        let mut translation = [0.0; 3];
        for (i, (v, l)) in x.chunks_exact(3).zip(&self.landmarks).enumerate() {
            let e = p.scene.pose.apply([v[0] as f64, v[1] as f64, v[2] as f64]);
            let Some((q, _)) = cam.project(e) else {
                continue;
            };
            let dq = l.noise.gradient(q, l.target, self.sigma);
            let de = glam::DVec3::from(cam.pull_back(e, dq));
            let dx = r.transpose() * de;
            for a in 0..3 {
                translation[a] += de[a];
                for b in 0..3 {
                    rotation[a][b] += de[a] * v[b] as f64;
                }
            }
            for (k, gk) in g.iter_mut().enumerate() {
                let u = &self.rows.column(k)[3 * i..3 * i + 3];
                *gk += u[0] as f64 * dx.x + u[1] as f64 * dx.y + u[2] as f64 * dx.z;
            }
        }
        (g, rotation, translation)
    }

    /// ∂(projected landmark coordinate)/∂(position coefficient): two rows (x, y) per landmark,
    /// each over the shape then the expression coefficients; zero rows behind the camera.
    pub fn landmark_jacobian(&self, p: &Parameters) -> Vec<Vec<f64>> {
        let a = self.model.position_coefficients(&p.shape, &p.expression);
        let x = self.rows.instance(&a);
        let r = p.scene.pose.rotation();
        let cam = &p.scene.camera;
        let mut out = vec![];
        for (i, v) in x.chunks_exact(3).enumerate() {
            let e = p.scene.pose.apply([v[0] as f64, v[1] as f64, v[2] as f64]);
            let visible = cam.project(e).is_some();
            for d in [[1.0, 0.0], [0.0, 1.0]] {
                let mut row = vec![0.0; a.len()];
                if visible {
                    let dx = r.transpose() * glam::DVec3::from(cam.pull_back(e, d));
                    for (k, rk) in row.iter_mut().enumerate() {
                        let u = &self.rows.column(k)[3 * i..3 * i + 3];
                        *rk = u[0] as f64 * dx.x + u[1] as f64 * dx.y + u[2] as f64 * dx.z;
                    }
                }
                out.push(row);
            }
        }
        out
    }

    pub fn landmark_term(&self, p: &Parameters) -> f64 {
        self.project(p)
            .iter()
            .zip(&self.landmarks)
            .map(|(q, l)| match q {
                Some(q) => l.noise.log_density(*q, l.target, self.sigma),
                None => f64::NEG_INFINITY,
            })
            .sum()
    }

    pub fn image_term(&mut self, p: &Parameters) -> Result<f64> {
        let a = self.model.position_coefficients(&p.shape, &p.expression);
        let e = self.renderer.evaluate(&p.scene, &a, &p.color)?;
        Ok(self.image_weight * e.log_likelihood)
    }

    /// ln prior + ln landmarks + the weighted image term (rendered only when the rest is finite).
    pub fn log_posterior(&mut self, p: &Parameters) -> Result<f64> {
        let f = self.filter_terms(p).filter();
        if f == f64::NEG_INFINITY {
            return Ok(f);
        }
        Ok(f + self.image_term(p)?)
    }

    pub fn filter_terms(&self, p: &Parameters) -> Terms {
        Terms {
            prior: self.prior(p),
            landmarks: self.landmark_term(p),
            image: f64::NAN,
        }
    }
}
