//! A real face model that tests can make: the ICT FaceKit's own identity and expression modes
//! (`datasets::facekit_model`, from ../shared/data/ict-facekit.tar.xz; the tests skip without
//! it). On it: a rendered face at a known pose, whose detected landmarks land on the model's
//! projected ones (the landmarker and the mapping measured on the model agree with the model),
//! and fits of the real photos with given points (the astronaut's dlib 68, james's two camera
//! photos with his scan's landmarks projected) whose fitted landmarks are within 5 % of the
//! outer-eye-corner distance of the given ones.

mod common;

use facemorph::fit::face::FitModel;
use facemorph::landmarker::pipeline::Nets;
use facemorph::render::engine::CpuRenderer;
use facemorph::render::likelihood::{PixelModel, Target};
use facemorph::render::scene::Scene;
use image::RgbImage;
use std::path::Path;
use std::sync::Arc;

const NETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/mediapipe");

struct Kit {
    _dir: tempfile::TempDir,
    model: FitModel,
}

/// The FaceKit model (60 identity modes and the blendshapes) written as a model file and read
/// back as the fit reads it; None without ../shared.
fn kit() -> Option<Kit> {
    let archive = common::shared_file("ict-facekit.tar.xz")?;
    let dir = tempfile::tempdir().unwrap();
    let ok = std::process::Command::new("tar")
        .arg("xJf")
        .arg(&archive)
        .arg("-C")
        .arg(dir.path())
        .status()
        .unwrap()
        .success();
    assert!(ok, "tar could not extract {}", archive.display());
    let kit = facemorph::datasets::ict::load(
        &dir.path().join("ict_facekit"),
        facemorph::datasets::ict::FACE_VERTICES,
    )
    .unwrap();
    let momo = facemorph::datasets::facekit_model::momo(&kit, 60, true).unwrap();
    let path = dir.path().join("facekit.h5");
    facemorph::model::file::write_momo(&path, &momo).unwrap();
    let model = facemorph::fit::batch::load_model(&path, 0).unwrap();
    Some(Kit { _dir: dir, model })
}

/// Mean distance of `a` to `b` by id over `ids`, and the outer-eye-corner distance of `b`.
fn error(
    a: &[(String, [f64; 2])],
    b: &[(String, [f64; 2])],
    ids: std::ops::Range<usize>,
) -> (f64, f64) {
    let at = |v: &[(String, [f64; 2])], i: usize| {
        v.iter().find(|(id, _)| *id == i.to_string()).map(|p| p.1)
    };
    let d = |p: [f64; 2], q: [f64; 2]| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
    let eyes = d(at(b, 36).unwrap(), at(b, 45).unwrap());
    let n = ids.len() as f64;
    let sum: f64 = ids.map(|i| d(at(a, i).unwrap(), at(b, i).unwrap())).sum();
    (sum / n, eyes)
}

/// iBUG id and photo position.
type Landmarks = Vec<(String, [f64; 2])>;

/// A face of the model at a known pose: its projected 68 and the landmarker's through the
/// model's measured mapping agree (68 within 5 %, the inner 51 within 4.5 % of the eye
/// distance; measured at most 4.2 and 3.8).
#[test]
fn a_rendered_model_face_is_detected_where_its_landmarks_are() {
    let Some(k) = kit() else { return };
    let nets = Nets::load(Path::new(NETS)).unwrap();
    let o = facemorph::fit::dense_mapping::Options {
        renderings: 60,
        ..Default::default()
    };
    let (mapping, report) =
        facemorph::fit::dense_mapping::measure(&k.model, "facekit", &nets, &o).unwrap();
    eprintln!(
        "mapping: {} of 60 renderings detected, spread {:.2} mm",
        report.detected, report.median_spread_mm
    );
    assert!(report.detected >= 50, "{report:?}");
    let m = &k.model;
    let painted = facemorph::fit::dense_mapping::painted(m);
    for (yaw, seed) in [(0.0f64, 3.0f64), (25.0, 3.0), (-25.0, 3.0), (-20.0, 0.5)] {
        let mut scene = Scene::new(384, 384);
        scene.pose.yaw = yaw.to_radians();
        scene.pose.pitch = 0.05;
        let f = scene.camera.focal_px();
        scene.pose.translation = [4.0, -3.0, -f * 220.0 / 192.0];
        // Light from above and the side: under flat light the nose has no shading, and the
        // net cannot see how far it stands out (turned 25°, its nose then lands 8 px off).
        let mut light = facemorph::render::sh_light::ShLight::ambient(0.8);
        light.coefficients[2] = [0.25; 3];
        light.coefficients[3] = [0.3; 3];
        scene.light = light;
        let shape: Vec<f64> = (0..m.shape_rank)
            .map(|i| 0.6 * ((i as f64 + seed).sin()))
            .collect();
        let a = m.position_coefficients(&shape, &[]);
        let back = RgbImage::from_pixel(384, 384, image::Rgb([120, 130, 150]));
        let mut cpu = CpuRenderer::new(
            painted.clone(),
            Arc::new(Target::new(&back)),
            PixelModel::default(),
        );
        let photo = cpu.buffers(&scene, &a, &[]).over(&back, 1.0);
        let faces = nets.faces(&photo).unwrap();
        assert_eq!(faces.len(), 1, "yaw {yaw}");
        let detected = mapping.ibug(&faces[0].points);
        let x = m.full.positions.instance(&a);
        let truth: Vec<(String, [f64; 2])> = m
            .momo
            .landmarks
            .iter()
            .zip(&m.model_landmark_vertices)
            .map(|(l, &v)| {
                let p = [0, 1, 2].map(|c| x[3 * v as usize + c] as f64);
                (
                    l.id.clone(),
                    scene.camera.project(scene.pose.apply(p)).unwrap().0,
                )
            })
            .collect();
        let (all, eyes) = error(&detected, &truth, 0..68);
        let (inner, _) = error(&detected, &truth, 17..68);
        eprintln!(
            "yaw {yaw}°: 68 {:.2} %, inner 51 {:.2} %",
            100.0 * all / eyes,
            100.0 * inner / eyes
        );
        assert!(
            all / eyes < 0.05 && inner / eyes < 0.045,
            "yaw {yaw}: {all} / {inner} px of {eyes}"
        );
    }
}

/// The real photos with given points, fitted with the default chains (shorter image chain):
/// fitted landmarks within 5 % of the outer-eye distance of the given ones.
#[test]
fn fits_of_real_photos_keep_their_landmarks_within_five_percent() {
    let Some(k) = kit() else { return };
    let mut photos: Vec<(String, RgbImage, Landmarks)> = vec![];
    let astro = common::shared_file("images/astronaut.png").unwrap();
    photos.push((
        "astronaut".into(),
        facemorph::fit::batch::read_photo(&astro).unwrap(),
        facemorph::landmarks::read_2d(&common::shared_file("images/astronaut_dlib68.pts").unwrap())
            .unwrap(),
    ));
    let james = facemorph::datasets::james::load(&common::shared_file("menpo3d").unwrap()).unwrap();
    for p in james.photos {
        photos.push((p.name, p.image, p.landmarks));
    }
    let o = facemorph::fit::run::Options {
        image_steps: 2000,
        ..Default::default()
    };
    for (name, photo, given) in photos {
        let fit = facemorph::fit::run::fit(
            &k.model,
            &photo,
            Path::new(&name),
            &given,
            Path::new(&name),
            &o,
            &facemorph::fit::chain::Quiet,
        )
        .unwrap();
        let fitted: Vec<(String, [f64; 2])> = fit
            .landmarks
            .iter()
            .zip(&fit.fitted)
            .map(|((id, _, _), p)| (id.clone(), *p))
            .collect();
        let (e, eyes) = error(&fitted, &given, 0..68);
        eprintln!(
            "{name}: fitted landmarks {:.2} % of the outer-eye distance",
            100.0 * e / eyes
        );
        assert!(e / eyes <= 0.05, "{name}: {e} px of {eyes}");
    }
}
