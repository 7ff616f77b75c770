//! Image formation and the rasterize-and-shade likelihood: the device against its CPU twin, the
//! rasterizer against brute-force ray casting, SH shading against the closed-form irradiance, and
//! the likelihood's maximum at the parameters that made the photo.

mod common;

use facemorph::render::engine::{CpuRenderer, Renderer};
use facemorph::render::likelihood::{PixelModel, Target};
use facemorph::render::morphable::Morphable;
use facemorph::render::scene::Scene;
use facemorph::render::sh_light::ShLight;
use image::{Rgb, RgbImage};
use std::sync::Arc;

fn scene(w: u32, h: u32, yaw: f64) -> Scene {
    let mut s = Scene::new(w, h);
    s.pose.yaw = yaw;
    s.pose.pitch = 0.1;
    s.pose.roll = -0.05;
    s.pose.translation = [3.0, -5.0, -900.0];
    // Fill most of the picture with the face.
    s.camera.focal_length = 7.5 * 900.0 / 230.0 * h as f64 / w as f64 * 7.2 / 7.5;
    s.camera.sensor_width = 7.2;
    let mut light = ShLight::ambient(0.8);
    light.coefficients[1] = [0.3, 0.25, 0.2];
    light.coefficients[3] = [0.4, 0.35, 0.3];
    light.coefficients[2] = [0.2, 0.2, 0.2];
    light.coefficients[6] = [-0.1, -0.05, 0.0];
    s.light = light;
    s
}

/// A photo with structure everywhere (so the background histogram is not one bin).
fn backdrop(w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        let v = |a: u32, b: u32, m: u32| ((a * 37 + b * 91 + (a * b) % 53) % m) as u8;
        Rgb([
            60 + v(x, y, 120),
            40 + v(y, x, 150),
            90 + v(x + 3, y * 2, 100),
        ])
    })
}

fn coefficients(rank: usize, scale: f64) -> Vec<f64> {
    (0..rank)
        .map(|k| scale * ((k * 7 % 5) as f64 - 2.0) * 0.5)
        .collect()
}

/// The rendering over the backdrop: the photo the true parameters explain best.
fn photo(m: &Arc<Morphable>, s: &Scene, shape: &[f64], color: &[f64]) -> RgbImage {
    let back = backdrop(s.camera.width, s.camera.height);
    let mut cpu = CpuRenderer::new(
        m.clone(),
        Arc::new(Target::new(&back)),
        PixelModel::default(),
    );
    cpu.buffers(s, shape, color).over(&back, 1.0)
}

#[test]
fn device_matches_its_cpu_twin() {
    if !common::gpu_available() {
        return;
    }
    use facemorph::render::device::GpuRenderer;
    let m = Arc::new(common::dome_morphable(120, 6, 4));
    let (w, h) = (160, 200);
    let truth = scene(w, h, 0.3);
    let (shape, color) = (coefficients(6, 1.0), coefficients(4, 1.0));
    let target = Arc::new(Target::new(&photo(&m, &truth, &shape, &color)));
    let mut gpu = GpuRenderer::new(m.clone(), target.clone(), PixelModel::default()).unwrap();
    gpu.keep_colors = true;
    let mut cpu = CpuRenderer::new(m.clone(), target.clone(), PixelModel::default());
    // A sequence that exercises every cache path: all new, pose only, light only, colour only,
    // shape only, unchanged, a strong turn with self-occlusion.
    let mut scenes = vec![];
    let mut s = scene(w, h, 0.25);
    scenes.push((s, shape.clone(), color.clone()));
    s.pose.yaw = 0.35;
    scenes.push((s, shape.clone(), color.clone()));
    s.light.coefficients[3] = [0.1, 0.5, 0.2];
    scenes.push((s, shape.clone(), color.clone()));
    scenes.push((s, shape.clone(), coefficients(4, -0.7)));
    scenes.push((s, coefficients(6, 0.4), coefficients(4, -0.7)));
    scenes.push((s, coefficients(6, 0.4), coefficients(4, -0.7)));
    // One coefficient per part: the delta updates.
    let mut one = coefficients(6, 0.4);
    one[0] += 0.8;
    let mut two = coefficients(4, -0.7);
    two[3] -= 0.5;
    scenes.push((s, one.clone(), coefficients(4, -0.7)));
    scenes.push((s, one, two));
    s.pose.yaw = -0.75;
    s.color_transform.contrast = 0.7;
    s.color_transform.gain = [1.1, 0.9, 1.0];
    scenes.push((s, shape.clone(), color.clone()));
    for (i, (s, a, c)) in scenes.iter().enumerate() {
        let eg = gpu.evaluate(s, a, c).unwrap();
        let ec = cpu.evaluate(s, a, c).unwrap();
        // Compare the face pixels' part too: the background constant dominates the total.
        let (fg, fc) = (
            eg.log_likelihood - target.background_sum,
            ec.log_likelihood - target.background_sum,
        );
        let rel = (eg.log_likelihood - ec.log_likelihood).abs() / ec.log_likelihood.abs();
        let rel_face = (fg - fc).abs() / fc.abs();
        assert!(
            rel < 1e-4 && rel_face < 1e-4,
            "scene {i}: GPU {fg} vs CPU {fc} (rel {rel_face:.2e})"
        );
        assert_eq!(eg.face_pixels, ec.face_pixels, "scene {i}");
        let ids = gpu.read_ids().unwrap();
        let vis = cpu.visibility().unwrap().clone();
        let same = ids.iter().zip(&vis.ids).filter(|(a, b)| a == b).count();
        let frac = same as f64 / ids.len() as f64;
        assert!(
            frac >= 0.999,
            "scene {i}: {:.4}% of pixels agree on the triangle",
            100.0 * frac
        );
        assert!(
            vis.covered() > 5000,
            "scene {i}: the face covers only {} pixels",
            vis.covered()
        );
        let colors = gpu.read_colors().unwrap();
        let buffers = cpu.buffers(s, a, c);
        let mut worst = 0f32;
        for (p, (g, b)) in colors.iter().zip(&buffers.pixels).enumerate() {
            if ids[p] == vis.ids[p] {
                if let (Some(g), Some(b)) = (g, b) {
                    for ch in 0..3 {
                        worst = worst.max((g[ch] - b.color[ch]).abs());
                    }
                }
            }
        }
        assert!(worst <= 1.0 / 255.0, "scene {i}: colours differ by {worst}");
        eprintln!(
            "scene {i}: ℓ GPU {:.3} CPU {:.3}, {:.4}% same triangle, worst colour {worst:.2e}",
            eg.log_likelihood,
            ec.log_likelihood,
            100.0 * frac
        );
    }
    // The occlusion prior's branch of the shader: same sums, and not those without it.
    let occluded = PixelModel {
        occlusion: 0.01,
        ..Default::default()
    };
    let mut gpu_o = GpuRenderer::new(m.clone(), target.clone(), occluded).unwrap();
    let mut cpu_o = CpuRenderer::new(m.clone(), target.clone(), occluded);
    for (i, (s, a, c)) in scenes.iter().enumerate() {
        let fg = gpu_o.evaluate(s, a, c).unwrap().log_likelihood - target.background_sum;
        let fc = cpu_o.evaluate(s, a, c).unwrap().log_likelihood - target.background_sum;
        let plain = cpu.evaluate(s, a, c).unwrap().log_likelihood - target.background_sum;
        assert!(
            (fg - fc).abs() < 1e-4 * fc.abs(),
            "scene {i}, ρ = 0.01: GPU {fg} vs CPU {fc}"
        );
        assert!(
            fc > plain,
            "scene {i}: the occlusion prior changes nothing ({fc} vs {plain})"
        );
    }
}

/// Möller–Trumbore in f64: the nearest hit of the ray from the eye through (px, py).
fn cast(mesh: &[[f64; 3]], tris: &[[u32; 3]], dir: [f64; 3]) -> Option<(usize, f64)> {
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let mut best: Option<(usize, f64)> = None;
    for (ti, t) in tris.iter().enumerate() {
        let [a, b, c] = t.map(|v| mesh[v as usize]);
        let (e1, e2) = (sub(b, a), sub(c, a));
        let p = cross(dir, e2);
        let det = dot(e1, p);
        if det.abs() < 1e-14 {
            continue;
        }
        let s = [-a[0], -a[1], -a[2]];
        let u = dot(s, p) / det;
        let q = cross(s, e1);
        let v = dot(dir, q) / det;
        let t = dot(e2, q) / det;
        if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0 && best.is_none_or(|(_, bt)| t < bt) {
            best = Some((ti, t));
        }
    }
    best
}

#[test]
fn coverage_matches_brute_force_ray_casting() {
    let m = Arc::new(common::dome_morphable(24, 0, 0));
    let (w, h) = (48, 60);
    let s = scene(w, h, 0.6);
    let target = Arc::new(Target::new(&backdrop(w, h)));
    let mut cpu = CpuRenderer::new(m.clone(), target.clone(), PixelModel::default());
    cpu.evaluate(&s, &[], &[]).unwrap();
    let vis = cpu.visibility().unwrap().clone();
    let eye: Vec<[f64; 3]> = m
        .positions
        .mean
        .chunks(3)
        .map(|p| s.pose.apply([p[0] as f64, p[1] as f64, p[2] as f64]))
        .collect();
    let f = s.camera.focal_px();
    let c = s.camera.centre_px();
    let (mut covered, mut same_triangle) = (0, 0);
    for y in 0..h as usize {
        for x in 0..w as usize {
            let dir = [
                (x as f64 + 0.5 - c[0]) / f,
                -(y as f64 + 0.5 - c[1]) / f,
                -1.0,
            ];
            let hit = cast(&eye, &m.triangles, dir);
            let i = y * w as usize + x;
            assert_eq!(hit.is_some(), vis.ids[i] != 0, "pixel ({x}, {y}) coverage");
            if let Some((t, _)) = hit {
                covered += 1;
                same_triangle += (vis.triangle(i) == Some(t as u32)) as usize;
            }
        }
    }
    assert!(covered > 1000, "{covered}");
    // The nearest triangle agrees except on shared edges, where either neighbour is right.
    assert!(
        same_triangle as f64 >= 0.97 * covered as f64,
        "{same_triangle} of {covered}"
    );
    if common::gpu_available() {
        let mut gpu =
            facemorph::render::device::GpuRenderer::new(m.clone(), target, PixelModel::default())
                .unwrap();
        gpu.evaluate(&s, &[], &[]).unwrap();
        let ids = gpu.read_ids().unwrap();
        let covered_gpu = ids.iter().filter(|&&v| v != 0).count();
        assert_eq!(covered_gpu, vis.covered());
    }
}

/// A unit-albedo sphere under a band-limited light shows E(n)/π at every pixel, n the sphere's
/// normal where the pixel's ray meets it.
#[test]
fn sphere_shading_is_the_closed_form_irradiance() {
    use facemorph::render::morphable::Basis;
    let (nu, nv) = (256usize, 128usize);
    let mut pos = vec![];
    for j in 0..=nv {
        let theta = std::f64::consts::PI * j as f64 / nv as f64;
        for i in 0..nu {
            let phi = 2.0 * std::f64::consts::PI * i as f64 / nu as f64;
            pos.extend(
                [
                    theta.sin() * phi.cos(),
                    theta.cos(),
                    theta.sin() * phi.sin(),
                ]
                .map(|v| (50.0 * v) as f32),
            );
        }
    }
    let mut tris = vec![];
    for j in 0..nv as u32 {
        for i in 0..nu as u32 {
            let a = j * nu as u32 + i;
            let b = j * nu as u32 + (i + 1) % nu as u32;
            tris.push([a, b, a + nu as u32]);
            tris.push([b, b + nu as u32, a + nu as u32]);
        }
    }
    let n = pos.len() / 3;
    let m = Arc::new(Morphable {
        triangles: tris,
        positions: Basis::constant(pos),
        colors: Basis::constant(vec![1.0; 3 * n]),
    });
    let (w, h) = (96, 96);
    let mut s = Scene::new(w, h);
    s.pose.translation = [0.0, 0.0, -400.0];
    s.camera.focal_length = 26.0;
    s.light = ShLight::ambient(0.0);
    for (j, c) in s.light.coefficients.iter_mut().enumerate() {
        *c = [
            0.9 - 0.08 * j as f64,
            0.1 * ((j * 3) % 4) as f64 - 0.1,
            0.05 * j as f64 - 0.2,
        ];
    }
    let target = Arc::new(Target::new(&backdrop(w, h)));
    let mut cpu = CpuRenderer::new(m.clone(), target, PixelModel::default());
    let b = cpu.buffers(&s, &[], &[]);
    let f = s.camera.focal_px();
    let c = s.camera.centre_px();
    let (mut worst, mut count) = (0f64, 0);
    for y in 0..h {
        for x in 0..w {
            let Some(px) = b.pixels[(y * w + x) as usize] else {
                continue;
            };
            let d = [
                (x as f64 + 0.5 - c[0]) / f,
                -(y as f64 + 0.5 - c[1]) / f,
                -1.0,
            ];
            // Ray o + t·d against the sphere of radius 50 about (0, 0, −400).
            let oc = [0.0, 0.0, 400.0];
            let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            let bq = d[0] * oc[0] + d[1] * oc[1] + d[2] * oc[2];
            let disc = bq * bq - dd * (400.0f64 * 400.0 - 2500.0);
            if disc <= 0.0 {
                continue;
            }
            let t = (-bq - disc.sqrt()) / dd;
            let hit = [t * d[0], t * d[1], t * d[2] + 400.0];
            // Skip the silhouette, where the tessellation and the sphere part ways.
            if hit[2] < 15.0 {
                continue;
            }
            let normal = hit.map(|v| v / 50.0);
            let want = s.light.shading(normal);
            for ch in 0..3 {
                worst = worst.max((px.shading[ch] as f64 - want[ch]).abs());
            }
            count += 1;
        }
    }
    eprintln!("worst shading error {worst:.2e} over {count} pixels");
    assert!(count > 3000, "{count}");
    assert!(
        worst < 1e-3,
        "worst shading error {worst:.2e} over {count} pixels"
    );
}

#[test]
fn likelihood_is_maximal_at_the_parameters_that_made_the_photo() {
    let m = Arc::new(common::dome_morphable(90, 4, 3));
    let (w, h) = (96, 120);
    let truth = scene(w, h, 0.2);
    let (shape, color) = (coefficients(4, 1.0), coefficients(3, 1.0));
    let target = Arc::new(Target::new(&photo(&m, &truth, &shape, &color)));
    let mut renderers: Vec<Box<dyn Renderer>> = vec![Box::new(CpuRenderer::new(
        m.clone(),
        target.clone(),
        PixelModel::default(),
    ))];
    if common::gpu_available() {
        renderers.push(Box::new(
            facemorph::render::device::GpuRenderer::new(
                m.clone(),
                target.clone(),
                PixelModel::default(),
            )
            .unwrap(),
        ));
    }
    for r in renderers.iter_mut() {
        let best = r.evaluate(&truth, &shape, &color).unwrap().log_likelihood;
        let mut check = |name: &str, s: &Scene, a: &[f64], c: &[f64]| {
            let l = r.evaluate(s, a, c).unwrap().log_likelihood;
            assert!(
                l < best,
                "{}: {name} gives {l} ≥ {best} at the truth",
                r.backend()
            );
        };
        for d in [-1.0, 1.0] {
            let mut s = truth;
            s.pose.yaw += 0.02 * d;
            check("yaw", &s, &shape, &color);
            let mut s = truth;
            s.pose.pitch += 0.02 * d;
            check("pitch", &s, &shape, &color);
            let mut s = truth;
            s.pose.roll += 0.02 * d;
            check("roll", &s, &shape, &color);
            let mut s = truth;
            s.pose.translation[0] += 2.0 * d;
            check("x", &s, &shape, &color);
            let mut s = truth;
            s.pose.translation[2] += 20.0 * d;
            check("distance", &s, &shape, &color);
            let mut s = truth;
            s.light.coefficients[0][1] += 0.1 * d;
            check("ambient light", &s, &shape, &color);
            let mut s = truth;
            s.light.coefficients[3][0] += 0.1 * d;
            check("directional light", &s, &shape, &color);
            let mut s = truth;
            s.color_transform.gain[2] += 0.05 * d;
            check("gain", &s, &shape, &color);
            let mut s = truth;
            s.color_transform.contrast += 0.1 * d;
            check("contrast", &s, &shape, &color);
            for k in 0..shape.len() {
                let mut a = shape.clone();
                a[k] += 0.5 * d;
                check(&format!("shape {k}"), &truth, &a, &color);
            }
            for k in 0..color.len() {
                let mut c = color.clone();
                c[k] += 0.5 * d;
                check(&format!("colour {k}"), &truth, &shape, &c);
            }
        }
    }
}

/// A change of the scene, position or colour coefficients by a step.
type Change<'a> = dyn Fn(f64, &mut Scene, &mut Vec<f64>, &mut Vec<f64>) + 'a;

/// The image term's analytic gradient (fixed visibility + flow + silhouette) against central
/// differences of the exact likelihood away from the optimum: per shape coefficient, on the whole
/// face (the silhouette dominates) and on a close-up the face fills (shading and flow only); per
/// colour coefficient and light coefficient (smooth at a fixed visibility).
#[test]
fn image_gradient_matches_finite_differences() {
    let m = Arc::new(common::dome_morphable(120, 6, 4));
    let (w, h) = (160, 200);
    let whole = scene(w, h, 0.3);
    let mut close = whole;
    close.camera.focal_length *= 3.0;
    let (shape, color) = (coefficients(6, 1.0), coefficients(4, 1.0));
    let shifted = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .enumerate()
            .map(|(k, a)| a + if k % 2 == 0 { 0.6 } else { -0.4 })
            .collect()
    };
    let (at, at_color) = (shifted(&shape), shifted(&color));
    let mut lit = whole.light;
    lit.coefficients[0][0] += 0.1;
    lit.coefficients[2][1] -= 0.15;
    lit.coefficients[4][2] += 0.1;
    let agree = |name: &str, analytic: &[f64], numeric: &[f64], c: f64, r: std::ops::Range<f64>| {
        let dot: f64 = analytic.iter().zip(numeric).map(|(a, b)| a * b).sum();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let cosine = dot / (norm(analytic) * norm(numeric));
        let ratio = norm(analytic) / norm(numeric);
        eprintln!("{name}: analytic {analytic:.1?}\n  numeric {numeric:.1?}\n  cosine {cosine:.4} ratio {ratio:.3}");
        assert!(cosine > c, "{name}: cosine {cosine}");
        assert!(r.contains(&ratio), "{name}: ratio {ratio}");
    };
    for (name, truth) in [("whole face", whole), ("close-up", close)] {
        let target = Arc::new(Target::new(&photo(&m, &truth, &shape, &color)));
        let mut cpu = CpuRenderer::new(m.clone(), target, PixelModel::default());
        let mut s = truth;
        s.light = lit;
        let (_, analytic) = cpu.gradient(&s, &at, &at_color).unwrap();
        let covered = cpu.visibility().unwrap().covered();
        if name == "close-up" {
            assert_eq!(covered, (w * h) as usize, "the close-up has a silhouette");
        }
        let mut central = |step: f64, change: &Change<'_>| {
            let mut l = |d: f64| {
                let (mut s, mut a, mut c) = (s, at.clone(), at_color.clone());
                change(d, &mut s, &mut a, &mut c);
                cpu.evaluate(&s, &a, &c).unwrap().log_likelihood
            };
            (l(step) - l(-step)) / (2.0 * step)
        };
        // Shape and pose: without a silhouette the gradient is exact up to the differences' own
        // error; with one, the edge estimate is within what one-pixel coverage steps allow.
        let (c, r) = if name == "close-up" {
            (0.999, 0.98..1.02)
        } else {
            (0.97, 0.75..1.33)
        };
        let numeric: Vec<f64> = (0..at.len())
            .map(|k| central(0.1, &|d, _, a, _| a[k] += d))
            .collect();
        agree(
            &format!("{name}, shape"),
            &analytic.positions,
            &numeric,
            c,
            r.clone(),
        );
        let numeric: Vec<f64> = (0..at_color.len())
            .map(|k| central(0.01, &|d, _, _, c| c[k] += d))
            .collect();
        agree(
            &format!("{name}, colour"),
            &analytic.colors,
            &numeric,
            0.999,
            0.98..1.02,
        );
        let picks = [(0, 0), (1, 1), (2, 1), (3, 2), (4, 2), (6, 0), (8, 1)];
        let numeric: Vec<f64> = picks
            .iter()
            .map(|&(j, ch)| central(0.01, &|d, s, _, _| s.light.coefficients[j][ch] += d))
            .collect();
        let light: Vec<f64> = picks.iter().map(|&(j, ch)| analytic.light[j][ch]).collect();
        agree(
            &format!("{name}, light"),
            &light,
            &numeric,
            0.999,
            0.98..1.02,
        );
        // Pose: angles (through ∂ℓ/∂R) and translation, moving pixels as shape does.
        // On the whole face, steps of about a pixel: a face pixel that turns background costs
        // ~100 without an occlusion prior, so differences over fewer crossings are mostly noise.
        let (turn, shift) = if name == "close-up" {
            (0.002, 0.2)
        } else {
            (0.01, 1.5)
        };
        let mut numeric: Vec<f64> = (0..3)
            .map(|k| {
                central(turn, &|d, s, _, _| match k {
                    0 => s.pose.yaw += d,
                    1 => s.pose.pitch += d,
                    _ => s.pose.roll += d,
                })
            })
            .collect();
        numeric.extend((0..3).map(|k| central(shift, &|d, s, _, _| s.pose.translation[k] += d)));
        let mut pose: Vec<f64> = s.pose.angle_gradient(&analytic.rotation).to_vec();
        pose.extend(analytic.translation);
        // Angles and millimetres on one scale: ℓ per 0.01 rad and per mm.
        let unit = [0.01, 0.01, 0.01, 1.0, 1.0, 1.0];
        let scaled = |v: &[f64]| -> Vec<f64> { v.iter().zip(unit).map(|(a, u)| a * u).collect() };
        agree(
            &format!("{name}, pose"),
            &scaled(&pose),
            &scaled(&numeric),
            c,
            r,
        );
    }
}

#[test]
fn exr_layers_round_trip() {
    let m = Arc::new(common::dome_morphable(40, 2, 2));
    let (w, h) = (40, 50);
    let s = scene(w, h, 0.1);
    let mut cpu = CpuRenderer::new(
        m,
        Arc::new(Target::new(&backdrop(w, h))),
        PixelModel::default(),
    );
    let b = cpu.buffers(&s, &[0.5, -0.5], &[0.2]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("layers.exr");
    b.write_exr(&path).unwrap();
    let img = exr::prelude::read_all_flat_layers_from_file(&path).unwrap();
    let layer = &img.layer_data[0];
    let names: Vec<String> = layer
        .channel_data
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    for want in [
        "A",
        "B",
        "G",
        "R",
        "albedo.B",
        "albedo.G",
        "albedo.R",
        "barycentric.X",
        "barycentric.Y",
        "barycentric.Z",
        "depth.Z",
        "normal.X",
        "normal.Y",
        "normal.Z",
        "shading.B",
        "shading.G",
        "shading.R",
        "triangle.id",
    ] {
        assert!(
            names.iter().any(|n| n == want),
            "{want} missing from {names:?}"
        );
    }
    let ch = |name: &str| {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .unwrap()
    };
    let depth = ch("depth.Z")
        .sample_data
        .values_as_f32()
        .collect::<Vec<_>>();
    let ids: Vec<u32> = match &ch("triangle.id").sample_data {
        exr::prelude::FlatSamples::U32(v) => v.clone(),
        other => panic!("triangle ids stored as {other:?}"),
    };
    for (i, p) in b.pixels.iter().enumerate() {
        match p {
            Some(s) => {
                assert_eq!(ids[i], s.triangle);
                assert_eq!(depth[i], s.depth);
            }
            None => {
                assert_eq!(ids[i], u32::MAX);
                assert!(depth[i].is_infinite());
            }
        }
    }
}
