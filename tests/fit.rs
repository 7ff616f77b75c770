//! `facemorph fit` end to end on a photo made from the model with known parameters: the fit finds
//! the pose and the landmarks, writes the whole fit folder, is deterministic, resumes, and refuses
//! bad input with one line naming the file.

mod common;

use facemorph::fit::face::FitModel;
use facemorph::render::engine::CpuRenderer;
use facemorph::render::likelihood::{PixelModel, Target};
use facemorph::render::scene::Scene;
use facemorph::render::sh_light::ShLight;
use image::{Rgb, RgbImage};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;

fn facemorph(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_facemorph"))
        .args(args)
        .env(
            "FACEMORPH_BACKEND",
            std::env::var("FACEMORPH_BACKEND").unwrap_or_default(),
        )
        .output()
        .expect("run facemorph")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

struct Truth {
    dir: tempfile::TempDir,
    model: PathBuf,
    photo: PathBuf,
    landmarks: PathBuf,
    scene: Scene,
}

fn backdrop(w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        let v = |a: u32, b: u32, m: u32| ((a * 37 + b * 91 + (a * b) % 53) % m) as u8;
        Rgb([
            30 + v(x, y, 90),
            60 + v(y, x, 120),
            110 + v(x + 3, y * 2, 100),
        ])
    })
}

/// A model file, a 240 × 200 photo of one of its faces turned by `yaw`, and that face's landmarks.
fn truth(yaw: f64) -> Truth {
    let dir = tempfile::tempdir().unwrap();
    let momo = common::dome_momo(50, 6, 3, 4);
    let model = dir.path().join("dome.h5");
    facemorph::model::file::write_momo(&model, &momo).unwrap();
    let fm = FitModel::new(momo, &model, 0).unwrap();
    let (w, h) = (240, 200);
    let mut scene = Scene::new(w, h);
    scene.pose.yaw = yaw;
    scene.pose.pitch = 0.08;
    scene.pose.translation = [15.0, 5.0, -1400.0];
    let mut light = ShLight::ambient(0.9);
    light.coefficients[3] = [0.3, 0.25, 0.25];
    light.coefficients[2] = [0.2, 0.2, 0.2];
    scene.light = light;
    let shape = [1.0, -0.8, 0.5, 0.0, 0.3, -0.2];
    let expression = [0.8, 0.0, -0.5];
    let color = [0.5, -0.5, 0.3, 0.0];
    let back = backdrop(w, h);
    let mut cpu = CpuRenderer::new(
        fm.full.clone(),
        Arc::new(Target::new(&back)),
        PixelModel::default(),
    );
    let a = fm.position_coefficients(&shape, &expression);
    let photo_img = cpu.buffers(&scene, &a, &color).over(&back, 1.0);
    let photo = dir.path().join("face.png");
    photo_img.save(&photo).unwrap();
    let rows = fm.full.positions.rows(
        &fm.momo
            .landmarks
            .iter()
            .map(|l| {
                fm.momo
                    .reference
                    .positions
                    .iter()
                    .position(|p| *p == l.point)
                    .unwrap() as u32
            })
            .collect::<Vec<_>>(),
    );
    let x = rows.instance(&a);
    let mut tlms = String::new();
    for (l, v) in fm.momo.landmarks.iter().zip(x.chunks(3)) {
        let (p, _) = scene
            .camera
            .project(scene.pose.apply([v[0] as f64, v[1] as f64, v[2] as f64]))
            .unwrap();
        tlms += &format!("{} 1 {} {}\n", l.id, p[0], p[1]);
    }
    let landmarks = dir.path().join("face.tlms");
    std::fs::write(&landmarks, tlms).unwrap();
    Truth {
        dir,
        model,
        photo,
        landmarks,
        scene,
    }
}

fn fit_args<'a>(t: &'a Truth, out: &'a str, seed: &'a str, steps: &'a str) -> Vec<&'a str> {
    vec![
        "fit",
        "--model",
        t.model.to_str().unwrap(),
        "--image",
        t.photo.to_str().unwrap(),
        "--landmarks",
        t.landmarks.to_str().unwrap(),
        "-o",
        out,
        "--seed",
        seed,
        "--landmark-steps",
        "1500",
        "--image-steps",
        steps,
        "--size",
        "160",
        "--face-px",
        "100",
    ]
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            (
                p.file_name().unwrap().to_string_lossy().to_string(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn fits_a_photo_of_the_model_and_is_deterministic() {
    let t = truth(std::env::var("FIT_YAW").map_or(0.35, |v| v.parse().unwrap()));
    let steps = std::env::var("FIT_STEPS").unwrap_or("800".into());
    let out = t.dir.path().join("fit");
    let o = facemorph(&fit_args(&t, out.to_str().unwrap(), "7", &steps));
    assert!(o.status.success(), "{}", text(&o));
    let names: Vec<String> = files(&out).into_iter().map(|(n, _)| n).collect();
    for want in [
        "blend.png",
        "chain.csv",
        "fit.json",
        "fitted-landmarks.json",
        "fitted.ply",
        "landmarks.png",
        "layers.exr",
        "photo.png",
        "rendering.png",
        "side-by-side.png",
    ] {
        assert!(names.iter().any(|n| n == want), "{want} missing: {names:?}");
    }
    let folder = facemorph::fit::result::read(&out).unwrap();
    let d = folder.result.details.clone().unwrap();
    let p = &d.parameters.scene.pose;
    eprintln!(
        "landmark error {:.3} px (landmark chain {:.3}), yaw {:.3} (truth {:.3}), pitch {:.3}",
        d.landmark_error_px,
        d.landmark_error_after_landmark_chain_px,
        p.yaw,
        t.scene.pose.yaw,
        p.pitch
    );
    assert!(d.landmark_error_px < 2.0, "{}", d.landmark_error_px);
    // The dome is nearly a sphere, whose turns its smooth shape modes can mimic; the nose and
    // the colours tell the turn, so the yaw comes out with the right sign and too small (0.19–0.24
    // for 0.35 after 800–4000 image steps). The ICT faces of `bench fit` measure the real error.
    assert!(
        (p.yaw - t.scene.pose.yaw).abs() < 0.2 && p.yaw > 0.1,
        "yaw {}",
        p.yaw
    );
    assert!(
        (p.pitch - t.scene.pose.pitch).abs() < 0.1,
        "pitch {}",
        p.pitch
    );
    assert_eq!(folder.result.trace.log_likelihood.len(), 800);
    // The fit is the mean over the second half of the image chain's last three quarters.
    let n: usize = steps.parse().unwrap();
    let rest = n - n / 4;
    assert_eq!(d.averaged_steps, rest - rest / 2);
    let best = d
        .best_sample
        .as_ref()
        .expect("the best sample beside the mean");
    assert_ne!(best, &d.parameters);
    let accepted: usize = d.acceptance_image_chain.iter().map(|a| a.accepted).sum();
    assert!(accepted > 20, "{accepted} accepted image-chain proposals");
    // The chain log has both chains.
    let csv = std::fs::read_to_string(out.join("chain.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 1500 + 800);
    // Same seed, same folder, byte for byte; another seed, another chain.
    let again = t.dir.path().join("again");
    let o = facemorph(&fit_args(&t, again.to_str().unwrap(), "7", &steps));
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        files(&out),
        files(&again),
        "same seed, different fit folder"
    );
    let other = t.dir.path().join("other");
    let o = facemorph(&fit_args(&t, other.to_str().unwrap(), "8", &steps));
    assert!(o.status.success(), "{}", text(&o));
    assert_ne!(
        std::fs::read(out.join("chain.csv")).unwrap(),
        std::fs::read(other.join("chain.csv")).unwrap()
    );
}

#[test]
fn a_folder_of_photos_resumes_what_is_unfinished() {
    let t = truth(-0.2);
    let photos = t.dir.path().join("photos");
    std::fs::create_dir(&photos).unwrap();
    for name in ["a", "b"] {
        std::fs::copy(&t.photo, photos.join(format!("{name}.png"))).unwrap();
        std::fs::copy(&t.landmarks, photos.join(format!("{name}.tlms"))).unwrap();
    }
    let out = t.dir.path().join("fits");
    let args = |resume: bool| {
        let mut a = vec![
            "fit".to_string(),
            "--model".into(),
            t.model.display().to_string(),
            "--image".into(),
            photos.display().to_string(),
            "-o".into(),
            out.display().to_string(),
            "--landmark-steps".into(),
            "200".into(),
            "--image-steps".into(),
            "50".into(),
            "--size".into(),
            "96".into(),
            "--face-px".into(),
            "60".into(),
        ];
        if resume {
            a.push("--resume".into());
        }
        a
    };
    let run = |a: Vec<String>| facemorph(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let o = run(args(false));
    assert!(o.status.success(), "{}", text(&o));
    let b_before = files(&out.join("b"));
    // An unfinished fit: the folder is there but fit.json is not.
    std::fs::remove_file(out.join("a").join("fit.json")).unwrap();
    let o = run(args(true));
    assert!(o.status.success(), "{}", text(&o));
    let s = text(&o);
    assert!(s.contains("b: kept"), "{s}");
    assert!(!s.contains("a: kept"), "{s}");
    assert!(facemorph::fit::result::read(&out.join("a")).is_ok());
    assert_eq!(files(&out.join("b")), b_before);
    // No temporary folders left behind.
    let left: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    assert_eq!(left.len(), 2, "{left:?}");
}

#[test]
fn bad_inputs_get_one_line_naming_the_file() {
    let t = truth(0.0);
    let d = t.dir.path();
    let out = d.join("bad");
    let o = out.to_str().unwrap();
    // `fit` with [model, image, landmarks] must fail with one line naming `file` and `what`.
    let check = |[model, image, landmarks]: [&str; 3], file: &str, what: &str| {
        let args = [
            "fit",
            "--model",
            model,
            "--image",
            image,
            "--landmarks",
            landmarks,
            "-o",
            o,
        ];
        let o = facemorph(&args);
        assert!(!o.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        let line = err
            .lines()
            .find(|l| l.contains(file))
            .unwrap_or("")
            .to_string();
        assert!(
            line.contains(file) && line.to_lowercase().contains(what),
            "{args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    };
    let model = t.model.to_str().unwrap();
    let lms = t.landmarks.to_str().unwrap();
    let photo = t.photo.to_str().unwrap();
    // Not an image.
    let fake = d.join("fake.png");
    std::fs::write(&fake, "not a png").unwrap();
    check([model, fake.to_str().unwrap(), lms], "fake.png", "image");
    // Landmarks outside the image.
    let outside = d.join("outside.tlms");
    std::fs::write(
        &outside,
        std::fs::read_to_string(&t.landmarks)
            .unwrap()
            .replacen(" 1 ", " 1 9999", 1),
    )
    .unwrap();
    check(
        [model, photo, outside.to_str().unwrap()],
        "outside.tlms",
        "outside",
    );
    // Fewer than 5 landmarks.
    let few = d.join("few.tlms");
    let lines: Vec<String> = std::fs::read_to_string(&t.landmarks)
        .unwrap()
        .lines()
        .take(4)
        .map(String::from)
        .collect();
    std::fs::write(&few, lines.join("\n")).unwrap();
    check(
        [model, photo, few.to_str().unwrap()],
        "few.tlms",
        "at least 5",
    );
    // 3-D landmarks are not image landmarks.
    let three = d.join("three.tlms");
    std::fs::write(&three, "0 1 1 2 3\n1 1 4 5 6\n").unwrap();
    check(
        [model, photo, three.to_str().unwrap()],
        "three.tlms",
        "coordinates",
    );
    // A model without colour: fitted with the colour prior, and said so naming the file.
    let shape_only = d.join("shape-only.h5");
    let mut momo = common::dome_momo(30, 3, 0, 0);
    momo.color = None;
    facemorph::model::file::write_momo(&shape_only, &momo).unwrap();
    let so = d.join("shape-only-fit");
    let o2 = facemorph(&[
        "fit",
        "--model",
        shape_only.to_str().unwrap(),
        "--image",
        photo,
        "--landmarks",
        lms,
        "-o",
        so.to_str().unwrap(),
        "--landmark-steps",
        "50",
        "--image-steps",
        "20",
        "--size",
        "96",
        "--face-px",
        "60",
    ]);
    assert!(o2.status.success(), "{}", text(&o2));
    let err = String::from_utf8_lossy(&o2.stderr);
    assert!(
        err.contains("shape-only.h5") && err.contains("colour prior"),
        "{err}"
    );
    // Not a model.
    check([photo, photo, lms], "face.png", "");
    // An occlusion prior that is not a probability.
    let o3 = facemorph(&[
        "fit",
        "--model",
        model,
        "--image",
        photo,
        "--landmarks",
        lms,
        "-o",
        o,
        "--occlusion",
        "1.5",
    ]);
    let err = String::from_utf8_lossy(&o3.stderr);
    assert!(!o3.status.success(), "--occlusion 1.5 succeeded");
    assert!(
        err.trim_end().lines().count() == 1 && err.contains("--occlusion") && err.contains("1.5"),
        "{err}"
    );
    assert!(!out.exists(), "a failed fit left {out:?}");
}

/// The shipped iBUG-68 → BFM-2017 mapping names landmarks a BFM-layout model has, and keeps
/// BFM's sides: its "right.*" points lie at x < 0 (the subject's right, the photo's left), where
/// iBUG puts 36–41, 48 and 31, the points on the left of the photo.
#[test]
fn the_bfm_mapping_keeps_the_sides_of_the_face() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/ibug68-to-bfm2017.json");
    let map: std::collections::BTreeMap<String, String> =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let mut momo = common::dome_momo(30, 3, 0, 2);
    let mesh = momo.reference.clone();
    let nearest = |q: [f64; 2]| {
        let v = mesh
            .positions
            .iter()
            .enumerate()
            .min_by(|a, b| {
                let d = |p: &[f64; 3]| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
                d(a.1).total_cmp(&d(b.1))
            })
            .unwrap()
            .0;
        mesh.positions[v]
    };
    // Where BFM's names say the points are, in its frame (x towards the subject's left).
    momo.landmarks = map
        .values()
        .enumerate()
        .map(|(i, name)| {
            let x = if name.starts_with("right.") {
                -30.0
            } else if name.starts_with("left.") {
                30.0
            } else {
                0.0
            };
            facemorph::landmarks::Landmark {
                id: name.clone(),
                point: nearest([x, -40.0 + 5.0 * i as f64]),
                noise: None,
            }
        })
        .collect();
    let model = FitModel::new(momo, Path::new("bfm.h5"), 0).unwrap();
    let ids: Vec<String> = (0..68).map(|i| i.to_string()).collect();
    let vertices = model.landmark_vertices(&ids, Some(&path)).unwrap();
    assert_eq!(vertices.iter().flatten().count(), map.len());
    let x = |id: usize| mesh.positions[vertices[id].unwrap() as usize][0];
    for id in [31, 36, 39, 48] {
        assert!(x(id) < -10.0, "iBUG {id} is on the photo's left");
    }
    for id in [35, 42, 45, 54] {
        assert!(x(id) > 10.0, "iBUG {id} is on the photo's right");
    }
    for id in [8, 30, 33, 51, 57, 62, 66] {
        assert!(x(id).abs() < 10.0, "iBUG {id} is on the midline");
    }
}

/// The photo's landmarks on the model's landmark vertices.
fn truth_landmarks(t: &Truth, fm: &FitModel) -> Vec<facemorph::fit::posterior::Landmark2d> {
    let tlms = std::fs::read_to_string(&t.landmarks).unwrap();
    tlms.lines()
        .zip(&fm.model_landmark_vertices)
        .map(|(line, &vertex)| {
            let f: Vec<&str> = line.split_whitespace().collect();
            facemorph::fit::posterior::Landmark2d {
                id: f[0].into(),
                target: [f[2].parse().unwrap(), f[3].parse().unwrap()],
                vertex,
                noise: facemorph::fit::landmark_noise::Noise::ISOTROPIC,
            }
        })
        .collect()
}

/// The landmark MAP from the mean face at a wrong pose: no higher a cost than the truth's (whose
/// landmarks fit exactly but whose coefficients the prior charges for), and a point where the
/// cost's central differences vanish in every coefficient and pose parameter.
#[test]
fn the_landmark_map_is_a_stationary_maximum() {
    use facemorph::fit::params::Parameters;
    use facemorph::fit::posterior::Posterior;
    let t = truth(0.35);
    let fm = FitModel::new(common::dome_momo(50, 6, 3, 4), &t.model, 0).unwrap();
    let photo = image::open(&t.photo).unwrap().to_rgb8();
    let renderer = Box::new(CpuRenderer::new(
        fm.morphable.clone(),
        Arc::new(Target::new(&photo)),
        PixelModel::default(),
    ));
    let post = Posterior::new(&fm, truth_landmarks(&t, &fm), 4.0, renderer);
    let mut truth = Parameters::mean(t.scene, 6, 3, 4);
    truth.shape = vec![1.0, -0.8, 0.5, 0.0, 0.3, -0.2];
    truth.expression = vec![0.8, 0.0, -0.5];
    let mut start = Parameters::mean(t.scene, 6, 3, 4);
    start.scene.pose.yaw -= 0.25;
    start.scene.pose.translation[1] += 20.0;
    let cost = |p: &Parameters| -post.filter_terms(p).filter();
    let map = facemorph::fit::landmark_map::solve(&post, &start, 100);
    eprintln!(
        "cost: start {:.3}, truth {:.3}, map {:.3}",
        cost(&start),
        cost(&truth),
        cost(&map)
    );
    assert!(cost(&map) <= cost(&truth) + 1e-6);
    let slope = |change: &dyn Fn(&mut Parameters, f64), h: f64| {
        let at = |d: f64| {
            let mut p = map.clone();
            change(&mut p, d);
            cost(&p)
        };
        (at(h) - at(-h)) / (2.0 * h)
    };
    // The start's slope in the first shape coefficient, for scale.
    let mut s0 = start.clone();
    s0.shape[0] += 1e-3;
    let scale = ((cost(&s0) - cost(&start)) / 1e-3).abs();
    for k in 0..6 {
        let g = slope(&|p, d| p.shape[k] += d, 1e-3);
        assert!(
            g.abs() < 1e-2 * scale.max(1.0),
            "shape {k}: slope {g} (start {scale})"
        );
    }
    for k in 0..3 {
        let g = slope(&|p, d| p.expression[k] += d, 1e-3);
        assert!(g.abs() < 1e-2 * scale.max(1.0), "expression {k}: slope {g}");
        let g = slope(&|p, d| p.scene.pose.translation[k] += d, 1e-3);
        assert!(g.abs() < 1e-2, "translation {k}: slope {g}");
    }
    let g = slope(&|p, d| p.scene.pose.yaw += d, 1e-5);
    assert!(g.abs() < 1.0, "yaw: slope {g}");
}

/// The MAP steps between the chains: the landmark term's gradient against central differences,
/// then the ascent from the mean face at a wrong pose climbs the posterior and recovers the
/// coefficients and the pose that made the photo.
#[test]
fn refine_climbs_the_posterior_towards_the_truth() {
    use facemorph::fit::params::Parameters;
    use facemorph::fit::posterior::Posterior;
    let t = truth(0.35);
    let fm = FitModel::new(common::dome_momo(50, 6, 3, 4), &t.model, 0).unwrap();
    let photo = image::open(&t.photo).unwrap().to_rgb8();
    let lm = truth_landmarks(&t, &fm);
    let target = Arc::new(Target::new(&photo));
    // With an occlusion prior: without one, a contour pixel turning background costs ~100 and
    // the point-sampled contour's jumps stop the ascent after a few steps (coefficient error
    // 1.71 → 1.93 here); the chains, which need no gradient, are what fits then.
    let pixel = PixelModel {
        occlusion: 0.01,
        ..Default::default()
    };
    let renderer = Box::new(CpuRenderer::new(fm.morphable.clone(), target, pixel));
    let mut post = Posterior::new(&fm, lm, 4.0, renderer);
    let (shape, expression) = (vec![1.0, -0.8, 0.5, 0.0, 0.3, -0.2], vec![0.8, 0.0, -0.5]);
    let mut truth = Parameters::mean(t.scene, 6, 3, 4);
    truth.shape = shape.clone();
    truth.expression = expression.clone();
    truth.color = vec![0.5, -0.5, 0.3, 0.0];

    // Landmark gradient: coefficients and pose.
    let mut at = truth.clone();
    at.shape[0] += 0.7;
    at.expression[1] -= 0.5;
    at.scene.pose.yaw += 0.05;
    at.scene.pose.translation[0] += 4.0;
    let (g, dr, dt) = post.landmark_gradient(&at);
    let angles = at.scene.pose.angle_gradient(&dr);
    let central = |change: &dyn Fn(&mut Parameters, f64), h: f64| {
        let l = |d: f64| {
            let mut p = at.clone();
            change(&mut p, d);
            post.landmark_term(&p)
        };
        (l(h) - l(-h)) / (2.0 * h)
    };
    // The instance is f32: differences over steps the rounding cannot swamp, compared to 1e-3.
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-3 * (1.0 + b.abs());
    for k in 0..6 {
        let fd = central(&|p, d| p.shape[k] += d, 1e-2);
        assert!(close(g[k], fd), "shape {k}: {} vs {fd}", g[k]);
    }
    for k in 0..3 {
        let fd = central(&|p, d| p.expression[k] += d, 1e-2);
        assert!(close(g[6 + k], fd), "expression {k}: {} vs {fd}", g[6 + k]);
        let fd = central(&|p, d| p.scene.pose.translation[k] += d, 1e-2);
        assert!(close(dt[k], fd), "translation {k}: {} vs {fd}", dt[k]);
    }
    let fd = central(&|p, d| p.scene.pose.yaw += d, 1e-4);
    assert!(close(angles[0], fd), "yaw: {} vs {fd}", angles[0]);
    let fd = central(&|p, d| p.scene.pose.roll += d, 1e-4);
    assert!(close(angles[2], fd), "roll: {} vs {fd}", angles[2]);

    // The ascent from the mean face, turned and shifted away from the truth.
    let mut start = Parameters::mean(t.scene, 6, 3, 4);
    start.scene.pose.yaw -= 0.08;
    start.scene.pose.translation[1] += 5.0;
    let coefficient_error = |p: &Parameters| -> f64 {
        let d: f64 = p
            .shape
            .iter()
            .zip(&shape)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            + p.expression
                .iter()
                .zip(&expression)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>();
        d.sqrt()
    };
    let mut refine = facemorph::fit::refine::Refine::new(&fm, &photo, pixel, 1);
    let (fitted, report) = refine.run(&mut post, start.clone(), 60).unwrap();
    let (before, after) = (coefficient_error(&start), coefficient_error(&fitted));
    let yaw = (fitted.scene.pose.yaw - t.scene.pose.yaw).abs();
    eprintln!("{report:?}: coefficient error {before:.3} → {after:.3}, yaw error {yaw:.4}");
    assert!(report.end > report.start + 100.0, "{report:?}");
    // Measured: 1.71 → 0.97 and yaw 0.0012 (with the cost-free occlusion of the original
    // likelihood: 1.71 → 2.3, the silhouette grows over the backdrop).
    assert!(after < 0.7 * before, "coefficient error {before} → {after}");
    assert!(yaw < 0.01, "yaw error {yaw} (start 0.08)");
}
