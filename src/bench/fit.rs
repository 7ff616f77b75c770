//! Photo fitting against known parameters: faces drawn from the model (random shape, expression,
//! colour, yaw up to ±45°, random light) rendered over crops of a real photo, fitted from the
//! image and their true landmarks perturbed by 2 px noise, once with the landmark chain only and
//! once in full. Shape error is the mean vertex distance of the fitted face (shape + expression)
//! to the true one after a rigid alignment, over the whole mesh, the face the landmarks outline,
//! and the surface the photo shows; pose errors in degrees; 2-D landmark error against the
//! noise-free positions. Also the full fit's wall time, step rate and evaluation rate.

use crate::error::Result;
use crate::fit::face::FitModel;
use crate::fit::params::Parameters;
use crate::fit::run::{self, Options};
use crate::render::engine::CpuRenderer;
use crate::render::likelihood::{PixelModel, Target};
use crate::render::scene::Scene;
use crate::render::sh_light::ShLight;
use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use std::sync::Arc;
use std::time::Instant;

#[derive(Clone, Debug, Default)]
pub struct Row {
    pub face: usize,
    pub yaw_true_deg: f64,
    /// Landmark chain only, then the full fit: over the whole mesh, and over the face the
    /// landmarks outline (reference vertices inside their x–y box, in front).
    pub shape_mm: [f64; 2],
    pub face_mm: [f64; 2],
    /// Over the whole mesh after a similarity alignment: one photo cannot tell a face's size (a
    /// face k times larger and k times farther makes the same picture), only the prior does.
    pub scaled_mm: [f64; 2],
    /// Over the surface the photo shows (vertices of the triangles the true rendering covers).
    pub visible_mm: [f64; 2],
    pub yaw_deg: [f64; 2],
    pub pitch_deg: [f64; 2],
    pub roll_deg: [f64; 2],
    /// |fitted / true focal length − 1| in %: perspective the shape's depth can trade against.
    pub focal_pct: [f64; 2],
    pub landmarks_px: [f64; 2],
    pub full_secs: f64,
    pub image_evaluations: u32,
}

pub struct Synthetic {
    pub photo: RgbImage,
    /// Vertices of the triangles the photo shows.
    pub visible: Vec<usize>,
    pub landmarks: Vec<(String, [f64; 2])>,
    pub truth_2d: Vec<[f64; 2]>,
    pub truth: Parameters,
}

pub(crate) fn gauss(rng: &mut impl Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// A random square crop of `background`, resampled to `size`².
pub(crate) fn background_crop(background: &RgbImage, size: u32, rng: &mut impl Rng) -> RgbImage {
    let (bw, bh) = background.dimensions();
    let side = (bw.min(bh) / 2).max(16);
    let (x0, y0) = (
        rng.random_range(0..=bw - side),
        rng.random_range(0..=bh - side),
    );
    let crop = image::imageops::crop_imm(background, x0, y0, side, side).to_image();
    image::imageops::resize(&crop, size, size, image::imageops::FilterType::Triangle)
}

/// One face of the model over a crop of `background`, with its landmarks (noisy and true).
pub fn synthetic(
    model: &FitModel,
    background: &RgbImage,
    rng: &mut impl Rng,
    noise_px: f64,
) -> Synthetic {
    let size = 512u32;
    let back = background_crop(background, size, rng);
    let mut scene = Scene::new(size, size);
    scene.pose.yaw = rng.random_range(-45f64..45.0).to_radians();
    scene.pose.pitch = rng.random_range(-12f64..12.0).to_radians();
    scene.pose.roll = rng.random_range(-8f64..8.0).to_radians();
    // The face ~ half the picture's height.
    let f = scene.camera.focal_px();
    let distance = f * 220.0 / (0.5 * size as f64);
    scene.pose.translation = [
        rng.random_range(-10.0..10.0),
        rng.random_range(-10.0..10.0),
        -distance,
    ];
    scene.light = ShLight::random(rng);
    let mut draw = |n: usize, s: f64| (0..n).map(|_| s * gauss(rng)).collect::<Vec<f64>>();
    let truth = Parameters {
        scene,
        shape: draw(model.shape_rank, 1.0),
        expression: draw(model.expression_rank, 0.5),
        color: draw(model.color_rank, 1.0),
    };
    let a = model.position_coefficients(&truth.shape, &truth.expression);
    let mut cpu = CpuRenderer::new(
        model.full.clone(),
        Arc::new(Target::new(&back)),
        PixelModel::default(),
    );
    let buffers = cpu.buffers(&truth.scene, &a, &truth.color);
    let mut shown = vec![false; model.full.vertex_count()];
    for px in buffers.pixels.iter().flatten() {
        for &v in &model.full.triangles[px.triangle as usize] {
            shown[v as usize] = true;
        }
    }
    let visible = (0..shown.len()).filter(|&v| shown[v]).collect();
    let photo = buffers.over(&back, 1.0);
    let mesh = model.momo.instance(&truth.shape, &truth.expression, &[]);
    let mut landmarks = vec![];
    let mut truth_2d = vec![];
    for (l, &v) in model
        .momo
        .landmarks
        .iter()
        .zip(&model.model_landmark_vertices)
    {
        let v = v as usize;
        if let Some((p, _)) = scene.camera.project(scene.pose.apply(mesh.positions[v])) {
            truth_2d.push(p);
            let q = [p[0] + noise_px * gauss(rng), p[1] + noise_px * gauss(rng)];
            landmarks.push((l.id.clone(), q.map(|v| v.clamp(0.0, size as f64))));
        }
    }
    Synthetic {
        photo,
        visible,
        landmarks,
        truth_2d,
        truth,
    }
}

/// The face region: reference vertices inside the landmarks' x–y box and in front of their mean
/// depth minus 30 mm (the model frame has z towards the viewer).
fn face_region(model: &FitModel) -> Vec<usize> {
    let l = &model.momo.landmarks;
    let (mut lo, mut hi, mut z) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2], 0.0);
    for p in l {
        for c in 0..2 {
            lo[c] = lo[c].min(p.point[c]);
            hi[c] = hi[c].max(p.point[c]);
        }
        z += p.point[2] / l.len().max(1) as f64;
    }
    let r = &model.momo.reference.positions;
    (0..r.len())
        .filter(|&i| {
            r[i][0] >= lo[0]
                && r[i][0] <= hi[0]
                && r[i][1] >= lo[1]
                && r[i][1] <= hi[1]
                && r[i][2] > z - 30.0
        })
        .collect()
}

fn pick(v: &[[f64; 3]], idx: &[usize]) -> Vec<[f64; 3]> {
    idx.iter().map(|&i| v[i]).collect()
}

/// Mean vertex distance after the rigid alignment of `a` onto `b`.
fn shape_error(a: &[[f64; 3]], b: &[[f64; 3]]) -> Result<f64> {
    aligned_error(crate::similarity::rigid(a, b)?, a, b)
}

fn aligned_error(t: crate::similarity::Similarity, a: &[[f64; 3]], b: &[[f64; 3]]) -> Result<f64> {
    Ok(a.iter()
        .zip(b)
        .map(|(p, q)| {
            let r = crate::similarity::apply(&t, *p);
            ((r[0] - q[0]).powi(2) + (r[1] - q[1]).powi(2) + (r[2] - q[2]).powi(2)).sqrt()
        })
        .sum::<f64>()
        / a.len() as f64)
}

/// Fits `faces` synthetic photos; `progress` hears about each finished face.
pub fn run(
    model: &FitModel,
    background: &RgbImage,
    faces: usize,
    seed: u64,
    o: &Options,
    progress: &mut dyn FnMut(&Row),
) -> Result<Vec<Row>> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut rows = vec![];
    let quiet = crate::fit::chain::Quiet;
    let region = face_region(model);
    for face in 0..faces {
        let s = synthetic(model, background, &mut rng, 2.0);
        let truth_mesh = model
            .momo
            .instance(&s.truth.shape, &s.truth.expression, &[]);
        let mut row = Row {
            face,
            yaw_true_deg: s.truth.scene.pose.yaw.to_degrees(),
            ..Default::default()
        };
        let here = std::path::Path::new("synthetic");
        for (k, image_steps) in [0, o.image_steps].into_iter().enumerate() {
            let opts = Options {
                image_steps,
                seed: seed + face as u64,
                ..o.clone()
            };
            let t = Instant::now();
            let fit = run::fit(model, &s.photo, here, &s.landmarks, here, &opts, &quiet)?;
            let secs = t.elapsed().as_secs_f64();
            let p = &fit.details.parameters;
            let mesh = model.momo.instance(&p.shape, &p.expression, &[]);
            row.shape_mm[k] = shape_error(&mesh.positions, &truth_mesh.positions)?;
            row.scaled_mm[k] = aligned_error(
                crate::similarity::similarity(&mesh.positions, &truth_mesh.positions)?,
                &mesh.positions,
                &truth_mesh.positions,
            )?;
            row.face_mm[k] = shape_error(
                &pick(&mesh.positions, &region),
                &pick(&truth_mesh.positions, &region),
            )?;
            row.visible_mm[k] = shape_error(
                &pick(&mesh.positions, &s.visible),
                &pick(&truth_mesh.positions, &s.visible),
            )?;
            let (tp, fp) = (&s.truth.scene.pose, &p.scene.pose);
            row.yaw_deg[k] = (fp.yaw - tp.yaw).to_degrees().abs();
            row.pitch_deg[k] = (fp.pitch - tp.pitch).to_degrees().abs();
            row.roll_deg[k] = (fp.roll - tp.roll).to_degrees().abs();
            let focal = fit.details.photo_camera.focal_px() / s.truth.scene.camera.focal_px();
            row.focal_pct[k] = 100.0 * (focal - 1.0).abs();
            row.landmarks_px[k] = fit
                .fitted
                .iter()
                .zip(&s.truth_2d)
                .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
                .sum::<f64>()
                / s.truth_2d.len() as f64;
            if k == 1 {
                row.full_secs = secs;
                row.image_evaluations = fit.image_evaluations;
            }
        }
        progress(&row);
        rows.push(row);
    }
    Ok(rows)
}

/// One full fit of the first synthetic face per backend: wall time, steps and evaluations per
/// second, and the image chain's acceptance per proposal.
pub struct Timing {
    pub backend: String,
    pub secs: f64,
    pub steps: usize,
    pub image_evaluations: u32,
    pub acceptance: Vec<crate::fit::run::AcceptanceRow>,
}

pub fn timing(
    model: &FitModel,
    background: &RgbImage,
    seed: u64,
    o: &Options,
    backends: &[crate::gpu::Backend],
) -> Result<Vec<Timing>> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let s = synthetic(model, background, &mut rng, 2.0);
    let here = std::path::Path::new("synthetic");
    let mut out = vec![];
    for &backend in backends {
        let opts = Options {
            backend,
            ..o.clone()
        };
        let t = Instant::now();
        let fit = run::fit(
            model,
            &s.photo,
            here,
            &s.landmarks,
            here,
            &opts,
            &crate::fit::chain::Quiet,
        )?;
        out.push(Timing {
            backend: fit.backend.clone(),
            secs: t.elapsed().as_secs_f64(),
            steps: o.landmark_steps + o.image_steps,
            image_evaluations: fit.image_evaluations,
            acceptance: fit.details.acceptance_image_chain.clone(),
        });
    }
    Ok(out)
}

/// `bench fit` as a table: the recovery of `faces` known faces (landmark chain only / full fit),
/// their means, then one full fit per backend with the image chain's acceptance per proposal.
pub fn report(
    model_path: &std::path::Path,
    background_path: &std::path::Path,
    faces: usize,
    settings: &crate::fit::settings::Settings,
    out: &mut dyn FnMut(String),
) -> Result<()> {
    settings.check()?;
    let (o, seed) = (&settings.options(None), settings.seed);
    let m = crate::fit::batch::load_model(model_path, settings.fitting_vertices)?;
    let bg = crate::fit::batch::read_photo(background_path)?;
    out(format!("machine: {}", super::machine()));
    out(format!(
        "model {}: {} vertices ({} rendered), shape {} + expression {} + colour {} components",
        model_path.display(),
        m.full.vertex_count(),
        m.morphable.vertex_count(),
        m.shape_rank,
        m.expression_rank,
        m.color_rank
    ));
    out(format!(
        "{} landmark steps, {} image steps; errors: landmark chain only / full fit",
        o.landmark_steps, o.image_steps
    ));
    out(format!(
        "{:>4} {:>8} {:>15} {:>15} {:>15} {:>13} {:>13} {:>13} {:>13} {:>15} {:>8} {:>7}",
        "face",
        "yaw",
        "shape (mm)",
        "face reg. (mm)",
        "visible (mm)",
        "yaw err (°)",
        "pitch err",
        "roll err",
        "focal (%)",
        "landmarks (px)",
        "time (s)",
        "evals"
    ));
    // One line of pairs: (landmark-only, full) for each error, then time and evaluations.
    let line = |label: String, pairs: [[f64; 2]; 8], secs: f64, evals: f64| {
        let mut l = label;
        for (i, [a, b]) in pairs.iter().enumerate() {
            let w = if i < 3 { 7 } else { 6 };
            l += &format!(" {a:>w$.2} / {b:<5.2}");
        }
        l + &format!(" {secs:>8.1} {evals:>7.0}")
    };
    let pairs = |r: &Row| {
        [
            r.shape_mm,
            r.face_mm,
            r.visible_mm,
            r.yaw_deg,
            r.pitch_deg,
            r.roll_deg,
            r.focal_pct,
            r.landmarks_px,
        ]
    };
    let rows = run(&m, &bg, faces, seed, o, &mut |r| {
        let label = format!("{:>4} {:>8.1}", r.face, r.yaw_true_deg);
        out(line(
            label,
            pairs(r),
            r.full_secs,
            r.image_evaluations as f64,
        ));
    })?;
    let n = rows.len().max(1) as f64;
    let mut mean = [[0.0; 2]; 8];
    for r in &rows {
        for (m, p) in mean.iter_mut().zip(pairs(r)) {
            m[0] += p[0] / n;
            m[1] += p[1] / n;
        }
    }
    let secs = rows.iter().map(|r| r.full_secs).sum::<f64>() / n;
    let evals = rows.iter().map(|r| r.image_evaluations as f64).sum::<f64>() / n;
    out(line(format!("{:<13}", "mean"), mean, secs, evals));
    let better = rows
        .iter()
        .filter(|r| r.shape_mm[1] < r.shape_mm[0])
        .count();
    let better_face = rows.iter().filter(|r| r.face_mm[1] < r.face_mm[0]).count();
    let better_visible = rows
        .iter()
        .filter(|r| r.visible_mm[1] < r.visible_mm[0])
        .count();
    out(format!(
        "the full fit beats the landmark-only fit on shape error for {better} of {} faces ({better_face} in the face region, {better_visible} on the visible surface)",
        rows.len()
    ));
    // Chains over a broad posterior make each face's figure noisy: say how large a difference
    // these faces can show.
    let paired = |f: &dyn Fn(&Row) -> [f64; 2]| {
        let d: Vec<f64> = rows.iter().map(|r| f(r)[1] - f(r)[0]).collect();
        let m = d.iter().sum::<f64>() / n;
        let var = d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
        format!("{m:+.2} ± {:.2}", (var / n).sqrt())
    };
    out(format!(
        "full − landmark-only, mean ± standard error (mm): whole mesh {}, face region {}, visible surface {}",
        paired(&|r| r.shape_mm),
        paired(&|r| r.face_mm),
        paired(&|r| r.visible_mm)
    ));
    let mean_of = |f: &dyn Fn(&Row) -> f64| rows.iter().map(f).sum::<f64>() / n;
    out(format!(
        "whole mesh after a similarity alignment (a photo cannot tell the face's size): {:.2} / {:.2} mm, full − landmark-only {}",
        mean_of(&|r| r.scaled_mm[0]),
        mean_of(&|r| r.scaled_mm[1]),
        paired(&|r| r.scaled_mm)
    ));
    let mut backends = vec![crate::gpu::Backend::Cpu];
    if crate::gpu::context().is_some() {
        backends.insert(0, crate::gpu::Backend::Gpu);
    }
    let timings = timing(&m, &bg, seed, o, &backends)?;
    out(format!(
        "one full fit ({} steps) per backend (target: ≤ 60 s on this machine):",
        o.landmark_steps + o.image_steps
    ));
    for t in &timings {
        out(format!(
            "  {:<60} {:>7.1} s  {:>6.0} steps/s  {:>6.1} image evaluations/s ({} evaluations)",
            t.backend,
            t.secs,
            t.steps as f64 / t.secs,
            t.image_evaluations as f64 / t.secs,
            t.image_evaluations
        ));
    }
    if let [g, c] = &timings[..] {
        out(format!("  device / CPU twin time: {:.2}", g.secs / c.secs));
    }
    out(format!(
        "image chain acceptance per proposal ({}): proposed, passed the landmark filter, accepted",
        timings[0].backend
    ));
    for a in &timings[0].acceptance {
        out(format!(
            "  {:<26} {:>6} {:>6} {:>6}  {:>5.1}%",
            a.proposal,
            a.proposed,
            a.filtered,
            a.accepted,
            100.0 * a.accepted as f64 / a.proposed.max(1) as f64
        ));
    }
    Ok(())
}
