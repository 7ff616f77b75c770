//! Issue 23, items 3–7: sizes, counts and every flag's range are checked before any work. A value
//! out of range is a malformed command line (exit 2, one line naming the flag) at parse time; an
//! input that is nonsense (degenerate landmarks, a mesh given as a manifest, a vertex at 1e39, a
//! kernel σ of 1e-300) is refused naming the file; nothing panics, nothing exits 0, nothing is
//! written. Small synthetic inputs only: no ../shared needed.

mod common;

use common::cli::*;

use facemorph::landmarks::{self, Landmark};
use facemorph::mesh::TriangleMesh;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A value clap refuses: exit 2, the line names the flag and the value.
#[track_caller]
fn bad_value(base: &[&str], flag: &str, value: &str, outputs: &[&Path]) {
    let mut args = base.to_vec();
    args.extend([flag, value]);
    refused(&args, Some(2), &[flag], outputs);
}

/// `ref.ply` (8×8 curved grid, 170 mm), `ref.json` (six landmarks on vertices), `prior.h5`.
struct Fixture {
    dir: tempfile::TempDir,
    mesh: TriangleMesh,
}

impl Fixture {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mesh = grid_prior(d);
        Fixture { dir, mesh }
    }

    fn d(&self) -> &Path {
        self.dir.path()
    }

    fn p(&self, f: &str) -> String {
        s(&self.d().join(f))
    }

    /// `DIR/t.ply` (the reference moved a little) with landmarks at `points` (in GRID_LANDMARKS order).
    fn target(&self, dir: &str, points: &[[f64; 3]]) -> PathBuf {
        let d = self.d().join(dir);
        std::fs::create_dir_all(&d).unwrap();
        let m = self
            .mesh
            .transformed(|q| [q[0] + 1.0, q[1] - 0.5, q[2] + 0.3]);
        m.write(&d.join("t.ply")).unwrap();
        let l = d.join("t.json");
        landmarks::write(&l, &landmarks_at(points)).unwrap();
        l
    }

    /// `register` of `targets` into `out`, with `extra` flags (defaults: a short schedule).
    fn register_args(&self, targets: &str, out: &str) -> Vec<String> {
        let mut a = self.register_flags(targets, out);
        a.extend(["--iterations", "2", "--hole-distance", "0"].map(String::from));
        a
    }

    /// `register` of `targets` into `out` with only the required flags.
    fn register_flags(&self, targets: &str, out: &str) -> Vec<String> {
        [
            "register",
            "--prior",
            &self.p("prior.h5"),
            "--reference-landmarks",
            &self.p("ref.json"),
            "--targets",
            targets,
            "-o",
            out,
            "--no-pictures",
        ]
        .map(String::from)
        .to_vec()
    }
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// A small model, a photo and landmarks spread over a face-sized box in it.
fn fit_inputs(d: &Path) -> (String, String, String) {
    let model = d.join("dome.h5");
    facemorph::model::file::write_momo(&model, &common::dome_momo(20, 2, 0, 2)).unwrap();
    let photo = d.join("face.png");
    image::RgbImage::from_pixel(200, 200, image::Rgb([120, 100, 90]))
        .save(&photo)
        .unwrap();
    let mut t = String::new();
    for i in 0..10 {
        let a = i as f64 * 0.6;
        t += &format!(
            "{i} 1 {} {}\n",
            100.0 + 40.0 * a.cos(),
            100.0 + 50.0 * a.sin()
        );
    }
    let lms = put(d, "face.tlms", t);
    (s(&model), s(&photo), s(&lms))
}

#[test]
fn fit_flags_are_checked_when_parsing() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    let (model, photo, lms) = fit_inputs(d);
    let out = d.join("fit");
    let o = s(&out);
    let base = [
        "fit",
        "--model",
        &model,
        "--image",
        &photo,
        "--landmarks",
        &lms,
        "-o",
        &o,
    ];
    for (flag, value) in [
        ("--size", "100000"),
        ("--size", "0"),
        ("--size", "1"),
        ("--size", "-5"),
        ("--face-px", "0"),
        ("--face-px", "1e9"),
        ("--face-px", "NaN"),
        ("--fitting-vertices", "1"),
        ("--image-weight", "NaN"),
        ("--image-weight", "inf"),
        ("--image-weight", "0"),
        ("--image-weight", "-1"),
        ("--occlusion", "NaN"),
        ("--occlusion", "1"),
        ("--landmark-steps", "99999999999"),
        ("--image-steps", "99999999999"),
        ("--refine-steps", "99999999"),
        ("--shard", "3/3"),
        ("--shard", "0/0"),
        ("--shard", "x"),
    ] {
        bad_value(&base, flag, value, &[&out]);
    }
    // Both small: --size is the culprit, not the landmark file.
    let mut a = base.to_vec();
    a.extend(["--size", "1", "--face-px", "1"]);
    refused(&a, Some(2), &["--size"], &[&out]);
    // The landmarks' box must fit in the image.
    let mut a = base.to_vec();
    a.extend(["--size", "256", "--face-px", "256"]);
    refused(&a, Some(2), &["--face-px", "--size"], &[&out]);
    // A shard of one photo is a command-line error, not a fit of that photo.
    let mut a = base.to_vec();
    a.extend(["--shard", "1/2"]);
    refused(&a, Some(2), &["--shard", &photo], &[&out]);
    // An output folder that is a file.
    let a_file = put(d, "a-file", "keep");
    let mut a = base.to_vec();
    a[8] = a_file.to_str().unwrap();
    refused(
        &a,
        Some(2),
        &[&s(&a_file), "exists and is a file, not a folder"],
        &[&a_file],
    );
    // All landmarks within 0.1 px: refused naming the landmark file.
    let mut t = String::new();
    for i in 0..10 {
        t += &format!("{i} 1 {} 100.0\n", 100.0 + 0.01 * i as f64);
    }
    let bunched = s(&put(d, "bunched.tlms", t));
    let mut a = base.to_vec();
    a[6] = &bunched;
    refused(&a, Some(1), &[&bunched, "span only"], &[&out]);

    // bench fit shares the settings, and counts its faces.
    let bench = ["bench", "fit", "--model", &model, "--background", &photo];
    bad_value(&bench, "--faces", "0", &[]);
    bad_value(&bench, "--faces", "-1", &[]);
    bad_value(&bench, "--size", "0", &[]);
    bad_value(&bench, "--image-weight", "NaN", &[]);
}

/// A fitting image whose per-pixel buffers exceed the device's storage binding limit is refused
/// naming --size and the limit, instead of panicking in wgpu's validation (needs a GPU device:
/// lavapipe, whose limit is 128 MiB, makes it --size 3000).
#[test]
fn a_fitting_image_over_the_gpu_binding_limit_is_refused() {
    if !common::gpu_available() {
        return;
    }
    let max = facemorph::gpu::context().unwrap().max_binding();
    let size = ((max / 16) as f64).sqrt().floor() as u64 + 1;
    if size > facemorph::fit::settings::MAX_SIZE as u64 {
        eprintln!("the device binds {max} bytes: no legal --size exceeds it; skipping");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    let (model, photo, lms) = fit_inputs(d);
    let out = d.join("fit");
    let size = size.to_string();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_facemorph"));
    refused_with(
        &mut cmd,
        &[
            "fit",
            "--model",
            &model,
            "--image",
            &photo,
            "--landmarks",
            &lms,
            "-o",
            &s(&out),
            "--backend",
            "gpu",
            "--size",
            &size,
        ],
        Some(2),
        &["--size", "storage binding limit"],
        &[&out],
    );
}

#[test]
fn register_refuses_degenerate_landmarks_manifests_that_are_meshes_and_bad_counts() {
    let f = Fixture::new();
    let d = f.d();
    let out = d.join("reg");
    let o = s(&out);
    // Five (six) collinear landmarks: an "ok" with scale 0.05 before.
    let line: Vec<[f64; 3]> = (0..6).map(|i| [10.0 * i as f64, 0.0, 50.0]).collect();
    let lin = f.target("lin", &line);
    let one: Vec<[f64; 3]> = vec![[5.0, 5.0, 5.0]; 6];
    let point = f.target("point", &one);
    for (dir, l, why) in [
        ("lin", &lin, "on a line"),
        ("point", &point, "at one point"),
    ] {
        let r = facemorph()
            .args(strs(&f.register_args(&f.p(dir), &o)))
            .output()
            .unwrap();
        let err = text(&r.stderr);
        assert!(
            !r.status.success() && r.status.code() != Some(101),
            "{dir}: {err}"
        );
        let reason = err
            .lines()
            .find(|x| x.contains("failed:"))
            .unwrap_or_else(|| panic!("{dir}: no reason in {err}"));
        assert!(
            reason.contains(&s(l)) && reason.contains(why) && reason.contains("degenerate"),
            "{reason}"
        );
        assert!(err.lines().last().unwrap().starts_with("error: "), "{err}");
        assert!(!out.join("t/registered.ply").exists());
        let _ = std::fs::remove_dir_all(&out);
    }
    // A mesh given as --targets was read as a manifest of 2867 junk targets.
    let scan = d.join("scan.obj");
    f.mesh.write(&scan).unwrap();
    let args = f.register_args(&s(&scan), &o);
    refused(&strs(&args), Some(1), &[&s(&scan), "is a mesh"], &[&out]);
    // So was anything whose lines are not manifest lines.
    let text_mesh = put(d, "scan.txt", "v 1 2 3\nv 4 5 6\nv 7 8 9\nf 1 2 3\n");
    let args = f.register_args(&s(&text_mesh), &o);
    refused(
        &strs(&args),
        Some(1),
        &[&s(&text_mesh), "not a manifest line"],
        &[&out],
    );
    let targets = f.p("lin");
    let base = f.register_flags(&targets, &o);
    let base = strs(&base);
    for (flag, value) in [
        ("--iterations", "0"),
        ("--iterations", "99999999"),
        ("--max-points", "1"),
        ("--max-points", "0"),
        ("--hole-distance", "inf"),
        ("--hole-distance", "NaN"),
        ("--shard", "3/3"),
    ] {
        bad_value(&base, flag, value, &[&out]);
    }
}

#[test]
fn prior_configs_meshes_and_bench_inputs_are_checked() {
    let f = Fixture::new();
    let d = f.d();
    let out = d.join("out.h5");
    let o = s(&out);
    let (refp, gauss, ref_json) = (
        f.p("ref.ply"),
        config("gaussian-prior.toml"),
        f.p("ref.json"),
    );
    let prior = |reference: &str, cfg: &str| {
        vec![
            "prior".to_string(),
            "--reference".into(),
            reference.into(),
            "--config".into(),
            cfg.into(),
            "-o".into(),
            o.clone(),
        ]
    };
    // What runs builds a small prior.
    let prior_run = |reference: &str, cfg: &str| {
        let mut a = prior(reference, cfg);
        a.extend(["--rank".to_string(), "4".into()]);
        a
    };
    let base = prior(&refp, &gauss);
    for (flag, value) in [
        ("--rank", "0"),
        ("--rank", "99999999999"),
        ("--variance", "NaN"),
        ("--variance", "0"),
        ("--variance", "2"),
        ("--inducing", "0"),
    ] {
        bad_value(&strs(&base), flag, value, &[&out]);
    }
    // Kernel parameters out of any face's range, named with the config file.
    let term = "[[term]]\nkind = \"gaussian\"\nsigma = 30.0\nscale = 10.0\n";
    for (name, body, why) in [
        (
            "tiny.toml",
            "[[term]]\nkind = \"gaussian\"\nsigma = 1e-300\nscale = 1\n".to_string(),
            "sigma",
        ),
        (
            "huge-scale.toml",
            "[[term]]\nkind = \"gaussian\"\nsigma = 10\nscale = 1e300\n".to_string(),
            "scale",
        ),
        (
            "level.toml",
            "[[term]]\nkind = \"bspline\"\nlevel = 400\nscale = 1\n".to_string(),
            "level",
        ),
        (
            "mirror.toml",
            format!("[symmetry]\nweight = 0.5\noffset = 1e9\n{term}"),
            "offset",
        ),
    ] {
        let c = s(&put(d, name, body));
        refused(&strs(&prior_run(&refp, &c)), Some(1), &[&c, why], &[&out]);
    }
    // A vertex at 1e39 is the mesh's fault, not the output's.
    let far = put(
        d,
        "far.obj",
        "v 0 0 0\nv 100 0 0\nv 0 100 0\nv 1e39 0 0\nf 1 2 3\nf 2 3 4\n",
    );
    refused(
        &strs(&prior_run(&s(&far), &gauss)),
        Some(1),
        &[&s(&far), "1e7"],
        &[&out],
    );
    refused(&["info", &s(&far)], Some(1), &[&s(&far)], &[]);
    // A reference in metres: built, with a warning naming it.
    let metres = d.join("metres.ply");
    f.mesh
        .transformed(|q| q.map(|c| c * 1e-3))
        .write(&metres)
        .unwrap();
    let r = run(&strs(&prior_run(&s(&metres), &gauss)));
    let err = text(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(
        err.lines()
            .any(|l| l.starts_with(&format!("warning: {}: ", s(&metres)))
                && l.contains("are the units mm?")),
        "{err}"
    );
    std::fs::remove_file(&out).unwrap();

    // bench prior: a bad reference is the command's error, not a table printed with exit 0.
    let empty = s(&put(d, "empty.ply", b""));
    let bench = |reference: &str| {
        vec![
            "bench".to_string(),
            "prior".into(),
            "--reference".into(),
            reference.into(),
            "--landmarks".into(),
            ref_json.clone(),
            "--config".into(),
            gauss.clone(),
            "--sizes".into(),
            "100".into(),
        ]
    };
    refused(&strs(&bench(&empty)), Some(1), &[&empty, "empty file"], &[]);
    bad_value(&strs(&bench(&refp)), "--rank", "0", &[]);
    bad_value(&strs(&bench(&refp)), "--sizes", "0", &[]);
    // bench closest-point: a missing --data folder is not "use synthetic meshes".
    let missing = f.p("no-such-folder");
    refused(
        &["bench", "closest-point", "-n", "10", "--data", &missing],
        Some(1),
        &[&missing, "--data"],
        &[],
    );
    let cp = ["bench", "closest-point"];
    bad_value(&cp, "-n", "0", &[]);
    bad_value(&cp, "-n", "99999999999999", &[]);
}

#[test]
fn model_posterior_sample_and_landmark_flags_are_checked() {
    let f = Fixture::new();
    let d = f.d();
    let (prior, ref_json) = (f.p("prior.h5"), f.p("ref.json"));
    let out_h5 = d.join("out.h5");
    let regs = f.p("regs");
    // build-model and eval model.
    let build = [
        "build-model",
        "--registrations",
        &regs,
        "-o",
        out_h5.to_str().unwrap(),
    ];
    for (flag, value) in [
        ("--noise-variance", "1e300"),
        ("--noise-variance", "NaN"),
        ("--noise-variance", "-1"),
        ("--variance", "0"),
        ("--variance", "1.5"),
        ("--color-distance", "-1"),
        ("--color-distance", "inf"),
        ("--rank", "99999999999"),
    ] {
        bad_value(&build, flag, value, &[&out_h5]);
    }
    let eval_out = d.join("metrics");
    let eval = [
        "eval",
        "model",
        "--registrations",
        &regs,
        "-o",
        eval_out.to_str().unwrap(),
    ];
    for (flag, value) in [
        ("--samples", "100000000"),
        ("--samples", "0"),
        ("--max-components", "0"),
        ("--max-vertices", "1"),
    ] {
        bad_value(&eval, flag, value, &[&eval_out]);
    }
    // posterior: the noise flag's range, and targets 1e30 mm away are refused, not warned about.
    let post = |targets: &str, noise: &str| {
        vec![
            "posterior".to_string(),
            prior.clone(),
            "--landmarks".into(),
            ref_json.clone(),
            "--targets".into(),
            targets.into(),
            "--noise".into(),
            noise.into(),
            "-o".into(),
            s(&out_h5),
        ]
    };
    refused(
        &strs(&post(&ref_json, "1e300")),
        Some(2),
        &["--noise"],
        &[&out_h5],
    );
    refused(
        &strs(&post(&ref_json, "NaN")),
        Some(2),
        &["--noise"],
        &[&out_h5],
    );
    let refs = landmarks::read(Path::new(&ref_json)).unwrap();
    let far: Vec<Landmark> = refs
        .iter()
        .map(|l| Landmark {
            point: [l.point[0] + 1e30, l.point[1], l.point[2]],
            ..l.clone()
        })
        .collect();
    let far_json = d.join("far.json");
    landmarks::write(&far_json, &far).unwrap();
    refused(
        &strs(&post(&s(&far_json), "1")),
        Some(1),
        &[&s(&far_json), "from the model mean"],
        &[&out_h5],
    );
    // relabel with an id twice: the flag and the input are named, not the output.
    let out_json = d.join("relabelled.json");
    refused(
        &["relabel", &ref_json, &s(&out_json), "--ids", "a,a,b,c,d,e"],
        Some(1),
        &[&ref_json, "--ids", "'a'"],
        &[&out_json],
    );
    // sample: a bound even with --force, an output folder that is a file.
    let samples = d.join("samples");
    refused(
        &[
            "sample",
            &prior,
            "-n",
            "200000",
            "--force",
            "-o",
            &s(&samples),
        ],
        Some(2),
        &["-n", "--force"],
        &[&samples],
    );
    let a_file = put(d, "a-file", "keep");
    refused(
        &["sample", &prior, "-n", "2", "-o", &s(&a_file)],
        Some(2),
        &[&s(&a_file), "exists and is a file, not a folder"],
        &[&a_file],
    );
    // Every mesh is written; the sheet shows the mean and the first 15 (4 × 4 cells of 320 px).
    let r = run(&["sample", &prior, "-n", "20", "-o", &s(&samples)]);
    assert!(r.status.success(), "{}", text(&r.stderr));
    assert!(samples.join("sample-019.ply").is_file());
    let sheet = image::open(samples.join("contact-sheet.png")).unwrap();
    assert_eq!((sheet.width(), sheet.height()), (4 * 320, 4 * 320));
    // ict-targets: counts and the noise σ.
    let ict_out = d.join("ict");
    let ict = [
        "ict-targets",
        "--facekit",
        &f.p("no-kit"),
        "-o",
        ict_out.to_str().unwrap(),
    ];
    for (flag, value) in [
        ("-n", "99999999999"),
        ("-n", "0"),
        ("--noise", "NaN"),
        ("--noise", "1e6"),
        ("--holes", "99999"),
        ("--face-vertices", "0"),
    ] {
        bad_value(&ict, flag, value, &[&ict_out]);
    }
    // expression-fields: 2-D landmarks written with z = 0 are no 3-D landmarks of the rig.
    let flat: Vec<Landmark> = refs
        .iter()
        .map(|l| Landmark {
            point: [l.point[0], l.point[1], 0.0],
            ..l.clone()
        })
        .collect();
    let flat_json = d.join("flat.json");
    landmarks::write(&flat_json, &flat).unwrap();
    let fields = d.join("fields");
    std::fs::create_dir(d.join("expr")).unwrap();
    refused(
        &[
            "expression-fields",
            "--prior",
            &prior,
            "--reference-landmarks",
            &ref_json,
            "--neutral",
            &f.p("ref.ply"),
            "--landmarks",
            &s(&flat_json),
            "--expressions",
            &f.p("expr"),
            "-o",
            &s(&fields),
        ],
        Some(1),
        &[&s(&flat_json), "one plane", "z is 0"],
        &[&fields],
    );
}

/// `prepare-reference` with template landmarks that are not on the template built a 150 m face.
#[test]
fn prepare_reference_refuses_landmarks_off_the_template() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    let mesh = common::symmetric_grid(12, 80.0);
    let template = d.join("template.ply");
    mesh.write(&template).unwrap();
    let ids = facemorph::datasets::reference::james_to_ibug();
    let mut ibug: Vec<[f64; 3]> = (0..68).map(|i| mesh.positions[(i * 2) % 144]).collect();
    ibug[36] = [-30.0, 20.0, 54.0];
    ibug[45] = [30.0, 20.0, 54.0];
    let write = |name: &str, pts: &[[f64; 3]]| {
        let l: Vec<Landmark> = pts
            .iter()
            .enumerate()
            .map(|(i, &point)| Landmark {
                id: i.to_string(),
                point,
                noise: None,
            })
            .collect();
        let p = d.join(name);
        landmarks::write(&p, &l).unwrap();
        s(&p)
    };
    let mut menpo = vec![[0.0; 3]; 68];
    for (k, &i) in ids.iter().enumerate() {
        menpo[i] = ibug[k];
    }
    let size_from = write("james.json", &menpo);
    let on = write("template.json", &ibug);
    let tiny: Vec<[f64; 3]> = ibug.iter().map(|p| p.map(|c| c * 1e-3)).collect();
    let off = write("off.json", &tiny);
    let out = d.join("reference");
    let args = |lms: &str| {
        vec![
            "prepare-reference".to_string(),
            "--template".into(),
            s(&template),
            "--landmarks".into(),
            lms.into(),
            "--size-from".into(),
            size_from.clone(),
            "-o".into(),
            s(&out),
        ]
    };
    refused(
        &strs(&args(&off)),
        Some(1),
        &[&off, "from the mesh surface", "not landmarks of"],
        &[&out],
    );
    // The same landmarks on the template make a reference.
    let r = run(&strs(&args(&on)));
    assert!(r.status.success(), "{}", text(&r.stderr));
    assert!(out.join("reference.ply").is_file());
}
