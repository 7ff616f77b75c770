//! MediaPipe's face detector and face landmarker run by `facemorph::tflite` against Google's own
//! TFLite runtime: `tests/tflite_oracle.py` runs the same input tensors through `tflite_runtime`
//! (a required dependency of this test, installed by scripts/install-deps into target/pyvenv),
//! both with TFLite's builtin kernels and with its default XNNPACK delegate, and every output
//! must agree. The models come from scripts/fetch-landmarker (scripts/test runs it).
//!
//! Inputs: a smooth synthetic image and seeded uniform noise over the model's input range, and
//! the astronaut photograph from ../shared/data when it exists (a real face, so the detector's
//! scores and the landmarks are the meaningful ones).
//!
//! Tolerance: |ours − theirs| ≤ 1e-3 absolute, for every element of every output, against both
//! kernel sets. Absolute, though the regressors and landmarks are pixel coordinates reaching
//! ~100–200 (there it is ~1e-5 relative), because it holds with room to spare: float32 sums of the
//! same products in another order differ by at most ~1.5e-4 here (measured: 1.4e-4 on the
//! landmarks, 6e-5 on the regressors, 1e-4 on the detector's logits, 7e-6 on the face logit), so
//! a real semantic slip (a padding off by one, a wrong alpha) shows up orders of magnitude above
//! it. Each comparison also prints the error relative to the output's largest magnitude.

mod common;

use facemorph::tflite::{Model, Tensor};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/tflite_oracle.py");
const MODELS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/mediapipe");

fn model_path(name: &str) -> PathBuf {
    let p = Path::new(MODELS).join(name);
    assert!(
        p.is_file(),
        "{} is missing: run scripts/fetch-landmarker (scripts/test does)",
        p.display()
    );
    p
}

/// A smooth image over `[lo, hi]`: low-frequency waves, different per channel.
fn smooth(shape: &[usize], lo: f32, hi: f32) -> Tensor {
    let (h, w, c) = (shape[1], shape[2], shape[3]);
    let mut data = Vec::with_capacity(h * w * c);
    for y in 0..h {
        for x in 0..w {
            for ch in 0..c {
                let (u, v, k) = (x as f32 / w as f32, y as f32 / h as f32, ch as f32);
                let s = (6.0 * u + 1.3 * k).sin() * (4.0 * v - 0.7 * k).cos() * 0.8
                    + 0.2 * (9.0 * (u + v)).sin();
                data.push(lo + (hi - lo) * (0.5 + 0.5 * s.clamp(-1.0, 1.0)));
            }
        }
    }
    Tensor::new(shape.to_vec(), data).unwrap()
}

/// Uniform noise over `[lo, hi]` from a fixed xorshift seed.
fn noise(shape: &[usize], lo: f32, hi: f32, seed: u64) -> Tensor {
    let mut s = seed;
    let n: usize = shape.iter().product();
    let data = (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            lo + (hi - lo) * ((s >> 40) as f32 / (1u64 << 24) as f32)
        })
        .collect();
    Tensor::new(shape.to_vec(), data).unwrap()
}

/// The astronaut photo scaled to the input size, RGB over `[lo, hi]`, if ../shared/data has it.
fn photo(shape: &[usize], lo: f32, hi: f32) -> Option<Tensor> {
    let p = common::shared_file("images/astronaut.png")?;
    let img = image::open(&p).unwrap().to_rgb8();
    let (h, w) = (shape[1] as u32, shape[2] as u32);
    let small = image::imageops::resize(&img, w, h, image::imageops::FilterType::Triangle);
    let data = small
        .pixels()
        .flat_map(|px| px.0)
        .map(|v| lo + (hi - lo) * v as f32 / 255.0)
        .collect();
    Some(Tensor::new(shape.to_vec(), data).unwrap())
}

/// Google's runtime on `input`: (runtime version, outputs named, in its order).
fn oracle(model: &Path, kernels: &str, input: &Tensor) -> (String, Vec<(String, Tensor)>) {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("input.f32");
    let bytes: Vec<u8> = input.data.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(&raw, bytes).unwrap();
    let spec = json!({
        "model": model,
        "kernels": kernels,
        "out_dir": dir.path(),
        "inputs": [{"file": raw, "shape": input.shape}],
    });
    let spec_path = dir.path().join("spec.json");
    std::fs::write(&spec_path, spec.to_string()).unwrap();
    let o = Command::new(common::venv_python("tflite_runtime.interpreter, numpy"))
        .arg(SCRIPT)
        .arg(&spec_path)
        .output()
        .expect("run tests/tflite_oracle.py");
    assert!(
        o.status.success(),
        "tflite_oracle.py failed:\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    let line = stdout.lines().last().expect("a JSON line");
    let v: Value = serde_json::from_str(line).unwrap();
    let outs = v["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .map(|(k, d)| {
            let shape: Vec<usize> = d["shape"]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| s.as_u64().unwrap() as usize)
                .collect();
            let b = std::fs::read(dir.path().join(format!("{k}.f32"))).unwrap();
            let data = b
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            (
                d["name"].as_str().unwrap().to_string(),
                Tensor::new(shape, data).unwrap(),
            )
        })
        .collect();
    (v["runtime"].as_str().unwrap_or("?").to_string(), outs)
}

/// Runs one model on every input against both kernel sets; returns the largest difference.
fn check_model(file: &str, range: (f32, f32), want_outputs: &[(&str, &[usize])]) -> f32 {
    let path = model_path(file);
    let m = Model::read(&path).unwrap();
    let shape = m.inputs()[0].shape.clone();
    let got: Vec<(&str, &[usize])> = m
        .outputs()
        .iter()
        .map(|p| (p.name.as_str(), p.shape.as_slice()))
        .collect();
    assert_eq!(got, want_outputs, "{file}: outputs");
    let (lo, hi) = range;
    let mut cases = vec![
        ("smooth", smooth(&shape, lo, hi)),
        ("noise", noise(&shape, lo, hi, 0x5DEE_CE66_D1CE_4E5B)),
    ];
    if let Some(p) = photo(&shape, lo, hi) {
        cases.push(("photo", p));
    }
    let mut worst = 0.0f32;
    for (case, input) in &cases {
        let ours = m.run(std::slice::from_ref(input)).unwrap();
        // The best of a few runs: the machine may be busy (a release build is the figure that
        // counts; this test prints what its own build gives).
        let ms = (0..5)
            .map(|_| {
                let t = Instant::now();
                m.run(std::slice::from_ref(input)).unwrap();
                t.elapsed().as_secs_f64() * 1e3
            })
            .fold(f64::INFINITY, f64::min);
        println!("{file} {case}: ours {ms:.1} ms (best of 5)");
        for kernels in ["builtin", "xnnpack"] {
            let (version, theirs) = oracle(&path, kernels, input);
            assert_eq!(theirs.len(), ours.len(), "{file}: output count");
            for ((name, t), (port, o)) in theirs.iter().zip(m.outputs().iter().zip(&ours)) {
                assert_eq!(
                    (name, &t.shape),
                    (&port.name, &o.shape),
                    "{file}: output order"
                );
                let scale = t.data.iter().fold(0.0f32, |a, v| a.max(v.abs()));
                let diff = t
                    .data
                    .iter()
                    .zip(&o.data)
                    .fold(0.0f32, |a, (x, y)| a.max((x - y).abs()));
                assert!(
                    o.data.iter().all(|v| v.is_finite()),
                    "{file} {case}: non-finite"
                );
                println!(
                    "  {name:>15} vs tflite {version} {kernels:>7}: max |diff| {diff:.3e}, \
                     max |ref| {scale:.3e}, relative {:.3e}",
                    diff / scale.max(f32::MIN_POSITIVE)
                );
                assert!(
                    diff <= 1e-3,
                    "{file} {case} {name} ({kernels}): max |diff| {diff} (max |ref| {scale})"
                );
                worst = worst.max(diff);
            }
        }
    }
    worst
}

#[test]
fn face_detector_matches_tflite() {
    let w = check_model(
        "face_detection_short_range.tflite",
        (-1.0, 1.0),
        &[
            ("regressors", &[1, 896, 16]),
            ("classificators", &[1, 896, 1]),
        ],
    );
    println!("face detector: largest |diff| {w:.3e}");
}

#[test]
fn face_landmarker_matches_tflite() {
    let w = check_model(
        "face_landmark.tflite",
        (0.0, 1.0),
        &[
            ("conv2d_21", &[1, 1, 1, 1404]),
            ("conv2d_31", &[1, 1, 1, 1]),
        ],
    );
    println!("face landmarker: largest |diff| {w:.3e}");
}

#[test]
fn both_models_list_their_ops() {
    for (file, expected) in [
        (
            "face_detection_short_range.tflite",
            &[
                "ADD",
                "CONCATENATION",
                "CONV_2D",
                "DEPTHWISE_CONV_2D",
                "DEQUANTIZE",
                "MAX_POOL_2D",
                "PAD",
                "RELU",
                "RESHAPE",
            ][..],
        ),
        (
            "face_landmark.tflite",
            &[
                "ADD",
                "CONV_2D",
                "DEPTHWISE_CONV_2D",
                "DEQUANTIZE",
                "MAX_POOL_2D",
                "PAD",
                "PRELU",
            ][..],
        ),
    ] {
        let m = Model::read(&model_path(file)).unwrap();
        let mut ops: Vec<&str> = m.ops().iter().map(String::as_str).collect();
        ops.sort();
        ops.dedup();
        assert_eq!(ops, expected, "{file}");
    }
}

#[test]
fn a_truncated_model_is_a_one_line_error() {
    let path = model_path("face_landmark.tflite");
    let bytes = std::fs::read(&path).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // (Not the last bytes: MediaPipe appends a zip of metadata after the FlatBuffer.)
    for cut in [7, 100, bytes.len() / 4, bytes.len() / 2] {
        let p = dir.path().join("cut.tflite");
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let e = Model::read(&p).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}: ", p.display())) && !e.contains('\n'),
            "{e}"
        );
    }
}

#[test]
fn corrupt_real_models_are_errors_or_still_run() {
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    for file in ["face_detection_short_range.tflite", "face_landmark.tflite"] {
        let good = std::fs::read(model_path(file)).unwrap();
        let path = Path::new(file);
        let mut ran = 0;
        for round in 0..300 {
            let mut buf = good.clone();
            // Half the rounds hit the first 16 KiB, where the tables and vectors are.
            let span = if round % 2 == 0 { 16 << 10 } else { buf.len() };
            for _ in 0..1 + next() % 4 {
                let i = (next() as usize) % span;
                buf[i] = next() as u8;
            }
            match Model::from_bytes(&buf, path) {
                Err(e) => {
                    let e = e.to_string();
                    assert!(
                        e.starts_with(&format!("{file}: ")) && !e.contains('\n'),
                        "{e}"
                    );
                }
                // Still well-formed (a changed weight or name): it must run, a few of them.
                Ok(m) if ran < 8 => {
                    let inputs: Vec<Tensor> = m
                        .inputs()
                        .iter()
                        .map(|p| Tensor::zeros(p.shape.clone()))
                        .collect();
                    if inputs.iter().all(|t| t.data.len() <= 1 << 20) {
                        let _ = m.run(&inputs);
                        ran += 1;
                    }
                }
                Ok(_) => {}
            }
        }
    }
}
