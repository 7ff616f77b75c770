//! Measures where MediaPipe's 468 face-mesh points lie on a model (`landmarker::mapping`): the
//! model's faces are rendered at random shapes, expressions, poses and lights, the landmarker runs
//! on each rendering, and every detected point is looked up in the rendering's own buffers — the
//! triangle and barycentrics under it — which names the reference surface point it landed on,
//! whatever the face's shape. A point's landings are then summarised robustly (the far side of a
//! turned face lands on the wrong surface, and the net guesses there): the median, the landings
//! within [`KEEP_MM`] of it averaged, and the nearest reference vertex to that average.

use super::face::FitModel;
use crate::error::Error;
use crate::landmarker::mapping::{Combination, Mapping, Point};
use crate::landmarker::pipeline::Nets;
use crate::landmarker::NUM_LANDMARKS;
use crate::render::engine::CpuRenderer;
use crate::render::likelihood::{PixelModel, Target};
use crate::render::scene::Scene;
use crate::render::sh_light::ShLight;
use crate::Result;
use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use std::sync::Arc;

/// Landings further than this from a point's median are the net's guesses, not the point.
pub const KEEP_MM: f64 = 8.0;
/// MediaPipe points an iBUG landmark is a weighted sum of.
pub const IBUG_TERMS: usize = 6;
/// Side of the renderings (px); the face spans about half of it, as in the photos the net
/// was trained on after its crop.
const SIZE: u32 = 384;

#[derive(Clone, Debug)]
pub struct Options {
    pub renderings: usize,
    pub seed: u64,
    /// Largest |yaw| (degrees).
    pub yaw_deg: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            renderings: 60,
            seed: 1,
            yaw_deg: 40.0,
        }
    }
}

/// What the measurement found beside the mapping.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// Renderings in which the landmarker found the face.
    pub detected: usize,
    /// Median over mapped points of their spread (mm).
    pub median_spread_mm: f64,
}

/// A smooth grey-blue backdrop: no face-like structure for the detector to find instead.
fn backdrop(rng: &mut impl Rng) -> RgbImage {
    let base = [0, 1, 2].map(|_| rng.random_range(60.0..190.0f32));
    RgbImage::from_fn(SIZE, SIZE, |x, y| {
        let t = (x + y) as f32 / (2 * SIZE) as f32;
        image::Rgb(base.map(|b| (b * (0.8 + 0.4 * t)).clamp(0.0, 255.0) as u8))
    })
}

fn gauss(rng: &mut impl Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// Measures the mapping of `model` (named `name` in the file).
pub fn measure(
    model: &FitModel,
    name: &str,
    nets: &Nets,
    o: &Options,
) -> Result<(Mapping, Report)> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(o.seed);
    let full = &painted(model);
    let reference: Vec<[f64; 3]> = model.momo.reference.positions.to_vec();
    let mut landings: Vec<Vec<[f64; 3]>> = vec![vec![]; NUM_LANDMARKS];
    let mut samples: Vec<Sample> = vec![];
    let mut report = Report::default();
    let ibug: Vec<(String, u32)> = model
        .momo
        .landmarks
        .iter()
        .zip(&model.model_landmark_vertices)
        .filter(|(l, _)| l.id.parse::<u32>().is_ok_and(|i| i < 68))
        .map(|(l, &v)| (l.id.clone(), v))
        .collect();
    for _ in 0..o.renderings {
        let back = backdrop(&mut rng);
        let mut scene = Scene::new(SIZE, SIZE);
        scene.pose.yaw = rng.random_range(-o.yaw_deg..o.yaw_deg).to_radians();
        scene.pose.pitch = rng.random_range(-12f64..12.0).to_radians();
        scene.pose.roll = rng.random_range(-10f64..10.0).to_radians();
        let f = scene.camera.focal_px();
        scene.pose.translation = [
            rng.random_range(-10.0..10.0),
            rng.random_range(-10.0..10.0),
            -f * 220.0 / (0.5 * SIZE as f64),
        ];
        scene.light = ShLight::random(&mut rng);
        let shape: Vec<f64> = (0..model.shape_rank).map(|_| gauss(&mut rng)).collect();
        let expression: Vec<f64> = (0..model.expression_rank)
            .map(|_| 0.3 * gauss(&mut rng))
            .collect();
        let color: Vec<f64> = (0..model.color_rank).map(|_| gauss(&mut rng)).collect();
        let a = model.position_coefficients(&shape, &expression);
        let mut cpu = CpuRenderer::new(
            full.clone(),
            Arc::new(Target::new(&back)),
            PixelModel::default(),
        );
        let buffers = cpu.buffers(&scene, &a, &color);
        let photo = buffers.over(&back, 1.0);
        let Some(face) = nets.faces(&photo)?.into_iter().next() else {
            continue;
        };
        report.detected += 1;
        let mesh = model.momo.instance(&shape, &expression, &[]);
        samples.push(Sample {
            frontal: scene.pose.yaw.abs() < FRONTAL_YAW.to_radians(),
            points: face
                .points
                .iter()
                .map(|p| [p[0] as f64, p[1] as f64])
                .collect(),
            truth: ibug
                .iter()
                .map(|(_, v)| {
                    scene
                        .camera
                        .project(scene.pose.apply(mesh.positions[*v as usize]))
                        .map(|q| q.0)
                })
                .collect(),
        });
        for (k, p) in face.points.iter().enumerate() {
            let (x, y) = (p[0].floor(), p[1].floor());
            if !(x >= 0.0 && y >= 0.0 && x < SIZE as f32 && y < SIZE as f32) {
                continue;
            }
            let Some(px) = buffers.pixels[(y as u32 * SIZE + x as u32) as usize] else {
                continue;
            };
            let tri = full.triangles[px.triangle as usize];
            let mut q = [0.0; 3];
            for (c, &v) in tri.iter().enumerate() {
                for a in 0..3 {
                    q[a] += px.bary[c] as f64 * reference[v as usize][a];
                }
            }
            landings[k].push(q);
        }
    }
    if report.detected == 0 {
        return Err(Error::msg(format!(
            "{name}: the landmarker found no face in any of {} renderings of the model",
            o.renderings
        )));
    }
    let centres: Vec<Option<([f64; 3], f64, usize)>> =
        landings.iter().map(|l| robust_centre(l)).collect();
    let points: Vec<Option<Point>> = centres
        .iter()
        .map(|c| {
            c.map(|(centre, spread, hits)| Point {
                vertex: nearest(&reference, centre),
                spread_mm: spread,
                hits,
            })
        })
        .collect();
    let mut spreads: Vec<f64> = points.iter().flatten().map(|p| p.spread_mm).collect();
    spreads.sort_by(f64::total_cmp);
    report.median_spread_mm = spreads.get(spreads.len() / 2).copied().unwrap_or(f64::NAN);
    let centre_only: Vec<Option<[f64; 3]>> = centres.iter().map(|c| c.map(|c| c.0)).collect();
    let ibug = ibug
        .iter()
        .enumerate()
        .map(|(k, (id, v))| {
            let near = Mapping::combination(reference[*v as usize], &centre_only, IBUG_TERMS);
            // The jaw line is a silhouette in photos (300-W's convention) but fixed vertices on
            // the model: learn it from the near-frontal renderings only, where the two agree.
            let jaw = id.parse::<u32>().is_ok_and(|i| i <= 16);
            let used: Vec<&Sample> = samples.iter().filter(|s| !jaw || s.frontal).collect();
            Combination {
                id: id.clone(),
                terms: regress(&near, &used, k),
            }
        })
        .filter(|c| !c.terms.is_empty())
        .collect();
    Ok((
        Mapping {
            model: name.to_string(),
            model_sha256: None,
            renderings: o.renderings,
            points,
            ibug,
        },
        report,
    ))
}

/// `facemorph landmark-mapping`: the mapping of the model file `model` measured with the
/// networks in `nets`, written to `out` (refused where it is the model).
pub fn write_file(
    model_path: &std::path::Path,
    nets: &std::path::Path,
    out: &std::path::Path,
    o: &Options,
) -> Result<Report> {
    crate::output::guard::apart(&[("-o", out)], &[("--model", model_path)])?;
    let model = super::batch::load_model(model_path, 0)?;
    let nets = Nets::load(nets)?;
    let (mut mapping, report) = measure(&model, &model_path.display().to_string(), &nets, o)?;
    mapping.model_sha256 = Some(crate::output::result::sha256_file(model_path)?.1);
    mapping.write(out)?;
    Ok(report)
}

/// Brows, lips and eyes painted on the model's colour at its own iBUG landmarks
/// ([`crate::landmarks::paint`]). The renderings are otherwise textureless, and the net then
/// guesses the brows from the brow ridge alone: without paint it found the face in 113 of 200
/// renderings, its brow points landed ~12 mm below the model's brow landmarks, and the mapped brows
/// of real photos (the astronaut, james) came out 13–15 % of the eye distance too high.
pub fn painted(model: &FitModel) -> Arc<crate::render::morphable::Morphable> {
    use crate::render::morphable::{Basis, Morphable};
    let full = &model.full;
    let reference = &model.momo.reference.positions;
    let at = |id: usize| -> Option<[f64; 3]> {
        let k = model
            .momo
            .landmarks
            .iter()
            .position(|l| l.id == id.to_string())?;
        Some(reference[model.model_landmark_vertices[k] as usize])
    };
    let mut mean = full.colors.mean.clone();
    for (v, c) in crate::landmarks::paint::features(reference, &at)
        .iter()
        .enumerate()
    {
        if let Some(c) = c {
            mean[3 * v..3 * v + 3].copy_from_slice(c);
        }
    }
    Arc::new(Morphable {
        triangles: full.triangles.clone(),
        positions: full.positions.clone(),
        colors: Basis::new(mean, full.colors.columns.clone()),
    })
}

/// One detected rendering: the 468 points and the model's iBUG landmarks projected (None: behind
/// the camera), photo pixels.
struct Sample {
    frontal: bool,
    points: Vec<[f64; 2]>,
    truth: Vec<Option<[f64; 2]>>,
}

/// Renderings turned less than this count as frontal for the jaw line.
const FRONTAL_YAW: f64 = 15.0;

/// Ridge weight (px² per unit weight²) pulling the learned weights towards the geometric ones.
const RIDGE_PX2: f64 = 4.0;

/// The weights over `start`'s MediaPipe points that best predict landmark `k` in the renderings
/// (least squares in pixels, summing to 1, pulled towards `start`'s geometric weights).
fn regress(start: &[(usize, f64)], samples: &[&Sample], k: usize) -> Vec<(usize, f64)> {
    let n = start.len();
    if n == 0 {
        return vec![];
    }
    let m = n + 1;
    let mut a = vec![vec![0.0; m]; m];
    let mut b = vec![0.0; m];
    for s in samples {
        let Some(t) = s.truth[k] else { continue };
        for i in 0..n {
            let pi = s.points[start[i].0];
            for j in 0..n {
                let pj = s.points[start[j].0];
                a[i][j] += 2.0 * (pi[0] * pj[0] + pi[1] * pj[1]);
            }
            b[i] += 2.0 * (pi[0] * t[0] + pi[1] * t[1]);
        }
    }
    for i in 0..n {
        a[i][i] += 2.0 * RIDGE_PX2;
        b[i] += 2.0 * RIDGE_PX2 * start[i].1;
        a[i][n] = 1.0;
        a[n][i] = 1.0;
    }
    b[n] = 1.0;
    match crate::landmarker::mapping::solve(a, b) {
        Some(w) if w.iter().all(|v| v.is_finite()) => {
            start.iter().zip(w).map(|(&(i, _), w)| (i, w)).collect()
        }
        _ => start.to_vec(),
    }
}

/// The median landing, then the mean of the landings within [`KEEP_MM`] of it, their RMS
/// distance from that mean and their count; None with fewer than 3 kept.
fn robust_centre(l: &[[f64; 3]]) -> Option<([f64; 3], f64, usize)> {
    if l.len() < 3 {
        return None;
    }
    let median = [0, 1, 2].map(|a| {
        let mut v: Vec<f64> = l.iter().map(|p| p[a]).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    });
    let dist =
        |p: &[f64; 3], c: &[f64; 3]| (0..3).map(|a| (p[a] - c[a]).powi(2)).sum::<f64>().sqrt();
    let kept: Vec<&[f64; 3]> = l.iter().filter(|p| dist(p, &median) <= KEEP_MM).collect();
    if kept.len() < 3 {
        return None;
    }
    let n = kept.len() as f64;
    let mean = [0, 1, 2].map(|a| kept.iter().map(|p| p[a]).sum::<f64>() / n);
    let rms = (kept.iter().map(|p| dist(p, &mean).powi(2)).sum::<f64>() / n).sqrt();
    Some((mean, rms, kept.len()))
}

fn nearest(vertices: &[[f64; 3]], p: [f64; 3]) -> u32 {
    let d = |v: &[f64; 3]| (0..3).map(|a| (v[a] - p[a]).powi(2)).sum::<f64>();
    (0..vertices.len())
        .min_by(|&i, &j| d(&vertices[i]).total_cmp(&d(&vertices[j])))
        .unwrap_or(0) as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_robust_centre_ignores_the_guesses() {
        let mut l = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ];
        l.push([40.0, 0.0, 0.0]);
        let (c, rms, kept) = robust_centre(&l).unwrap();
        assert_eq!(kept, 4);
        assert!((c[0] - 0.5).abs() < 1e-12 && (c[1] - 0.5).abs() < 1e-12);
        assert!((rms - 0.5f64.sqrt()).abs() < 1e-12);
        assert!(robust_centre(&l[..2]).is_none());
    }
}
