//! `facemorph fit` on photos without landmark files: the built-in landmarker finds them, the fit
//! says so in `fit.json`, a faceless photo is one line naming it (skipped in a batch), and the
//! model's mapping is taken from the flag or from beside the model, never from another model.
//! Real faces come from ../shared/data (the parts that need one skip without it); the networks
//! from scripts/fetch-landmarker.

mod common;

use common::cli::{facemorph, refused, s, text};
use facemorph::landmarker::mapping::{Combination, Mapping, Point};
use std::path::{Path, PathBuf};
use std::process::Output;

const NETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/mediapipe");

/// The dome model's twenty landmarks as MediaPipe points at the same places of a face (nose,
/// eyes, mouth, brows, cheeks, jaw, chin): the model is no face, but the fit runs as on one.
const DOME_POINTS: [usize; 20] = [
    1, 168, 33, 133, 362, 263, 61, 291, 0, 17, 70, 300, 234, 454, 172, 397, 148, 377, 152, 98,
];

/// The dome's mapping: its landmark k is MediaPipe point DOME_POINTS[k], which lands on the
/// landmark's vertex `vertices[k]` (with a spread of 2 mm).
fn mapping(model_sha256: Option<String>, vertices: &[u32]) -> Mapping {
    let mut points = vec![None; 468];
    for (&p, &v) in DOME_POINTS.iter().zip(vertices) {
        points[p] = Some(Point {
            vertex: v,
            spread_mm: 2.0,
            hits: 1,
        });
    }
    Mapping {
        model: "dome.h5".into(),
        model_sha256,
        renderings: 0,
        points,
        // iBUG ids past the dome's twenty have no model landmark, and the fit leaves them out.
        ibug: (0..68)
            .map(|k| Combination {
                id: k.to_string(),
                terms: vec![(DOME_POINTS.get(k).copied().unwrap_or(5 * k), 1.0)],
            })
            .collect(),
    }
}

struct Setup {
    dir: tempfile::TempDir,
    model: PathBuf,
    photos: PathBuf,
    vertices: Vec<u32>,
}

/// The dome model with its mapping beside it, and a folder with the astronaut and a photo of no
/// face; None without ../shared.
fn setup() -> Option<Setup> {
    let astronaut = common::shared_file("images/astronaut.png")?;
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("dome.h5");
    let momo = common::dome_momo(40, 4, 2, 3);
    facemorph::model::file::write_momo(&model, &momo).unwrap();
    let vertices: Vec<u32> = momo
        .landmarks
        .iter()
        .map(|l| {
            momo.reference
                .positions
                .iter()
                .position(|p| *p == l.point)
                .unwrap() as u32
        })
        .collect();
    mapping(None, &vertices)
        .write(&dir.path().join("dome.landmark-mapping.json"))
        .unwrap();
    let photos = dir.path().join("photos");
    std::fs::create_dir(&photos).unwrap();
    std::fs::copy(astronaut, photos.join("astro.png")).unwrap();
    image::RgbImage::from_fn(200, 160, |x, y| {
        image::Rgb([(x % 200) as u8, (y % 160) as u8, 90])
    })
    .save(photos.join("wall.png"))
    .unwrap();
    Some(Setup {
        dir,
        model,
        photos,
        vertices,
    })
}

/// `fit` of `image` into `out` with short chains and `extra` (which names the networks).
fn fit_args(st: &Setup, image: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = vec![
        "fit".into(),
        "--model".into(),
        s(&st.model),
        "--image".into(),
        s(image),
        "-o".into(),
        s(out),
    ];
    let rest = [
        "--landmark-steps",
        "300",
        "--image-steps",
        "40",
        "--size",
        "160",
        "--face-px",
        "100",
    ];
    a.extend(rest.iter().chain(extra).map(|v| v.to_string()));
    a
}

fn fit(st: &Setup, image: &Path, out: &Path, extra: &[&str]) -> Output {
    let extra: Vec<&str> = ["--nets", NETS].iter().chain(extra).copied().collect();
    facemorph()
        .args(fit_args(st, image, out, &extra))
        .output()
        .expect("run facemorph")
}

fn details(dir: &Path) -> serde_json::Value {
    let r = facemorph::fit::result::read(dir).unwrap().result;
    serde_json::to_value(r.details.expect("facemorph's details")).unwrap()
}

/// A folder with a face and a faceless photo: the face is fitted from the landmarker's points
/// (the same the `landmarks` command writes as .pts through the same mapping), `fit.json` names
/// the detector, its score and the mapping; the faceless photo is named and skipped, and the
/// batch says so in its exit status. `--all-faces` fits each face into STEM-k.
#[test]
fn photos_without_landmarks_are_fitted_from_detected_ones() {
    let Some(st) = setup() else { return };
    let out = st.dir.path().join("fits");
    let o = fit(&st, &st.photos, &out, &[]);
    let all = text(&o.stdout) + &text(&o.stderr);
    assert!(
        !o.status.success(),
        "the faceless photo fails the batch: {all}"
    );
    assert!(
        all.contains("wall.png") && all.contains("no face found"),
        "{all}"
    );
    assert!(!out.join("wall").exists());
    let d = details(&out.join("astro"));
    let from = &d["landmarks_from"];
    assert_eq!(from["kind"], "detector", "{from}");
    assert_eq!(
        (from["face"].as_u64(), from["faces"].as_u64()),
        (Some(1), Some(1))
    );
    assert!(from["score"].as_f64().unwrap() > 0.8, "{from}");
    assert!(from["presence"].as_f64().unwrap() > 0.9, "{from}");
    assert!(from["mapping"]
        .as_str()
        .unwrap()
        .ends_with("dome.landmark-mapping.json"));
    assert_eq!(from["detector_sha256"].as_str().unwrap().len(), 64);

    // The targets are the landmarker's points through the mapping (the 68, of which the dome
    // has twenty) and the points themselves that the mapping puts on a vertex.
    let map = st.dir.path().join("dome.landmark-mapping.json");
    let lms = st.dir.path().join("lms");
    let l = facemorph()
        .args([
            "landmarks",
            &s(&st.photos.join("astro.png")),
            "-o",
            &s(&lms),
        ])
        .args(["--mapping", &s(&map), "--nets", NETS])
        .output()
        .unwrap();
    assert!(l.status.success(), "{}", text(&l.stderr));
    let pts = facemorph::landmarks::read_2d(&lms.join("astro.pts")).unwrap();
    let record: facemorph::landmarker::batch::Record =
        serde_json::from_slice(&std::fs::read(lms.join("astro.json")).unwrap()).unwrap();
    let r = facemorph::fit::result::read(&out.join("astro"))
        .unwrap()
        .result;
    assert_eq!(
        r.landmarks.len(),
        40,
        "twenty of the 68 and twenty dense points"
    );
    for (f, (id, p)) in r.landmarks[..20].iter().zip(&pts) {
        assert_eq!(&f.id, id);
        for a in 0..2 {
            assert!(
                (f.target[a] - p[a]).abs() < 1e-6,
                "{id}: {:?} vs {p:?}",
                f.target
            );
        }
    }
    let mut dense: Vec<usize> = DOME_POINTS.to_vec();
    dense.sort();
    for (f, &i) in r.landmarks[20..].iter().zip(&dense) {
        assert_eq!(f.id, format!("mp:{i}"));
        let p = record.points[i];
        assert_eq!(f.target, [p[0] as f64, p[1] as f64]);
    }

    // The landmarker's STEM.json beside a photo is not a landmark file: the photo is detected
    // again, so its fit is the same and --resume keeps it.
    std::fs::copy(lms.join("astro.json"), st.photos.join("astro.json")).unwrap();
    let o = fit(&st, &st.photos, &out, &["--resume"]);
    assert!(
        text(&o.stdout).contains("astro: kept"),
        "{}",
        text(&o.stderr)
    );

    // One photo, every face: a folder of fit folders.
    let each = st.dir.path().join("each");
    let o = fit(&st, &st.photos.join("astro.png"), &each, &["--all-faces"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(details(&each.join("astro-1"))["landmarks_from"]["face"], 1);

    // --resume keeps the fit: same photo, networks, mapping and settings.
    let o = fit(
        &st,
        &st.photos.join("astro.png"),
        &each,
        &["--all-faces", "--resume"],
    );
    assert!(text(&o.stdout).contains("kept"), "{}", text(&o.stdout));
}

/// No face in a lone photo: one line naming it, nothing written. Missing networks, and a mapping
/// measured on another model, are refused before any work, naming the file.
#[test]
fn no_face_missing_networks_and_another_models_mapping_are_refused() {
    let Some(st) = setup() else { return };
    let out = st.dir.path().join("fit");
    let args = |image: &Path, extra: &[&str]| fit_args(&st, image, &out, extra);
    let run = |a: &[String], needles: &[&str]| {
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        refused(&a, None, needles, &[&out]);
    };
    let wall = st.photos.join("wall.png");
    run(
        &args(&wall, &["--nets", NETS]),
        &["wall.png", "no face found"],
    );
    let none = st.dir.path().join("no-nets");
    run(
        &args(&wall, &["--nets", &s(&none)]),
        &[
            "face_detection_short_range.tflite",
            "scripts/fetch-landmarker",
        ],
    );
    let other = st.dir.path().join("other.json");
    mapping(Some("0".repeat(64)), &st.vertices)
        .write(&other)
        .unwrap();
    run(
        &args(
            &st.photos.join("astro.png"),
            &["--nets", NETS, "--landmark-mapping", &s(&other)],
        ),
        &["other.json", "another model file"],
    );
}
