//! The multi-layer EXR against an independent reader: `tests/exr_layers.py` opens the file with
//! OpenEXR's own Python bindings (a required dependency of this test, installed by
//! scripts/install-deps into target/pyvenv) and checks the channel names, pixel types, size and
//! pixel values that `Buffers::write_exr` was given.

mod common;

use facemorph::render::engine::CpuRenderer;
use facemorph::render::layers::{Buffers, NO_TRIANGLE};
use facemorph::render::likelihood::{PixelModel, Target};
use facemorph::render::scene::Scene;
use facemorph::render::sh_light::ShLight;
use image::{Rgb, RgbImage};
use serde_json::{json, Map, Value};
use std::path::Path;
use std::process::{Command, Output};
use std::sync::Arc;

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/exr_layers.py");

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn check(exr: &Path, expected: &Value) -> Output {
    let json = exr.with_extension("expected.json");
    std::fs::write(&json, serde_json::to_string_pretty(expected).unwrap()).unwrap();
    Command::new(common::venv_python("OpenEXR, numpy"))
        .arg(SCRIPT)
        .arg(exr)
        .arg(&json)
        .output()
        .expect("run tests/exr_layers.py")
}

/// A turned face that leaves background at the sides, over a structured backdrop.
fn buffers() -> Buffers {
    let m = Arc::new(common::dome_morphable(40, 2, 2));
    let (w, h) = (40, 50);
    let mut s = Scene::new(w, h);
    s.pose.yaw = 0.3;
    s.pose.pitch = 0.1;
    s.pose.translation = [3.0, -5.0, -900.0];
    s.camera.focal_length = 7.2 * 900.0 / 230.0 * h as f64 / w as f64;
    let mut light = ShLight::ambient(0.8);
    light.coefficients[3] = [0.4, 0.35, 0.3];
    s.light = light;
    let back = RgbImage::from_fn(w, h, |x, y| Rgb([(x * 5) as u8, (y * 4) as u8, 90]));
    let mut cpu = CpuRenderer::new(m, Arc::new(Target::new(&back)), PixelModel::default());
    cpu.buffers(&s, &[0.5, -0.5], &[0.2])
}

const FLOAT_CHANNELS: [&str; 17] = [
    "R",
    "G",
    "B",
    "A",
    "depth.Z",
    "normal.X",
    "normal.Y",
    "normal.Z",
    "albedo.R",
    "albedo.G",
    "albedo.B",
    "shading.R",
    "shading.G",
    "shading.B",
    "barycentric.X",
    "barycentric.Y",
    "barycentric.Z",
];

/// The values every layer must hold at pixel `i`.
fn values(b: &Buffers, i: usize) -> Map<String, Value> {
    let mut v = Map::new();
    let f = |x: f32| json!(x as f64);
    match b.pixels[i] {
        Some(s) => {
            let floats = [
                s.color[0],
                s.color[1],
                s.color[2],
                1.0,
                s.depth,
                s.normal[0],
                s.normal[1],
                s.normal[2],
                s.albedo[0],
                s.albedo[1],
                s.albedo[2],
                s.shading[0],
                s.shading[1],
                s.shading[2],
                s.bary[0],
                s.bary[1],
                s.bary[2],
            ];
            for (name, x) in FLOAT_CHANNELS.iter().zip(floats) {
                v.insert(name.to_string(), f(x));
            }
            v.insert("triangle.id".into(), json!(s.triangle));
        }
        None => {
            for name in FLOAT_CHANNELS {
                v.insert(name.to_string(), json!(0.0));
            }
            v.insert("depth.Z".into(), json!("inf"));
            v.insert("triangle.id".into(), json!(NO_TRIANGLE));
        }
    }
    v
}

/// Channel types, size and a spread of face and background pixels.
fn expected(b: &Buffers) -> Value {
    let mut channels = Map::new();
    for name in FLOAT_CHANNELS {
        channels.insert(name.into(), json!("FLOAT"));
    }
    channels.insert("triangle.id".into(), json!("UINT"));
    let face: Vec<usize> = (0..b.pixels.len())
        .filter(|&i| b.pixels[i].is_some())
        .collect();
    let background: Vec<usize> = (0..b.pixels.len())
        .filter(|&i| b.pixels[i].is_none())
        .collect();
    assert!(face.len() > 500, "the face covers {} pixels", face.len());
    assert!(!background.is_empty(), "no background pixel to check");
    let pick = |v: &[usize], n: usize| -> Vec<usize> {
        (0..n)
            .map(|k| v[k * (v.len() - 1) / (n - 1).max(1)])
            .collect()
    };
    let pixels: Vec<Value> = pick(&face, 9)
        .into_iter()
        .chain(pick(&background, 3))
        .map(|i| {
            json!({
                "x": i % b.width as usize,
                "y": i / b.width as usize,
                "values": values(b, i),
            })
        })
        .collect();
    json!({
        "width": b.width,
        "height": b.height,
        "channels": channels,
        "pixels": pixels,
    })
}

#[test]
fn exr_layers_open_with_openexr_and_hold_the_written_values() {
    let b = buffers();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("layers.exr");
    b.write_exr(&path).unwrap();
    let o = check(&path, &expected(&b));
    assert!(o.status.success(), "tests/exr_layers.py:\n{}", text(&o));
    eprintln!("{}", text(&o));
}

/// The checker has teeth: a wrong type, value or channel list is reported by name.
#[test]
fn exr_checker_reports_what_differs() {
    let b = buffers();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("layers.exr");
    b.write_exr(&path).unwrap();
    let mut want = expected(&b);
    want["channels"]["triangle.id"] = json!("FLOAT");
    want["channels"]["alpha.A"] = json!("FLOAT");
    let o = check(&path, &want);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(
        out.contains("channel triangle.id is UINT, want FLOAT"),
        "{out}"
    );
    assert!(out.contains("channel alpha.A missing"), "{out}");
    // Values are compared once the channels agree.
    let mut want = expected(&b);
    want["pixels"][0]["values"]["R"] = json!(2.0);
    let o = check(&path, &want);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(out.contains(" R = ") && out.contains("want 2.0"), "{out}");
}
