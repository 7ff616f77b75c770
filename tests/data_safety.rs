//! facemorph never deletes or changes a file it did not write (issue 23). A sandbox of inputs
//! and unrelated files is laid out around every output path a user could give — inside an input
//! folder, `.`, a file, a symbolic link, stems such as `..` — every subcommand that writes is
//! run on it, and the SHA-256 of every file that was there before must be unchanged afterwards.
//! Then `--resume` must redo every result that is incomplete or was made differently, and
//! remove what killed runs left.

mod common;

use common::cli::{grid_landmarks, grid_prior};

use facemorph::fit::face::FitModel;
use facemorph::landmarks;
use facemorph::render::engine::CpuRenderer;
use facemorph::render::likelihood::{PixelModel, Target};
use facemorph::render::scene::Scene;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;

fn facemorph(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_facemorph"))
        .current_dir(cwd)
        .env("FACEMORPH_BACKEND", "cpu")
        .args(args)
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

/// Every entry below `root` (links not followed): a file's SHA-256, a link's target.
fn snapshot(root: &Path) -> BTreeMap<PathBuf, String> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let m = std::fs::symlink_metadata(&p).unwrap();
            let rel = p.strip_prefix(root).unwrap().to_path_buf();
            if m.file_type().is_symlink() {
                out.insert(rel, format!("link {:?}", std::fs::read_link(&p).unwrap()));
            } else if m.is_dir() {
                out.insert(rel, "folder".into());
                stack.push(p);
            } else {
                let sha = Sha256::digest(std::fs::read(&p).unwrap());
                out.insert(rel, format!("{sha:x}"));
            }
        }
    }
    out
}

/// What changed or vanished of `before`, except the paths under `ours` (outputs facemorph
/// itself wrote earlier in the test).
fn damage(before: &BTreeMap<PathBuf, String>, root: &Path, ours: &[&str]) -> Vec<String> {
    let now = snapshot(root);
    before
        .iter()
        .filter(|(p, _)| !ours.iter().any(|o| p.starts_with(o)))
        .filter(|(p, v)| now.get(*p) != Some(v))
        .map(|(p, v)| format!("{}: was {v}, now {:?}", p.display(), now.get(p)))
        .collect()
}

#[track_caller]
fn refused(o: &Output, needles: &[&str]) {
    let t = text(o);
    assert!(!o.status.success(), "succeeded: {t}");
    assert_ne!(o.status.code(), Some(101), "panicked: {t}");
    let last = String::from_utf8_lossy(&o.stderr)
        .lines()
        .last()
        .unwrap_or("")
        .to_string();
    assert!(last.starts_with("error: "), "{t}");
    for n in needles {
        assert!(last.contains(n), "'{n}' not in: {last}");
    }
}

#[track_caller]
fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", text(o));
    text(o)
}

/// A photo of the dome model with its landmarks (`.tlms`), at `stem` in `dir`.
fn photo(model: &Path, dir: &Path, stem: &str) {
    let momo = facemorph::model::file::read_momo(model).unwrap();
    let fm = FitModel::new(momo, model, 0).unwrap();
    let (w, h) = (160, 140);
    let mut scene = Scene::new(w, h);
    scene.pose.translation = [0.0, 0.0, -1400.0];
    let back = image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb([(x % 200) as u8, 90, (y % 150) as u8])
    });
    let mut cpu = CpuRenderer::new(
        fm.full.clone(),
        Arc::new(Target::new(&back)),
        PixelModel::default(),
    );
    let a = fm.position_coefficients(&[0.0; 6], &[0.0; 3]);
    cpu.buffers(&scene, &a, &[0.0; 4])
        .over(&back, 1.0)
        .save(dir.join(format!("{stem}.png")))
        .unwrap();
    let mut tlms = String::new();
    for l in &fm.momo.landmarks {
        let (p, _) = scene.camera.project(scene.pose.apply(l.point)).unwrap();
        tlms += &format!("{} 1 {} {}\n", l.id, p[0], p[1]);
    }
    std::fs::write(dir.join(format!("{stem}.tlms")), tlms).unwrap();
}

/// The sandbox: `models/` (prior, reference, morphable model), `p/q/targets/` (two scans, one of
/// stem `..`), `p/q/mydata/thesis.txt`, `photos/` (two photos, one of stem `..`, and notes),
/// `rig/expr/` (expression meshes), `elsewhere/outside.txt`, `notes.txt`.
fn sandbox() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for sub in [
        "models",
        "p/q/targets",
        "p/q/mydata",
        "photos",
        "rig/expr",
        "elsewhere",
    ] {
        std::fs::create_dir_all(d.join(sub)).unwrap();
    }
    std::fs::write(d.join("p/q/mydata/thesis.txt"), "three years").unwrap();
    std::fs::write(d.join("p/notes.txt"), "p's notes").unwrap();
    std::fs::write(d.join("notes.txt"), "top notes").unwrap();
    std::fs::write(d.join("photos/notes.txt"), "photo notes").unwrap();
    std::fs::write(d.join("elsewhere/outside.txt"), "not facemorph's").unwrap();
    let mesh = grid_prior(&d.join("models"));
    for (stem, dx) in [("t0", 1.0), ("..", -0.7)] {
        let m = mesh.transformed(|q| [q[0] + dx, q[1] - 0.5, q[2] + 0.3]);
        m.write(&d.join(format!("p/q/targets/{stem}.ply"))).unwrap();
        landmarks::write(
            &d.join(format!("p/q/targets/{stem}.json")),
            &grid_landmarks(&m),
        )
        .unwrap();
        m.write(&d.join(format!("rig/expr/{}.ply", stem.replace('.', "e"))))
            .unwrap();
    }
    let model = d.join("models/model.h5");
    facemorph::model::file::write_momo(&model, &common::dome_momo(30, 6, 3, 4)).unwrap();
    photo(&model, &d.join("photos"), "a");
    photo(&model, &d.join("photos"), "..");
    dir
}

fn register(d: &Path, targets: &str, out: &str, extra: &[&str]) -> Output {
    let mut a = vec![
        "register",
        "--prior",
        "models/prior.h5",
        "--reference-landmarks",
        "models/ref.json",
        "--targets",
        targets,
        "-o",
        out,
        "--hole-distance",
        "0",
        "--no-pictures",
    ];
    if !extra.contains(&"--iterations") {
        a.extend(["--iterations", "2"]);
    }
    a.extend_from_slice(extra);
    facemorph(d, &a)
}

fn fit(d: &Path, image: &str, landmarks: Option<&str>, out: &str, extra: &[&str]) -> Output {
    let mut a = vec![
        "fit",
        "--model",
        "models/model.h5",
        "--image",
        image,
        "-o",
        out,
    ];
    if let Some(l) = landmarks {
        a.extend(["--landmarks", l]);
    }
    a.extend([
        "--landmark-steps",
        "100",
        "--image-steps",
        "40",
        "--size",
        "96",
        "--face-px",
        "60",
        "--fitting-vertices",
        "0",
    ]);
    a.extend_from_slice(extra);
    facemorph(d, &a)
}

#[test]
fn no_output_path_deletes_or_changes_a_file_facemorph_did_not_write() {
    let sand = sandbox();
    let d = sand.path();
    let before = snapshot(d);

    // A target of stem `..` lands in OUT/_.., not in OUT/.. (which held the inputs).
    let s = ok(&register(d, "p/q/targets", "p/q/out", &[]));
    assert!(s.contains("not a plain folder name"), "{s}");
    assert!(d.join("p/q/out/_../registered.ply").is_file());
    assert!(d.join("p/q/out/t0/registered.ply").is_file());
    let report = std::fs::read_to_string(d.join("p/q/out/_../report.json")).unwrap();
    assert!(report.contains("\"renamed_from\": \"..\""), "{report}");
    ok(&register(d, "p/q/targets", "p/q/out", &["--resume"]));
    // Outputs on inputs, in every spelling.
    refused(
        &register(d, "p/q/targets", "p/q/targets", &[]),
        &["is the input"],
    );
    refused(
        &register(d, "p/q/targets", "p/q/targets/new", &[]),
        &["lies inside"],
    );
    refused(
        &register(d, "p/q/targets", ".", &[]),
        &["contains the input"],
    );
    refused(
        &register(d, "p/q/targets", "notes.txt", &[]),
        &["is a file"],
    );
    std::os::unix::fs::symlink("p/q/targets", d.join("to-targets")).unwrap();
    refused(
        &register(d, "p/q/targets", "to-targets", &[]),
        &["the input"],
    );
    // A result folder planted as a link out of OUT, and a user's folder where a result goes.
    std::fs::create_dir_all(d.join("out2")).unwrap();
    std::os::unix::fs::symlink("../elsewhere", d.join("out2/t0")).unwrap();
    std::fs::create_dir_all(d.join("out2/_..")).unwrap();
    std::fs::write(d.join("out2/_../mine.txt"), "mine").unwrap();
    let o = register(d, "p/q/targets", "out2", &[]);
    assert!(!o.status.success());
    let t = text(&o);
    assert!(
        t.contains("symbolic link") && t.contains("not a facemorph result"),
        "{t}"
    );

    // Fits: the photo's folder, `.`, a folder of the user's, a batch with a `..` photo.
    refused(
        &fit(d, "photos/a.png", Some("photos/a.tlms"), "photos", &[]),
        &["contains the input"],
    );
    refused(
        &fit(d, "photos/a.png", Some("photos/a.tlms"), ".", &[]),
        &["contains the input"],
    );
    refused(
        &fit(d, "photos/a.png", Some("photos/a.tlms"), "p", &[]),
        &["not a facemorph result"],
    );
    refused(
        &fit(
            d,
            "photos/a.png",
            Some("photos/a.tlms"),
            "photos/a.png",
            &[],
        ),
        &["photos/a.png"],
    );
    let s = ok(&fit(d, "photos", None, "fits", &[]));
    assert!(s.contains("not a plain folder name"), "{s}");
    assert!(d.join("fits/_../fit.json").is_file() && d.join("fits/a/fit.json").is_file());

    // Models and landmarks: extensions, and outputs that are or lie inside an input.
    let build = |o: &str| {
        facemorph(
            d,
            &[
                "build-model",
                "--registrations",
                "p/q/out",
                "--reference",
                "models/ref.ply",
                "-o",
                o,
            ],
        )
    };
    let o = build("p/q/out/t0/registered.ply");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    refused(&build("p/q/out/model.h5"), &["lies inside"]);
    let o = facemorph(
        d,
        &[
            "prior",
            "--reference",
            "models/ref.ply",
            "--config",
            "x.toml",
            "-o",
            "x.ply",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    refused(
        &facemorph(
            d,
            &[
                "posterior",
                "models/prior.h5",
                "--landmarks",
                "models/ref.json",
                "--targets",
                "models/ref.json",
                "-o",
                "models/prior.h5",
            ],
        ),
        &["is the input"],
    );
    refused(
        &facemorph(
            d,
            &[
                "relabel",
                "models/ref.json",
                "models/ref.json",
                "--ids",
                "0-5",
            ],
        ),
        &["is the input"],
    );
    refused(
        &facemorph(
            d,
            &[
                "expression-fields",
                "--prior",
                "models/prior.h5",
                "--reference-landmarks",
                "models/ref.json",
                "--neutral",
                "models/ref.ply",
                "--landmarks",
                "models/ref.json",
                "--expressions",
                "rig/expr",
                "-o",
                "rig/expr",
            ],
        ),
        &["is the input"],
    );
    refused(
        &facemorph(
            d,
            &[
                "prepare-reference",
                "--template",
                "models/ref.ply",
                "--landmarks",
                "models/ref.json",
                "--size-from",
                "models/ref.json",
                "-o",
                "models",
            ],
        ),
        &["contains the input"],
    );
    // Samples go only into a new, empty or earlier sample folder, and a link planted in one is
    // not written through.
    refused(
        &facemorph(
            d,
            &["sample", "models/prior.h5", "-n", "2", "-o", "p/q/mydata"],
        ),
        &["facemorph did not write"],
    );
    ok(&facemorph(
        d,
        &["sample", "models/prior.h5", "-n", "2", "-o", "samples"],
    ));
    ok(&facemorph(
        d,
        &["sample", "models/prior.h5", "-n", "2", "-o", "samples"],
    ));
    std::fs::remove_file(d.join("samples/sample-000.ply")).unwrap();
    std::os::unix::fs::symlink("../elsewhere/outside.txt", d.join("samples/sample-000.ply"))
        .unwrap();
    refused(
        &facemorph(
            d,
            &["sample", "models/prior.h5", "-n", "2", "-o", "samples"],
        ),
        &["symbolic link"],
    );
    refused(
        &facemorph(d, &["sample", "models/prior.h5", "-n", "2", "-o", "models"]),
        &["contains the input"],
    );

    let harm = damage(&before, d, &[]);
    assert!(harm.is_empty(), "{harm:#?}");
}

#[test]
fn resume_redoes_what_is_incomplete_or_made_otherwise_and_clears_dead_runs() {
    let sand = sandbox();
    let d = sand.path();
    ok(&register(d, "p/q/targets", "reg", &[]));
    let t0 = d.join("reg/t0");
    // Complete and the same: kept.
    let s = ok(&register(d, "p/q/targets", "reg", &["--resume"]));
    assert!(!s.contains("registering it again"), "{s}");
    // A truncated file: redone.
    let dist = std::fs::read(t0.join("distances.csv")).unwrap();
    std::fs::write(t0.join("distances.csv"), &dist[..dist.len() / 2]).unwrap();
    let s = ok(&register(d, "p/q/targets", "reg", &["--resume"]));
    assert!(
        s.contains("distances.csv") && s.contains("registering it again"),
        "{s}"
    );
    assert_eq!(std::fs::read(t0.join("distances.csv")).unwrap(), dist);
    // Other settings: every result redone, the option named.
    let s = ok(&register(
        d,
        "p/q/targets",
        "reg",
        &["--resume", "--iterations", "3"],
    ));
    assert!(s.contains("made with --iterations 2, now 3"), "{s}");
    // A changed scan: its result redone.
    let scan = d.join("p/q/targets/t0.ply");
    let m = facemorph::mesh::TriangleMesh::read(&scan).unwrap();
    m.transformed(|q| [q[0] + 0.2, q[1], q[2]])
        .write(&scan)
        .unwrap();
    let s = ok(&register(
        d,
        "p/q/targets",
        "reg",
        &["--resume", "--iterations", "3"],
    ));
    assert!(
        s.contains("target mesh is not the file it was made from"),
        "{s}"
    );

    ok(&fit(d, "photos", None, "fits", &[]));
    // A killed run's temporary folder, and a result without its picture.
    let dead = d.join("fits/.a.partial-4194999");
    std::fs::create_dir_all(&dead).unwrap();
    std::fs::write(dead.join("fit.json"), "{").unwrap();
    std::fs::remove_file(d.join("fits/a/side-by-side.png")).unwrap();
    let s = ok(&fit(d, "photos", None, "fits", &["--resume"]));
    assert!(
        s.contains("side-by-side.png") && s.contains("fitting it again"),
        "{s}"
    );
    assert!(s.contains("_..: kept"), "{s}");
    assert!(!dead.exists() && d.join("fits/a/side-by-side.png").is_file());
    let s = ok(&fit(
        d,
        "photos",
        None,
        "fits",
        &["--resume", "--seed", "2"],
    ));
    assert!(s.contains("made with --seed 1, now 2"), "{s}");
    assert!(!s.contains(": kept"), "{s}");
}
