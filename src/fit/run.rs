//! One photo's fit: the fitting image and its landmarks, the pose from the landmarks, the landmark
//! chain, the least-squares light, then the image chain; the fit is the image chain's posterior
//! mean (see `Details::averaged_steps`), its best sample kept beside it.

use super::chain::{self, Acceptance, ChainResult, Observer, Stage};
use super::crop::Crop;
use super::face::FitModel;
use super::init;
use super::params::Parameters;
use super::posterior::{Landmark2d, Posterior};
use super::proposals;
use super::reduced::Reduced;
use crate::error::{Error, Result};
use crate::gpu::Backend;
use crate::render::engine::{CpuRenderer, Renderer};
use crate::render::likelihood::{PixelModel, Target};
use crate::render::scene::Scene;
use crate::render::sh_light::ShLight;
use image::RgbImage;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The image term's default weight in the posterior. Pixels are not independent observations:
/// a misfit (a shading error, a slightly wrong silhouette, resampling blur) spreads over
/// neighbouring pixels, so the independent-pixel likelihood counts the same evidence many times
/// and outweighs the landmarks and the prior. 0.05 counts about one observation per 20 pixels
/// (a residual correlation length of ~4.5 px). On 10 known faces (`bench fit`) it beats 1 (the
/// original's) on every error: shape 3.77 vs 4.20 mm, face region 2.64 vs 2.98 mm, yaw 0.71°
/// vs 1.17°, landmarks 1.54 vs 2.04 px.
pub const IMAGE_WEIGHT: f64 = 0.05;

/// Whether the image chain moves shape and expression by default: no. The landmark fit's shape is
/// the fit's, and the image chain fits pose, camera, light and colour to it. Measured over three
/// stops on `bench fit-scans` (10 faces, mm from the scans; a full fit moving the shape with the
/// image term against the landmark fit it starts from): from the scans' 68 landmarks 1.238 ± 0.096
/// against 1.045 ± 0.053, worse on 9 of 10 faces; from the landmarker's points (dense, this stop)
/// james's photos 1.098 / … against 0.798 / 0.743. The colour model cannot paint what real faces
/// show (brows, lips, hair at the mask's edge), and the geometry bends to explain it
/// (issue 24's notes). `--image-shape` turns it on, to measure the image term's shape.
pub const IMAGE_SHAPE: bool = false;

/// The smallest face a photo's landmarks may span (px, the longer side of their box): fewer is
/// landmarks bunched at a point, which no pose explains.
pub const MIN_FACE_PX: f64 = 8.0;

/// ln of the face's distance ~ N(ln 1 m, 0.5²) (mm, σ): selfies to portraits within 2σ.
/// Measured on `bench fit-scans` (landmark fits, 10 faces): 1.068 ± 0.039 mm with the default
/// lens and a flat prior, 1.045 ± 0.053 with this, 1.050 ± 0.056 centred at 1.5 m.
pub const DISTANCE_PRIOR: (f64, f64) = (1000.0, 0.5);

/// Levenberg–Marquardt steps of the landmark fit's maximum (it converges in 5–20).
const LANDMARK_MAP_STEPS: usize = 50;

/// The MAP steps' gradients come from the fitting image downsampled by this factor.
const REFINE_FACTOR: u32 = 2;

#[derive(Clone, Debug)]
pub struct Options {
    pub landmark_steps: usize,
    pub image_steps: usize,
    pub seed: u64,
    /// The landmarks' bounding box's longer side in the fitting image (px).
    pub face_px: f64,
    /// The fitting image's side (px).
    pub size: u32,
    pub landmark_sigma: f64,
    pub pixel: PixelModel,
    pub backend: Backend,
    pub mapping: Option<PathBuf>,
    /// Weight of the image term in the posterior (1: every pixel an independent observation).
    pub image_weight: f64,
    /// L-BFGS steps on shape, expression, colour, light and pose before the image chain
    /// (`refine`; 0: none, the default — see `refine` for what it measured).
    pub refine_iterations: usize,
    /// The model's landmark mapping, for photo landmarks `mp:i` (the landmarker's dense points,
    /// `dense_landmarks`).
    pub dense: Option<Arc<crate::landmarker::mapping::Mapping>>,
    /// The image chain moves shape and expression too ([`IMAGE_SHAPE`]).
    pub image_shape: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            landmark_steps: 5000,
            image_steps: 10000,
            seed: 1,
            face_px: 256.0,
            size: 384,
            landmark_sigma: 4.0,
            pixel: PixelModel::default(),
            backend: Backend::Auto,
            mapping: None,
            image_weight: IMAGE_WEIGHT,
            refine_iterations: 0,
            dense: None,
            image_shape: IMAGE_SHAPE,
        }
    }
}

/// What a fit records beside the images (`fit.json`'s `details`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Details {
    /// The fitted parameters, camera in the fitting image's pixels.
    pub parameters: Parameters,
    /// The same camera for the whole photo.
    pub photo_camera: crate::render::camera::Camera,
    pub crop: Crop,
    pub seed: u64,
    pub landmark_steps: usize,
    pub image_steps: usize,
    /// ln posterior terms of the fit.
    pub log_prior: f64,
    pub log_landmarks: f64,
    pub log_image: f64,
    /// Mean distance between fitted and given landmarks, photo pixels, before and after the
    /// image chain.
    pub landmark_error_px: f64,
    pub landmark_error_after_landmark_chain_px: f64,
    pub acceptance_landmark_chain: Vec<AcceptanceRow>,
    pub acceptance_image_chain: Vec<AcceptanceRow>,
    /// The model had no colour: the colour prior was used.
    pub color_prior: bool,
    /// The MAP steps between the chains (none in fits made before them, or with 0 steps).
    #[serde(default)]
    pub refine: Option<super::refine::Report>,
    /// `parameters` are the mean state over the image chain's last `averaged_steps` steps (the
    /// minimum-mean-squared-error estimate, every block averaged so that light and colour stay
    /// matched); 0: no image chain, the landmark chain's best sample. The chain's best sample
    /// overfits: on `bench fit` (4 faces, 2000 + 4000 steps) its shape error was 3.46 mm against
    /// the mean's 3.35 (face region 2.76 / 2.60). A landmark chain is not averaged: its
    /// random walk in the directions the landmarks leave free does not settle in its length,
    /// and its mean was worse than its best sample (4.60 / 3.86 mm).
    #[serde(default)]
    pub averaged_steps: usize,
    /// The image chain's best sample (highest posterior), where `parameters` are the mean.
    #[serde(default)]
    pub best_sample: Option<Parameters>,
    /// Where the landmarks came from: a file, or the built-in landmarker with its scores (absent
    /// in fits made before it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub landmarks_from: Option<super::detected::LandmarkSource>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AcceptanceRow {
    pub proposal: String,
    pub proposed: usize,
    pub filtered: usize,
    pub accepted: usize,
}

fn rows(a: &[Acceptance]) -> Vec<AcceptanceRow> {
    a.iter()
        .map(|a| AcceptanceRow {
            proposal: a.name.clone(),
            proposed: a.proposed,
            filtered: a.filtered,
            accepted: a.accepted,
        })
        .collect()
}

pub struct Fit {
    pub details: Details,
    /// Photo landmarks with a model vertex: (id, photo px, vertex).
    pub landmarks: Vec<(String, [f64; 2], u32)>,
    /// Fitted positions of those landmarks, photo px.
    pub fitted: Vec<[f64; 2]>,
    pub landmark_chain: ChainResult,
    pub image_chain: ChainResult,
    pub mixtures: [Vec<proposals::Proposal>; 2],
    pub backend: String,
    pub image_evaluations: u32,
}

/// The renderer the options ask for: the device when there is one (or asked for), else the twin.
pub fn renderer<'a>(
    model: &FitModel,
    target: Arc<Target>,
    pixel: PixelModel,
    backend: Backend,
) -> Result<Box<dyn Renderer + 'a>> {
    use crate::render::device::GpuRenderer;
    let m = model.morphable.clone();
    Ok(match backend {
        Backend::Cpu => Box::new(CpuRenderer::new(m, target, pixel)),
        Backend::Gpu => Box::new(GpuRenderer::new(m, target, pixel)?),
        Backend::Auto => match GpuRenderer::auto(m.clone(), target.clone(), pixel)? {
            Some(g) => Box::new(g),
            None => Box::new(CpuRenderer::new(m, target, pixel)),
        },
    })
}

/// Inverse of the colour transform (it is affine in the colour), for the light and colour
/// fits: solved once per fit, then applied to every pixel. None when the transform is singular.
fn untransform(
    ct: &crate::render::color_transform::ColorTransform,
) -> Option<impl Fn([f64; 3]) -> [f64; 3]> {
    use crate::render::color_transform::LUMINANCE as L;
    let k = ct.contrast;
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = ct.gain[i] * ((1.0 - k) * L[j] + if i == j { k } else { 0.0 });
        }
    }
    let unit = |j: usize| [0, 1, 2].map(|i| if i == j { 1.0 } else { 0.0 });
    let columns = [0, 1, 2].map(|j| crate::dense::solve(m, unit(j)));
    let [Some(c0), Some(c1), Some(c2)] = columns else {
        return None;
    };
    let offset = ct.offset;
    Some(move |c: [f64; 3]| {
        let d = [0, 1, 2].map(|i| c[i] - offset[i]);
        [0, 1, 2].map(|i| c0[i] * d[0] + c1[i] * d[1] + c2[i] * d[2])
    })
}

/// The least-squares light for the face at `p`, from a quarter-resolution rendering.
pub struct LightFit(Reduced);

impl LightFit {
    pub fn new(model: &FitModel, crop_image: &RgbImage, pixel: PixelModel) -> Self {
        LightFit(Reduced::new(model, crop_image, pixel, 4))
    }

    pub fn fit(&mut self, p: &Parameters) -> Option<ShLight> {
        let b = self.0.buffers(p);
        let target = self.0.renderer.target.clone();
        let inverse = untransform(&p.scene.color_transform);
        let samples: Vec<_> = b
            .pixels
            .iter()
            .enumerate()
            .filter_map(|(i, px)| {
                let px = px.as_ref()?;
                let o = inverse.as_ref()?(target.colors[i].map(|v| v as f64));
                Some((px.albedo.map(|v| v as f64), px.normal.map(|v| v as f64), o))
            })
            .collect();
        ShLight::fit(&samples, 1e-3 * samples.len() as f64 / 1000.0)
    }

    /// The colour coefficients that best explain the photo for the face's geometry and light at
    /// `p`: the MAP of the linear model observed = shading ⊙ (mean + B α) + noise (σ of the pixel
    /// likelihood, each quarter-resolution pixel standing for the pixels it covers) under the
    /// prior α ~ N(0, I); every other quarter-resolution pixel in each direction is used.
    pub fn fit_color(&mut self, p: &Parameters, sigma: f64) -> Option<Vec<f64>> {
        let b = self.0.buffers(p);
        let target = self.0.renderer.target.clone();
        let m = self.0.renderer.morphable.clone();
        let k = m.colors.rank();
        if k == 0 {
            return None;
        }
        let w = b.width as usize;
        let step = 2usize;
        let cell = (self.0.factor as usize * step) as f64;
        let weight = cell * cell / (sigma * sigma);
        let inverse = untransform(&p.scene.color_transform);
        let mut ata = faer::Mat::<f64>::zeros(k, k);
        let mut atb = vec![0.0; k];
        let mut row = vec![0.0; k];
        for (i, px) in b.pixels.iter().enumerate() {
            let Some(px) = px else { continue };
            if !(i % w).is_multiple_of(step) || !(i / w).is_multiple_of(step) {
                continue;
            }
            let Some(o) = inverse
                .as_ref()
                .map(|f| f(target.colors[i].map(|v| v as f64)))
            else {
                continue;
            };
            let tri = m.triangles[px.triangle as usize];
            for c in 0..3 {
                let sh = px.shading[c] as f64;
                let mut mean = 0.0;
                row.iter_mut().for_each(|r| *r = 0.0);
                for (corner, &v) in tri.iter().enumerate() {
                    let bv = px.bary[corner] as f64;
                    let idx = 3 * v as usize + c;
                    mean += bv * m.colors.mean[idx] as f64;
                    for (kk, r) in row.iter_mut().enumerate() {
                        *r += bv * m.colors.column(kk)[idx] as f64;
                    }
                }
                let rhs = o[c] - sh * mean;
                for i in 0..k {
                    let ri = sh * row[i];
                    if ri == 0.0 {
                        continue;
                    }
                    atb[i] += weight * ri * rhs;
                    for j in i..k {
                        ata[(i, j)] += weight * ri * sh * row[j];
                    }
                }
            }
        }
        for i in 0..k {
            ata[(i, i)] += 1.0;
            for j in 0..i {
                ata[(i, j)] = ata[(j, i)];
            }
        }
        let chol = ata.llt(faer::Side::Lower).ok()?;
        let rhs = faer::Mat::<f64>::from_fn(k, 1, |i, _| atb[i]);
        let x = faer::linalg::solvers::Solve::solve(&chol, &rhs);
        let out: Vec<f64> = (0..k).map(|i| x[(i, 0)]).collect();
        out.iter().all(|v| v.is_finite()).then_some(out)
    }
}

/// Fits `model` to `photo` with its landmarks (`(id, [x, y])` in photo pixels).
pub fn fit(
    model: &FitModel,
    photo: &RgbImage,
    photo_path: &Path,
    landmarks: &[(String, [f64; 2])],
    landmarks_path: &Path,
    o: &Options,
    observer: &dyn Observer,
) -> Result<Fit> {
    o.pixel.check().map_err(Error::msg)?;
    let (pw, ph) = photo.dimensions();
    let ids: Vec<String> = landmarks.iter().map(|(id, _)| id.clone()).collect();
    let mut vertices = model.landmark_vertices(&ids, o.mapping.as_deref())?;
    if let Some(m) = &o.dense {
        vertices = super::dense_landmarks::vertices(&ids, vertices, m);
    }
    let mut used = vec![];
    for ((id, p), v) in landmarks.iter().zip(&vertices) {
        if !(p[0] >= 0.0 && p[1] >= 0.0 && p[0] <= pw as f64 && p[1] <= ph as f64) {
            return Err(Error::file(
                landmarks_path,
                format!(
                    "landmark '{id}' at ({:.1}, {:.1}) lies outside the {pw} × {ph} image {}",
                    p[0],
                    p[1],
                    photo_path.display()
                ),
            ));
        }
        if let Some(v) = v {
            used.push((id.clone(), *p, *v));
        }
    }
    if used.len() < 5 {
        return Err(Error::file(
            landmarks_path,
            format!(
                "{} of its {} landmarks have a model vertex; a fit needs at least 5 (name them as the model's landmarks, e.g. iBUG-68 ids 0–67, or give --mapping)",
                used.len(),
                landmarks.len()
            ),
        ));
    }
    let points: Vec<[f64; 2]> = used.iter().map(|(_, p, _)| *p).collect();
    let span = |a: usize| {
        let (lo, hi) = points.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
            (lo.min(p[a]), hi.max(p[a]))
        });
        hi - lo
    };
    let extent = span(0).max(span(1));
    if extent.is_nan() || extent < MIN_FACE_PX {
        return Err(Error::file(
            landmarks_path,
            format!(
                "its {} landmarks span only {extent:.2} px of the photo: too small a face to fit \
                 (at least {MIN_FACE_PX} px; degenerate landmarks?)",
                points.len()
            ),
        ));
    }
    let crop = Crop::around(&points, o.face_px, o.size);
    let image = crop.resample(photo);
    let in_crop: Vec<[f64; 2]> = points.iter().map(|p| crop.to_crop(*p)).collect();
    let (cw, ch) = image.dimensions();
    let outside = super::background::outside_face(&in_crop, cw as usize, ch as usize);
    let target = Arc::new(Target::with_background(&image, &outside));
    let used_ids: Vec<String> = used.iter().map(|(id, _, _)| id.clone()).collect();
    let mut noise = super::landmark_noise::ibug(&used_ids, &in_crop);
    if let Some(m) = &o.dense {
        let mean = &model.full.positions.mean;
        let at: Vec<[f64; 3]> = used
            .iter()
            .map(|(_, _, v)| std::array::from_fn(|c| mean[3 * *v as usize + c] as f64))
            .collect();
        super::dense_landmarks::widen(
            &used_ids,
            &mut noise,
            m,
            o.landmark_sigma,
            super::dense_landmarks::pixels_per_mm(&at, &in_crop),
        );
    }
    let lm: Vec<Landmark2d> = used
        .iter()
        .zip(&in_crop)
        .zip(noise)
        .map(|(((id, _, v), q), noise)| Landmark2d {
            id: id.clone(),
            target: *q,
            vertex: *v,
            noise,
        })
        .collect();
    // The photo's camera is unknown: start from the default lens for the photo's width (as
    // scalismo-faces does), seen through the crop, so focal length and distance start where
    // the photo's perspective most likely is rather than where the crop's size would put them.
    let mut scene = Scene::new(o.size, o.size);
    scene.camera = crop.crop_camera(&crate::render::camera::Camera::new(pw, ph));
    // Start at the model's mean face, posed from the landmarks.
    let mean3: Vec<[f64; 3]> = {
        let m = &model.full.positions.mean;
        lm.iter()
            .map(|l| {
                let i = 3 * l.vertex as usize;
                [m[i] as f64, m[i + 1] as f64, m[i + 2] as f64]
            })
            .collect()
    };
    let targets: Vec<[f64; 2]> = lm.iter().map(|l| l.target).collect();
    scene.pose = init::pose_from_landmarks(&scene.camera, &mean3, &targets).ok_or_else(|| {
        Error::file(
            landmarks_path,
            "no pose explains these landmarks (are they degenerate, e.g. all on a line?)",
        )
    })?;
    // The default lens puts a face that fills a photo ~30 cm away, where perspective is strong;
    // the landmarks barely tell the distance, and a wrong strong perspective bends the shape
    // (the landmark fit of james's photos, taken from 1.5 m: 1.13 / 1.32 mm from the scan at the
    // true distance; from the default lens a 41-face model's was 1.63 / 1.69 against 1.14 / 1.33).
    // So the fit starts at the prior's typical distance, focal length scaled to keep the size.
    {
        let k = DISTANCE_PRIOR.0 / -scene.pose.translation[2];
        scene.camera.focal_length *= k;
        scene.pose.translation = scene.pose.translation.map(|v| v * k);
        if let Some(p) = init::pose_from_landmarks(&scene.camera, &mean3, &targets) {
            scene.pose = p;
        }
    }
    let start = Parameters::mean(
        scene,
        model.shape_rank,
        model.expression_rank,
        model.color_rank,
    );
    let renderer = renderer(model, target.clone(), o.pixel, o.backend)?;
    let backend = renderer.backend();
    let mut post = Posterior::new(model, lm, o.landmark_sigma, renderer);
    post.distance_prior = Some(DISTANCE_PRIOR);
    post.image_weight = o.image_weight;
    let mut rng = rand::rngs::StdRng::seed_from_u64(o.seed);
    let mut light = LightFit::new(model, &image, o.pixel);
    let mut no_light = |_: &Parameters| None;
    let expression = model.expression_rank > 0;
    let image_moves: Vec<proposals::Proposal> = proposals::image_mixture(expression)
        .into_iter()
        .map(|p| proposals::Proposal {
            weight: if o.image_shape || !p.block.is_geometry() {
                p.weight
            } else {
                0.0
            },
            ..p
        })
        .collect();
    let mixtures = [proposals::landmark_mixture(expression), image_moves];
    let lchain = chain::run(
        Stage::Landmarks,
        &mixtures[0],
        start,
        o.landmark_steps,
        &mut post,
        &mut rng,
        &mut no_light,
        observer,
    )?;
    // The image chain starts from the landmark fit with light and colour by least squares,
    // alternated (each depends on the other): random walks over 200 colour coefficients would
    // take far longer than the chain to get there.
    // The landmark fit is the maximum from the chain's best sample: that sample lies, in every
    // direction the landmarks leave free, as far out as a prior sample, a random face's worth of
    // shape (on `bench fit-scans`, 10 faces: 1.219 → 1.100 mm from the scans, james's photos
    // 1.47 / 1.78 → 1.14 / 1.42).
    let lbest = super::landmark_map::solve(&post, &lchain.best, LANDMARK_MAP_STEPS);
    let mut start = lbest.clone();
    // The image term's weight tempers the colour fit alike (σ / √w): untempered, the colour
    // comes out 4× the prior's typical norm, and the chain bends the shape to match it.
    let sigma = o.pixel.sigma / o.image_weight.max(1e-12).sqrt();
    let mut appearance_fit = |start: &mut Parameters, rounds: usize| {
        for _ in 0..rounds {
            if let Some(l) = light.fit(start) {
                start.scene.light = l;
            }
            if let Some(c) = light.fit_color(start, sigma) {
                start.color = c;
            }
        }
        if let Some(l) = light.fit(start) {
            start.scene.light = l;
        }
    };
    appearance_fit(&mut start, 3);

    // Then MAP steps on shape, appearance and pose together.
    let mut refined = None;
    if o.image_steps > 0 && o.refine_iterations > 0 {
        let mut refine = super::refine::Refine::new(model, &image, o.pixel, REFINE_FACTOR);
        let (p, report) = refine.run(&mut post, start, o.refine_iterations)?;
        start = p;
        refined = Some(report);
    }
    let mut light_fit = |p: &Parameters| light.fit(p);
    let after_landmarks = error_px(&post, &lbest, &crop, &points);
    // The image chain's first quarter moves only colour, light and colour transform: with the
    // shape free from the start, the peaked pixel likelihood bends the shape to make up for the
    // mean colour and the first light, and the landmark chain's shape gets worse instead of better.
    let appearance: Vec<proposals::Proposal> = mixtures[1]
        .iter()
        .map(|p| proposals::Proposal {
            weight: if p.block.is_appearance() {
                p.weight
            } else {
                0.0
            },
            ..p.clone()
        })
        .collect();
    let warm = o.image_steps / 4;
    let first = chain::run(
        Stage::Image,
        &appearance,
        start,
        warm,
        &mut post,
        &mut rng,
        &mut light_fit,
        observer,
    )?;
    let rest = chain::run(
        Stage::Image,
        &mixtures[1],
        first.last.clone(),
        o.image_steps - warm,
        &mut post,
        &mut rng,
        &mut light_fit,
        observer,
    )?;
    let ichain = first.then(rest);
    let (estimate, t, best_sample) = match ichain.mean.get(&ichain.best) {
        Some(mean) if o.image_steps > 0 => {
            let mut t = post.filter_terms(&mean);
            t.image = post.image_term(&mean)?;
            (mean, t, Some(ichain.best.clone()))
        }
        _ => (ichain.best.clone(), ichain.best_terms, None),
    };
    let fitted: Vec<[f64; 2]> = post
        .project(&estimate)
        .iter()
        .map(|q| crop.to_photo(q.unwrap_or([f64::NAN; 2])))
        .collect();
    let details = Details {
        photo_camera: crop.photo_camera(&estimate.scene.camera, pw, ph),
        parameters: estimate.clone(),
        crop,
        seed: o.seed,
        landmark_steps: o.landmark_steps,
        image_steps: o.image_steps,
        log_prior: t.prior,
        log_landmarks: t.landmarks,
        log_image: t.image,
        landmark_error_px: error_px(&post, &estimate, &crop, &points),
        landmark_error_after_landmark_chain_px: after_landmarks,
        acceptance_landmark_chain: rows(&lchain.acceptance),
        acceptance_image_chain: rows(&ichain.acceptance),
        color_prior: model.color_prior,
        refine: refined,
        averaged_steps: if best_sample.is_some() {
            ichain.mean.count()
        } else {
            0
        },
        best_sample,
        landmarks_from: None,
    };
    let image_evaluations = post.renderer.timings().evaluations;
    Ok(Fit {
        details,
        landmarks: used,
        fitted,
        landmark_chain: lchain,
        image_chain: ichain,
        mixtures,
        backend,
        image_evaluations,
    })
}

fn error_px(post: &Posterior, p: &Parameters, crop: &Crop, points: &[[f64; 2]]) -> f64 {
    let q = post.project(p);
    let d: f64 = q
        .iter()
        .zip(points)
        .map(|(q, t)| {
            let f = crop.to_photo(q.unwrap_or([f64::NAN; 2]));
            ((f[0] - t[0]).powi(2) + (f[1] - t[1]).powi(2)).sqrt()
        })
        .sum();
    d / points.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::color_transform::ColorTransform;

    #[test]
    fn untransform_inverts_the_colour_transform() {
        let ct = ColorTransform {
            gain: [1.1, 0.9, 1.05],
            contrast: 0.7,
            offset: [0.02, -0.03, 0.01],
        };
        let inverse = untransform(&ct).unwrap();
        for c in [[0.2, 0.5, 0.7], [0.9, 0.1, 0.4]] {
            let back = inverse(ct.apply(c));
            for k in 0..3 {
                assert!((back[k] - c[k]).abs() < 1e-12, "{back:?} vs {c:?}");
            }
        }
        let flat = ColorTransform {
            gain: [0.0, 1.0, 1.0],
            ..Default::default()
        };
        assert!(untransform(&flat).is_none());
    }
}
