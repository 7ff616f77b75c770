//! The `facemorph` binary end to end on a small mesh: prior → info → sample → posterior, and bad
//! input answered by a one-line error naming the file, never a panic.

mod common;

use facemorph::landmarks::{self, Landmark};
use std::path::Path;
use std::process::{Command, Output};

fn facemorph(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_facemorph"))
        .args(args)
        .output()
        .expect("run facemorph")
}

fn ok(args: &[&str]) -> String {
    let o = facemorph(args);
    assert!(
        o.status.success(),
        "facemorph {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).to_string()
}

fn fails(args: &[&str], mention: &str) {
    let o = facemorph(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "facemorph {args:?} should fail");
    assert!(
        !err.contains("panicked"),
        "facemorph {args:?} panicked: {err}"
    );
    let line = err
        .lines()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_else(|| panic!("no error line in {err}"));
    assert!(
        line.contains(mention),
        "error {line:?} does not mention {mention:?}"
    );
}

fn config(name: &str) -> String {
    format!("{}/assets/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn prior_sample_posterior_info() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mesh = common::symmetric_grid(15, 70.0);
    let ref_ply = d.join("ref.ply");
    mesh.write(&ref_ply).unwrap();
    let lms: Vec<Landmark> = [0usize, 112, 224]
        .iter()
        .map(|&v| Landmark {
            id: format!("L{v}"),
            point: mesh.positions[v],
            noise: None,
        })
        .collect();
    let ref_json = d.join("ref.json");
    landmarks::write(&ref_json, &lms).unwrap();
    let p = |f: &str| d.join(f).display().to_string();

    let out = ok(&[
        "prior",
        "--reference",
        &p("ref.ply"),
        "--config",
        &config("gaussian-prior.toml"),
        "--rank",
        "40",
        "-o",
        &p("prior.h5"),
    ]);
    assert!(out.contains("rank 40"), "{out}");
    // A huge sample count asks for --force before writing anything.
    fails(
        &[
            "sample",
            &p("prior.h5"),
            "-n",
            "100000000",
            "-o",
            &p("many"),
        ],
        "--force",
    );
    assert!(!d.join("many").exists());
    let info = ok(&["info", &p("prior.h5")]);
    assert!(info.contains("225") && info.contains("40"), "{info}");

    ok(&[
        "sample",
        &p("prior.h5"),
        "-n",
        "3",
        "--seed",
        "5",
        "-o",
        &p("samples"),
    ]);
    for i in 0..3 {
        let m = facemorph::mesh::TriangleMesh::read(&d.join(format!("samples/sample-{i:03}.ply")))
            .unwrap();
        assert_eq!(m.triangles, mesh.triangles);
        assert_ne!(m.positions, mesh.positions);
    }
    let png = image::open(d.join("samples/contact-sheet.png")).unwrap();
    assert!(png.width() >= 320 * 2);

    // Move the landmarks by a few mm; the posterior mean follows them.
    let targets: Vec<Landmark> = lms
        .iter()
        .map(|l| Landmark {
            id: l.id.clone(),
            point: [l.point[0] + 3.0, l.point[1] - 2.0, l.point[2] + 1.0],
            noise: None,
        })
        .collect();
    landmarks::write(&d.join("targets.json"), &targets).unwrap();
    let out = ok(&[
        "posterior",
        &p("prior.h5"),
        "--landmarks",
        &p("ref.json"),
        "--targets",
        &p("targets.json"),
        "--noise",
        "0.01",
        "-o",
        &p("post.h5"),
    ]);
    assert!(out.contains("3 landmarks"), "{out}");
    let m = facemorph::statismo::read(Path::new(&p("post.h5"))).unwrap();
    for (l, t) in lms.iter().zip(&targets) {
        let v = mesh.positions.iter().position(|q| *q == l.point).unwrap();
        for a in 0..3 {
            assert!(
                (m.mean[3 * v + a] as f64 - t.point[a]).abs() < 0.2,
                "landmark {} not followed",
                l.id
            );
        }
    }
}

#[test]
fn bad_input_gets_a_one_line_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p = |f: &str| d.join(f).display().to_string();
    std::fs::write(
        d.join("broken.ply"),
        b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n",
    )
    .unwrap();
    std::fs::write(
        d.join("bad.toml"),
        b"[[term]]\nkind = \"gaussian\"\nsigma = 0\nscale = 1\n",
    )
    .unwrap();
    std::fs::write(d.join("garbage.h5"), b"not an hdf5 file at all").unwrap();
    fails(
        &[
            "prior",
            "--reference",
            &p("broken.ply"),
            "--config",
            &config("gaussian-prior.toml"),
            "-o",
            &p("x.h5"),
        ],
        "broken.ply",
    );
    fails(
        &[
            "prior",
            "--reference",
            &p("missing.ply"),
            "--config",
            &config("gaussian-prior.toml"),
            "-o",
            &p("x.h5"),
        ],
        "missing.ply",
    );
    common::symmetric_grid(5, 10.0)
        .write(&d.join("ok.ply"))
        .unwrap();
    fails(
        &[
            "prior",
            "--reference",
            &p("ok.ply"),
            "--config",
            &p("bad.toml"),
            "-o",
            &p("x.h5"),
        ],
        "bad.toml",
    );
    fails(
        &[
            "prior",
            "--reference",
            &p("ok.ply"),
            "--config",
            &config("face-prior.toml"),
            "-o",
            &p("x.h5"),
        ],
        "landmarks",
    );
    fails(&["sample", &p("garbage.h5"), "-o", &p("s")], "garbage.h5");
    fails(&["info", &p("garbage.h5")], "garbage.h5");
    assert!(
        !d.join("x.h5").exists(),
        "a failed run left an output behind"
    );
}

/// A prior built the usual way, with a region and symmetry, stores nothing but ASCII, also from
/// a config that is not ASCII, and reads back with the config's own text.
#[test]
fn prior_files_hold_only_ascii_strings() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p = |f: &str| d.join(f).display().to_string();
    let mesh = common::symmetric_grid(9, 60.0);
    mesh.write(&d.join("ref.ply")).unwrap();
    let lms: Vec<Landmark> = [0usize, 40, 80]
        .iter()
        .map(|&v| Landmark {
            id: format!("L{v}"),
            point: mesh.positions[v],
            noise: None,
        })
        .collect();
    landmarks::write(&d.join("ref.json"), &lms).unwrap();
    for (region, comment) in [("nose", "in mm"), ("mâchoire", "σ en mm")] {
        let config = format!(
            "# A face-like prior on a grid, {comment}.\n\
             region_falloff = 20.0\n\
             [symmetry]\nweight = 0.7\n\
             [[region]]\nname = \"{region}\"\nlandmarks = [\"L40\"]\nradius = 15.0\n\
             [[term]]\nkind = \"gaussian\"\nsigma = 40.0\nscale = 10.0\n\
             [[term]]\nkind = \"gaussian\"\nsigma = 15.0\nscale = 3.0\nregions = [\"{region}\"]\n"
        );
        std::fs::write(d.join("prior.toml"), &config).unwrap();
        ok(&[
            "prior",
            "--reference",
            &p("ref.ply"),
            "--landmarks",
            &p("ref.json"),
            "--config",
            &p("prior.toml"),
            "--rank",
            "8",
            "-o",
            &p("prior.h5"),
        ]);
        let m = facemorph::statismo::read(&d.join("prior.h5")).unwrap();
        let param = |key: &str| {
            m.info
                .parameters
                .iter()
                .find(|(k, _)| k == key)
                .map(|(_, v)| v.clone())
                .unwrap_or_else(|| panic!("no parameter {key}"))
        };
        assert!(
            param("kernel").contains(&format!("w[{region}]*")),
            "{}",
            param("kernel")
        );
        assert_eq!(param("config"), config);
        let Some((seen, bad)) = common::non_ascii_strings(&d.join("prior.h5")) else {
            return;
        };
        assert!(seen >= 10, "only {seen} strings");
        assert!(bad.is_empty(), "config with {region:?}: {bad:#?}");
    }
}

/// A model as `prior --method nystrom --inducing 0` wrote one before the writer refused rank 0
/// (today that command panics in faer first, in builds with overflow checks).
#[test]
fn models_of_rank_0_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p = |f: &str| d.join(f).display().to_string();
    let mesh = common::symmetric_grid(5, 10.0);
    let points: Vec<[f32; 3]> = mesh.positions.iter().map(|q| q.map(|c| c as f32)).collect();
    let mut basis = vec![0.0; 3 * points.len()];
    basis[0] = 1.0;
    let m = facemorph::statismo::StatismoModel {
        mean: points.as_flattened().to_vec(),
        basis,
        rank: 1,
        variance: vec![1.0],
        noise_variance: 0.0,
        points,
        cells: mesh.triangles.clone(),
        info: Default::default(),
    };
    let path = d.join("rank0.h5");
    facemorph::statismo::write(&path, &m).unwrap();
    {
        let file = hdf5::File::with_options()
            .with_fapl(|p| p.file_locking(false))
            .open_rw(&path)
            .unwrap();
        let model = file.group("model").unwrap();
        for name in ["pcaBasis", "pcaVariance"] {
            model.unlink(name).unwrap();
        }
        let empty: &[f32] = &[];
        let basis = model.new_dataset::<f32>().shape((75, 0)).create("pcaBasis");
        basis.unwrap().write_raw(empty).unwrap();
        let variance = model.new_dataset::<f32>().shape(0).create("pcaVariance");
        variance.unwrap().write_raw(empty).unwrap();
    }
    let refused = format!("{}: model has rank 0 (no basis functions)", p("rank0.h5"));
    fails(&["sample", &p("rank0.h5"), "-o", &p("samples")], &refused);
    assert!(!d.join("samples").exists());
    let info = ok(&["info", &p("rank0.h5")]);
    assert!(info.contains("model has rank 0"), "{info}");
}

#[test]
fn a_closed_stdout_ends_the_command_quietly() {
    let d = tempfile::tempdir().unwrap();
    let lms: Vec<facemorph::landmarks::Landmark> = (0..5000)
        .map(|i| facemorph::landmarks::Landmark {
            id: i.to_string(),
            point: [i as f64, 0.0, 0.0],
            noise: None,
        })
        .collect();
    let path = d.path().join("many.json");
    facemorph::landmarks::write(&path, &lms).unwrap();
    for args in [vec!["info", path.to_str().unwrap()], vec!["--help"]] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_facemorph"))
            .args(&args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_ne!(out.status.code(), Some(101), "{args:?}: {err}");
    }
}

#[test]
fn option_values_out_of_range_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let mesh = d.path().join("grid.ply");
    common::symmetric_grid(6, 40.0).write(&mesh).unwrap();
    let m = mesh.to_str().unwrap();
    let cfg = config("gaussian-prior.toml");
    let out = d.path().join("p.h5");
    let o = out.to_str().unwrap();
    // A negative number reaches our own check instead of clap's "unexpected argument '-0'".
    fails(
        &[
            "prior",
            "--reference",
            m,
            "--config",
            &cfg,
            "--variance",
            "-0.5",
            "-o",
            o,
        ],
        "--variance",
    );
    fails(
        &[
            "prior",
            "--reference",
            m,
            "--config",
            &cfg,
            "--method",
            "nystrom",
            "--inducing",
            "0",
            "-o",
            o,
        ],
        "--inducing",
    );
    assert!(!out.exists());
    for bad in ["NaN", "-1"] {
        let r = facemorph(&[
            "register",
            "--prior",
            o,
            "--reference-landmarks",
            m,
            "--targets",
            m,
            "-o",
            o,
            "--hole-distance",
            bad,
        ]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(
            !r.status.success() && err.contains("--hole-distance"),
            "{bad}: {err}"
        );
    }
}
