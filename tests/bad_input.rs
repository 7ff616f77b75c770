//! The hostile probe of issue 10, kept: a corpus of bad input generated in a temporary folder
//! (empty, truncated and lying files, NaN/Inf, degenerate meshes, malformed landmarks, broken
//! HDF5 made from a real model, bad TOML, bad flags, special output paths) run through every
//! subcommand. Each bad case must end without a panic, with a non-zero exit, with a last stderr
//! line that names the file (or flag) and the problem, and with no output left behind (or the
//! old one intact). The rest checks behaviour the issue asked for on odd but usable input:
//! warnings for implausible units, repaired scans, validated `--resume`, concave polygons.

mod common;

use common::cli::{config, facemorph, grid_landmarks, put, run, s, state, text, GRID_LANDMARKS};

use facemorph::landmarks::{self, Landmark};
use facemorph::mesh::TriangleMesh;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// Runs a case that must be refused; checks the four promises and returns the error line.
#[track_caller]
fn refused(args: &[&str], needles: &[&str], outputs: &[&Path]) -> String {
    refused_with(&mut facemorph(), args, needles, outputs)
}

#[track_caller]
fn refused_with(cmd: &mut Command, args: &[&str], needles: &[&str], outputs: &[&Path]) -> String {
    let before: Vec<String> = outputs.iter().map(|p| state(p)).collect();
    let o = cmd.args(args).output().expect("run facemorph");
    let err = text(&o.stderr);
    assert!(
        !err.contains("panicked") && o.status.code() != Some(101),
        "{args:?} panicked: {err}"
    );
    assert!(
        !o.status.success(),
        "{args:?} should fail: {err}{}",
        text(&o.stdout)
    );
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    let line = lines
        .iter()
        .rev()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_else(|| panic!("{args:?}: no error line in {err:?}"));
    // Our own errors end stderr; clap (exit 2) adds a usage hint after its error line.
    if o.status.code() != Some(2) {
        assert_eq!(lines.last(), Some(line), "{args:?}: {err}");
    }
    for n in needles {
        assert!(
            line.contains(n),
            "{args:?}: {line:?} does not mention {n:?}"
        );
    }
    assert!(
        !line.contains(".partial"),
        "{args:?}: names a temporary file: {line}"
    );
    for (p, b) in outputs.iter().zip(&before) {
        assert_eq!(&state(p), b, "{args:?} changed {}", p.display());
    }
    line.to_string()
}

fn mkfifo(p: &Path) {
    let c = std::ffi::CString::new(p.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
}

/// No temporary file of the atomic writer, nor a half-published target folder, anywhere below.
fn assert_no_partials(d: &Path) {
    for e in std::fs::read_dir(d).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().to_string_lossy().to_string();
        assert!(
            !name.contains(".partial"),
            "left behind: {}",
            e.path().display()
        );
        if e.file_type().unwrap().is_dir() {
            assert_no_partials(&e.path());
        }
    }
}

/// A small prior and what it was built from: `ref.ply` (8×8 grid, 170 mm), `ref.json`,
/// `prior.h5` (rank 8), and `targets/t0` (the reference moved a little).
struct Fixture {
    dir: tempfile::TempDir,
    mesh: TriangleMesh,
}

impl Fixture {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let mesh = common::cli::grid_prior(dir.path());
        let d = dir.path().to_path_buf();
        let d = d.as_path();
        let f = Fixture { dir, mesh };
        std::fs::create_dir(d.join("targets")).unwrap();
        f.target("targets", "t0", |q| [q[0] + 1.0, q[1] - 0.5, q[2] + 0.3]);
        f
    }

    fn d(&self) -> &Path {
        self.dir.path()
    }

    fn p(&self, f: &str) -> String {
        s(&self.d().join(f))
    }

    /// `DIR/NAME.ply` and `DIR/NAME.json`: the reference mapped by `f`, with its landmarks.
    fn target(&self, dir: &str, name: &str, f: impl Fn([f64; 3]) -> [f64; 3]) -> TriangleMesh {
        let m = self.mesh.transformed(f);
        let d = self.d().join(dir);
        m.write(&d.join(format!("{name}.ply"))).unwrap();
        landmarks::write(&d.join(format!("{name}.json")), &grid_landmarks(&m)).unwrap();
        m
    }

    fn register(&self, targets: &str, out: &str, extra: &[&str]) -> Output {
        let mut args = vec![
            "register".to_string(),
            "--prior".into(),
            self.p("prior.h5"),
            "--reference-landmarks".into(),
            self.p("ref.json"),
            "--targets".into(),
            self.p(targets),
            "-o".into(),
            self.p(out),
            "--no-pictures".into(),
            "--iterations".into(),
            "2".into(),
            "--hole-distance".into(),
            "0".into(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        facemorph().args(&args).output().unwrap()
    }
}

/// The bad meshes of the corpus, with a word their error must contain.
fn bad_meshes(d: &Path) -> Vec<(PathBuf, &'static str)> {
    let tri = "v 0 0 0\nv 100 0 0\nv 0 100 0\n";
    let good = d.join("ref.ply");
    let ply = std::fs::read(&good).unwrap();
    let mut lying = b"ply\nformat ascii 1.0\nelement vertex 1000\nproperty float x\n\
        property float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n"
        .to_vec();
    lying.extend_from_slice(b"0 1 0\n");
    vec![
        (put(d, "empty.ply", b""), "empty file"),
        (put(d, "empty.obj", b""), "empty file"),
        (put(d, "truncated.ply", &ply[..ply.len() / 2]), ""),
        (put(d, "header-only.ply", &ply[..20]), ""),
        (put(d, "lying.ply", &lying), "truncated"),
        (
            put(
                d,
                "no-vertices.ply",
                b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n\
                  property float z\nelement face 0\nproperty list uchar int vertex_indices\n\
                  end_header\n",
            ),
            "no vertices",
        ),
        (put(d, "comment.obj", b"# nothing\n"), "no vertices"),
        (
            put(d, "nan.obj", format!("v nan 0 0\n{tri}f 2 3 4\n")),
            "non-finite",
        ),
        (
            put(
                d,
                "inf.ply",
                b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n\
                property float y\nproperty float z\nend_header\n0 0 0\ninf 0 0\n0 1 0\n",
            ),
            "non-finite",
        ),
        (
            put(d, "out-of-range.obj", format!("{tri}f 1 2 9\n")),
            "only 3 vertices",
        ),
        (
            put(d, "zero-index.obj", format!("{tri}f 0 1 2\n")),
            "start at 1",
        ),
        (
            put(d, "binary.obj", [0xffu8, 0xfe, 0, 1, 2, 3]),
            "no vertices",
        ),
        (put(d, "mesh.stl", tri), "unknown mesh format"),
        (d.join("missing.ply"), "No such file"),
    ]
}

/// The bad landmark files of the corpus (for readers that need 3-D landmarks).
fn bad_landmarks(d: &Path) -> Vec<(PathBuf, &'static str)> {
    vec![
        (put(d, "empty.json", b""), "empty file"),
        (put(d, "blank.csv", b"\n  \n"), "empty file"),
        (put(d, "not-json.json", b"[{\"id\": \"a\""), "invalid JSON"),
        (put(d, "object.json", b"{}"), "JSON array"),
        (
            put(d, "nan.csv", b"a,nan,0,0\nb,1,2,3\n"),
            "non-finite number",
        ),
        (put(d, "inf.tlms", b"a 1 inf 0 0\n"), "non-finite"),
        (put(d, "dup.csv", b"a,1,2,3\na,4,5,6\n"), "more than once"),
        (
            put(d, "lying.pts", b"version: 1\nn_points: 5\n{\n1 2\n3 4\n}\n"),
            "n_points says 5",
        ),
        (
            put(d, "open.pts", b"version: 1\nn_points: 1\n{\n1 2\n"),
            "truncated",
        ),
        (put(d, "latin1.tlms", b"caf\xe9 1 0 0 0\n"), "not UTF-8"),
        (
            put(
                d,
                "bad.ljson",
                br#"{"groups": {"a": {"landmarks": {"points": [[1, "x", 3]]}}}}"#,
            ),
            "non-number",
        ),
        (
            put(d, "none.ljson", b"{\"groups\": {}}"),
            "no landmark groups",
        ),
        (put(d, "points.xyz", b"1 2 3\n"), "unknown landmark format"),
        (
            put(d, "flat.json", br#"[{"id": "v0", "coordinates": [1, 2]}]"#),
            "2 coordinates",
        ),
        (d.join("missing.json"), "No such file"),
    ]
}

/// Broken statismo files made from the fixture's real model.
fn bad_models(d: &Path) -> Vec<(PathBuf, &'static str)> {
    let good = std::fs::read(d.join("prior.h5")).unwrap();
    let mut signature = good.clone();
    signature[1] ^= 0xff;
    vec![
        (put(d, "empty.h5", b""), "empty file"),
        (put(d, "text.h5", b"v 1 2 3\n"), "not a readable HDF5 file"),
        (put(d, "half.h5", &good[..good.len() / 2]), ""),
        (put(d, "superblock.h5", &good[..64]), "HDF5"),
        (put(d, "signature.h5", &signature), "HDF5"),
        (d.join("missing.h5"), ""),
    ]
}

/// Bad prior configurations, with a word of the problem.
fn bad_configs(d: &Path) -> Vec<(PathBuf, &'static str)> {
    let term = "[[term]]\nkind = \"gaussian\"\nsigma = 30.0\nscale = 10.0\n";
    vec![
        (put(d, "syntax.toml", "[[term]\nkind = 1\n"), ""),
        (put(d, "empty.toml", ""), "term"),
        (
            put(d, "unknown.toml", format!("{term}colour = 3\n")),
            "unknown field",
        ),
        (
            put(
                d,
                "zero.toml",
                "[[term]]\nkind = \"gaussian\"\nsigma = 0\nscale = 1\n",
            ),
            "sigma",
        ),
        (
            put(
                d,
                "kind.toml",
                "[[term]]\nkind = \"quantum\"\nsigma = 1\nscale = 1\n",
            ),
            "quantum",
        ),
        (
            put(
                d,
                "empty-region.toml",
                format!(
                    "[[region]]\nname = \"nowhere\"\nlandmarks = []\nradius = 5.0\n\
                     {term}regions = [\"nowhere\"]\n"
                ),
            ),
            "region 'nowhere' lists no landmarks",
        ),
        (
            put(
                d,
                "unknown-region.toml",
                format!("{term}regions = [\"nose\"]\n"),
            ),
            "nose",
        ),
        (
            put(
                d,
                "symmetry.toml",
                format!("[symmetry]\nweight = 2.0\n{term}"),
            ),
            "symmetry weight",
        ),
        (put(d, "latin1.toml", b"[[term]]\nkind = \"caf\xe9\"\n"), ""),
    ]
}

#[test]
fn every_subcommand_refuses_bad_files_in_one_line_naming_them() {
    let f = Fixture::new();
    let d = f.d();
    let bad = d.join("bad");
    std::fs::create_dir(&bad).unwrap();
    let (meshes, lms, models, configs) = (
        bad_meshes(d),
        bad_landmarks(d),
        bad_models(d),
        bad_configs(d),
    );
    let out_h5 = d.join("out.h5");
    let out_json = d.join("out.json");
    let ok_reg = f.register("targets", "reg", &[]);
    assert!(ok_reg.status.success(), "{}", text(&ok_reg.stderr));
    let (refp, prior, ref_json, gauss) = (
        f.p("ref.ply"),
        f.p("prior.h5"),
        f.p("ref.json"),
        config("gaussian-prior.toml"),
    );

    for (m, why) in &meshes {
        let m = s(m);
        // `info` picks the reader by extension too, among more kinds of file.
        let info_why = if m.ends_with(".stl") {
            "unknown file type"
        } else {
            why
        };
        refused(&["info", &m], &[&m, info_why], &[]);
        refused(
            &[
                "prior",
                "--reference",
                &m,
                "--config",
                &gauss,
                "-o",
                &s(&out_h5),
            ],
            &[&m, why],
            &[&out_h5],
        );
        refused(
            &[
                "prepare-reference",
                "--template",
                &m,
                "--landmarks",
                &ref_json,
                "--size-from",
                &ref_json,
                "-o",
                &s(&bad),
            ],
            &[&m, why],
            &[&bad],
        );
        refused(
            &[
                "eval",
                "landmarks",
                "--registrations",
                &f.p("reg"),
                "--targets",
                &f.p("targets"),
                "--reference-landmarks",
                &ref_json,
                "--prior",
                &m,
            ],
            &[&m],
            &[&d.join("reg")],
        );
    }
    for (l, why) in &lms {
        let l = s(l);
        if !l.ends_with("flat.json") {
            // `info` picks the reader by extension too, among more kinds of file.
            let info_why = if l.ends_with(".xyz") {
                "unknown file type"
            } else {
                why
            };
            refused(&["info", &l], &[&l, info_why], &[]);
            refused(
                &["relabel", &l, &s(&out_json), "--ids", "0-1"],
                &[&l, why],
                &[&out_json],
            );
        }
        refused(
            &[
                "prior",
                "--reference",
                &refp,
                "--landmarks",
                &l,
                "--config",
                &gauss,
                "-o",
                &s(&out_h5),
            ],
            &[&l],
            &[&out_h5],
        );
        for (flag, value) in [("--landmarks", &l), ("--targets", &l)] {
            let (mut lm, mut tg) = (ref_json.clone(), ref_json.clone());
            if flag == "--landmarks" {
                lm = value.clone();
            } else {
                tg = value.clone();
            }
            refused(
                &[
                    "posterior",
                    &prior,
                    "--landmarks",
                    &lm,
                    "--targets",
                    &tg,
                    "-o",
                    &s(&out_h5),
                ],
                &[&l, why],
                &[&out_h5],
            );
        }
        refused(
            &[
                "register",
                "--prior",
                &prior,
                "--reference-landmarks",
                &l,
                "--targets",
                &f.p("targets"),
                "-o",
                &s(&bad.join("reg")),
            ],
            &[&l, why],
            &[&bad],
        );
        refused(
            &[
                "eval",
                "landmarks",
                "--registrations",
                &f.p("reg"),
                "--targets",
                &f.p("targets"),
                "--reference-landmarks",
                &l,
                "--prior",
                &prior,
            ],
            &[&l],
            &[&d.join("reg")],
        );
        refused(
            &[
                "prepare-reference",
                "--template",
                &refp,
                "--landmarks",
                &l,
                "--size-from",
                &ref_json,
                "-o",
                &s(&bad),
            ],
            &[&l],
            &[&bad],
        );
    }
    for (m, why) in &models {
        let m = s(m);
        refused(&["info", &m], &[&m, why], &[]);
        refused(&["sample", &m, "-o", &s(&bad)], &[&m, why], &[&bad]);
        refused(
            &[
                "posterior",
                &m,
                "--landmarks",
                &ref_json,
                "--targets",
                &ref_json,
                "-o",
                &s(&out_h5),
            ],
            &[&m, why],
            &[&out_h5],
        );
        refused(
            &[
                "register",
                "--prior",
                &m,
                "--reference-landmarks",
                &ref_json,
                "--targets",
                &f.p("targets"),
                "-o",
                &s(&bad.join("reg")),
            ],
            &[&m, why],
            &[&bad],
        );
    }
    for (c, why) in &configs {
        let c = s(c);
        refused(
            &[
                "prior",
                "--reference",
                &refp,
                "--landmarks",
                &ref_json,
                "--config",
                &c,
                "-o",
                &s(&out_h5),
            ],
            &[&c, why],
            &[&out_h5],
        );
    }
    // Folders and manifests of targets, and registration folders, that hold nothing usable.
    let empty_dir = d.join("empty-dir");
    std::fs::create_dir(&empty_dir).unwrap();
    let header_only = put(d, "header-only.csv", "\u{feff}mesh,landmarks\n");
    for (targets, why) in [
        (s(&empty_dir), "no target meshes"),
        (s(&header_only), "no target meshes"),
        (f.p("missing-dir"), "No such file"),
    ] {
        refused(
            &[
                "register",
                "--prior",
                &prior,
                "--reference-landmarks",
                &ref_json,
                "--targets",
                &targets,
                "-o",
                &s(&bad.join("reg")),
            ],
            &[&targets, why],
            &[&bad],
        );
        refused(
            &[
                "eval",
                "landmarks",
                "--registrations",
                &f.p("reg"),
                "--targets",
                &targets,
                "--reference-landmarks",
                &ref_json,
                "--prior",
                &prior,
            ],
            &[&targets, why],
            &[&d.join("reg")],
        );
    }
    for regs in [s(&empty_dir), f.p("ref.ply"), f.p("missing-dir")] {
        refused(
            &[
                "eval",
                "correspondence",
                "--registrations",
                &regs,
                "--truth",
                &f.p("targets"),
            ],
            &[&regs],
            &[&empty_dir],
        );
    }
    refused(
        &[
            "eval",
            "correspondence",
            "--registrations",
            &f.p("reg"),
            "--truth",
            &f.p("ref.ply"),
        ],
        &[&f.p("ref.ply"), "not a folder"],
        &[&d.join("reg")],
    );
    // The truth has the wrong topology: nothing can be evaluated, and nothing is written.
    let truth = d.join("truth");
    std::fs::create_dir(&truth).unwrap();
    common::symmetric_grid(5, 60.0)
        .write(&truth.join("t0.ply"))
        .unwrap();
    refused(
        &[
            "eval",
            "correspondence",
            "--registrations",
            &f.p("reg"),
            "--truth",
            &s(&truth),
        ],
        &[&f.p("reg"), "not the reference topology"],
        &[&d.join("reg")],
    );
    assert_eq!(state(&bad), "folder []");
    assert_no_partials(d);
}

#[test]
fn bad_flags_are_refused_naming_the_flag() {
    let f = Fixture::new();
    let (refp, prior, ref_json, gauss) = (
        f.p("ref.ply"),
        f.p("prior.h5"),
        f.p("ref.json"),
        config("gaussian-prior.toml"),
    );
    let out = f.d().join("out.h5");
    let o = s(&out);
    let prior_with = |extra: &[&str], needle: &str| {
        let mut args = vec!["prior", "--reference", &refp, "--config", &gauss, "-o", &o];
        args.extend_from_slice(extra);
        refused(&args, &[needle], &[&out]);
    };
    prior_with(&["--rank", "0"], "--rank");
    prior_with(&["--rank", "-3"], "--rank");
    prior_with(&["--variance", "-0.5"], "--variance");
    prior_with(&["--variance", "NaN"], "--variance");
    // Rank 0 through the back door (issue item 6).
    prior_with(&["--method", "nystrom", "--inducing", "0"], "--inducing");
    prior_with(&["--method", "magic"], "--method");
    prior_with(&["--backend", "quantum"], "--backend");
    let post = |noise: &str| {
        refused(
            &[
                "posterior",
                &prior,
                "--landmarks",
                &ref_json,
                "--targets",
                &ref_json,
                "--noise",
                noise,
                "-o",
                &o,
            ],
            &["--noise"],
            &[&out],
        )
    };
    post("-1");
    post("NaN");
    post("0");
    let reg_out = f.d().join("reg");
    let reg = |flag: &str, value: &str, needle: &[&str]| {
        let o = f.register("targets", "reg", &[flag, value]);
        let err = text(&o.stderr);
        assert!(!o.status.success() && o.status.code() != Some(101), "{err}");
        let line = err
            .lines()
            .rev()
            .find(|l| l.starts_with("error: "))
            .unwrap();
        for n in needle {
            assert!(line.contains(n), "{flag} {value}: {line}");
        }
        assert!(
            !reg_out.exists(),
            "{flag} {value} made {}",
            reg_out.display()
        );
    };
    // Zero model points used to fail late, blaming the landmarks.
    reg("--max-points", "0", &["--max-points", "must be ≥ 1"]);
    reg("--hole-distance", "NaN", &["--hole-distance"]);
    reg("--hole-distance", "-1", &["--hole-distance"]);
    reg("--shard", "3/3", &["--shard"]);
    reg("--shard", "x", &["--shard"]);
    // Ranges of ids are checked against the landmark count before they are expanded (item 1).
    let out_json = f.d().join("out.json");
    for ids in ["0-99999999999", "0-18446744073709551615", "5-1", "0-2"] {
        refused(
            &["relabel", &ref_json, &s(&out_json), "--ids", ids],
            &[&ref_json],
            &[&out_json],
        );
    }
    // A huge sample count asks for --force before writing anything (item 12).
    let samples = f.d().join("samples");
    refused(
        &["sample", &prior, "-n", "100000000", "-o", &s(&samples)],
        &["--force"],
        &[&samples],
    );
    refused(
        &["sample", &prior, "-n", "-1", "-o", &s(&samples)],
        &["-n"],
        &[&samples],
    );
    refused(&["frobnicate"], &["frobnicate"], &[]);
    refused(&["eval", "nothing"], &["nothing"], &[]);
}

#[test]
fn special_output_paths_are_refused_and_left_as_they_were() {
    let f = Fixture::new();
    let d = f.d();
    let (refp, prior, ref_json, gauss) = (
        f.p("ref.ply"),
        f.p("prior.h5"),
        f.p("ref.json"),
        config("gaussian-prior.toml"),
    );
    let fifo = d.join("pipe.h5");
    mkfifo(&fifo);
    let fifo_json = d.join("pipe.json");
    mkfifo(&fifo_json);
    let folder = d.join("folder.h5");
    std::fs::create_dir(&folder).unwrap();
    let a_file = put(d, "a-file", b"keep me");
    let devnull = Path::new("/dev/null");
    for out in [&fifo, &folder, &devnull.to_path_buf()] {
        let o = s(out);
        // A model is written only to a `.h5` path: /dev/null is refused while parsing.
        let why = if out == devnull {
            "must end in .h5"
        } else {
            "not a regular file"
        };
        refused(
            &["prior", "--reference", &refp, "--config", &gauss, "-o", &o],
            &[&o, why],
            &[out],
        );
        refused(
            &[
                "posterior",
                &prior,
                "--landmarks",
                &ref_json,
                "--targets",
                &ref_json,
                "-o",
                &o,
            ],
            &[&o, why],
            &[out],
        );
    }
    // relabel wrote straight to its output, so a FIFO blocked it forever.
    for (out, why) in [
        (&fifo_json, "not a regular file"),
        (&folder, "a landmark file must end in"),
    ] {
        let o = s(out);
        refused(
            &["relabel", &ref_json, &o, "--ids", "a,b,c,d,e,f"],
            &[&o, why],
            &[out],
        );
    }
    // Output folders that are files or FIFOs.
    for out in [&a_file, &fifo] {
        let o = s(out);
        refused(&["sample", &prior, "-n", "2", "-o", &o], &[&o], &[out]);
        let r = f.register("targets", out.file_name().unwrap().to_str().unwrap(), &[]);
        assert!(!r.status.success());
        let err = text(&r.stderr);
        assert!(err.lines().last().unwrap().contains(&o), "{err}");
        assert_eq!(state(&a_file), "file [107, 101, 101, 112, 32, 109, 101]");
    }
    // eval writes into the registrations folder: a FIFO there is refused, not replaced.
    let r = f.register("targets", "reg", &[]);
    assert!(r.status.success(), "{}", text(&r.stderr));
    let eval_out = d.join("reg/eval-landmarks.json");
    mkfifo(&eval_out);
    refused(
        &[
            "eval",
            "landmarks",
            "--registrations",
            &f.p("reg"),
            "--targets",
            &f.p("targets"),
            "--reference-landmarks",
            &ref_json,
            "--prior",
            &prior,
        ],
        &[&s(&eval_out), "not a regular file"],
        &[&eval_out],
    );
    assert_no_partials(d);
}

/// Item 2: a closed stdout ends a command quietly (SIGPIPE, as other Unix tools), never with a
/// panic, and files are written before anything is printed.
#[test]
fn a_closed_stdout_never_panics_and_loses_no_file() {
    let f = Fixture::new();
    let r = f.register("targets", "reg", &[]);
    assert!(r.status.success(), "{}", text(&r.stderr));
    let many: Vec<Landmark> = (0..3000)
        .map(|i| Landmark {
            id: i.to_string(),
            point: [i as f64, 1.0, 2.0],
            noise: None,
        })
        .collect();
    let many_json = f.d().join("many.json");
    landmarks::write(&many_json, &many).unwrap();
    let (prior, ref_json) = (f.p("prior.h5"), f.p("ref.json"));
    let eval_json = f.d().join("reg/eval-landmarks.json");
    let relabelled = f.d().join("relabelled.json");
    let cases: Vec<(Vec<String>, Option<PathBuf>)> = vec![
        (vec!["info".into(), s(&many_json)], None),
        (vec!["info".into(), prior.clone()], None),
        (
            vec![
                "relabel".into(),
                ref_json.clone(),
                s(&relabelled),
                "--ids".into(),
                "a,b,c,d,e,f".into(),
            ],
            Some(relabelled.clone()),
        ),
        (
            vec![
                "sample".into(),
                prior.clone(),
                "-n".into(),
                "2".into(),
                "-o".into(),
                f.p("samples"),
            ],
            Some(f.d().join("samples/contact-sheet.png")),
        ),
        (
            vec![
                "prior".into(),
                "--reference".into(),
                f.p("ref.ply"),
                "--config".into(),
                config("gaussian-prior.toml"),
                "--rank".into(),
                "4".into(),
                "-o".into(),
                f.p("p4.h5"),
            ],
            Some(f.d().join("p4.h5")),
        ),
        (
            [
                "eval",
                "landmarks",
                "--registrations",
                &f.p("reg"),
                "--targets",
                &f.p("targets"),
                "--reference-landmarks",
                &ref_json,
                "--prior",
                &prior,
            ]
            .map(String::from)
            .to_vec(),
            Some(eval_json),
        ),
        (vec!["--help".into()], None),
    ];
    for (args, file) in cases {
        let mut child = facemorph()
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let o = child.wait_with_output().unwrap();
        let err = text(&o.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_ne!(o.status.code(), Some(101), "{args:?}: {err}");
        if let Some(p) = file {
            assert!(p.is_file(), "{args:?} lost {}", p.display());
        }
    }
}

/// Items 4, 5, 8 and 10 in one batch: failures make the exit non-zero with their reasons on the
/// console, a scan with degenerate triangles is repaired with a warning, a scan in metres is
/// warned about, and `--resume` redoes kept results that are damaged.
#[test]
fn register_repairs_scans_warns_on_units_and_resume_checks_what_it_keeps() {
    let f = Fixture::new();
    let d = f.d();
    // A scan with a repeated-vertex triangle and a zero-area one (three collinear extra vertices).
    let t = f.target("targets", "tdeg", |q| [q[0] - 1.0, q[1], q[2] + 0.5]);
    std::fs::remove_file(d.join("targets/tdeg.ply")).unwrap();
    let mut obj = String::new();
    for p in &t.positions {
        obj.push_str(&format!("v {} {} {}\n", p[0], p[1], p[2]));
    }
    obj.push_str("v 0 0 100\nv 1 0 100\nv 2 0 100\n");
    for tri in &t.triangles {
        obj.push_str(&format!("f {} {} {}\n", tri[0] + 1, tri[1] + 1, tri[2] + 1));
    }
    obj.push_str("f 1 1 2\nf 65 66 67\n");
    put(d, "targets/tdeg.obj", &obj);
    // One in metres.
    f.target("targets", "tm", |q| [q[0] * 1e-3, q[1] * 1e-3, q[2] * 1e-3]);
    // One with a NaN vertex: still refused.
    f.target("targets", "tnan", |q| q);
    let deg = std::fs::read_to_string(d.join("targets/tdeg.obj")).unwrap();
    let nan = deg.replacen(deg.lines().next().unwrap(), "v nan 0 0", 1);
    std::fs::remove_file(d.join("targets/tnan.ply")).unwrap();
    put(d, "targets/tnan.obj", nan);

    let o = f.register("targets", "reg", &[]);
    let err = text(&o.stderr);
    let out = text(&o.stdout);
    assert!(!err.contains("panicked"), "{err}");
    let status = |name: &str| -> String {
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.join("reg").join(name).join("report.json")).unwrap(),
        )
        .unwrap();
        v["status"].as_str().unwrap().to_string()
    };
    assert_eq!(status("t0"), "ok");
    assert_eq!(status("tdeg"), "ok", "{err}");
    assert_eq!(status("tnan"), "failed");
    let failed = ["t0", "tdeg", "tm", "tnan"]
        .iter()
        .filter(|n| status(n) != "ok")
        .count();
    let tdeg = s(&d.join("targets/tdeg.obj"));
    assert!(
        err.contains(&format!(
            "warning: tdeg: {tdeg}: dropped 2 degenerate triangles (zero area or a repeated vertex)"
        )),
        "{err}"
    );
    let tm = s(&d.join("targets/tm.ply"));
    assert!(
        err.lines()
            .any(|l| l.starts_with(&format!("warning: tm: {tm}: "))
                && l.contains("bounding-box diagonal")
                && l.contains("are the units mm?")),
        "{err}"
    );
    assert!(!err.contains("warning: t0:"), "{err}");
    let tnan = s(&d.join("targets/tnan.obj"));
    assert!(
        err.lines().any(|l| l.starts_with("tnan: failed: ")
            && l.contains(&tnan)
            && l.contains("non-finite")),
        "{err}"
    );
    // Item 4: non-zero exit, saying how many failed, in the last line.
    assert!(!o.status.success());
    assert_eq!(
        err.lines().last().unwrap(),
        format!("error: {failed} of 4 targets failed (reasons above and in their report.json)")
    );
    assert!(
        out.contains(&format!("{} registered, {failed} failed", 4 - failed)),
        "{out}"
    );

    // Damage two kept results the way a disk or a person might.
    let ply = d.join("reg/t0/registered.ply");
    let bytes = std::fs::read(&ply).unwrap();
    std::fs::write(&ply, &bytes[..bytes.len() / 2]).unwrap();
    std::fs::write(d.join("reg/tdeg/report.json"), "{\"status\": \"ok\"").unwrap();
    let o = f.register("targets", "reg", &["--resume"]);
    let err = text(&o.stderr);
    let out = text(&o.stdout);
    for (name, file) in [("t0", "registered.ply"), ("tdeg", "report.json")] {
        let p = s(&d.join("reg").join(name).join(file));
        assert!(
            err.lines().any(|l| l.starts_with(&format!(
                "warning: {name}: the kept result is not usable ({p}"
            )) && l.ends_with("registering it again")),
            "{name}: {err}"
        );
    }
    assert_eq!(status("t0"), "ok");
    assert_eq!(status("tdeg"), "ok");
    assert_eq!(
        TriangleMesh::read(&ply).unwrap().positions.len(),
        f.mesh.positions.len()
    );
    // Kept results count as what they were: ok ones as registered.
    assert!(
        out.contains(&format!("{} registered, {failed} failed", 4 - failed)),
        "{out}"
    );
    let row = |name: &str| {
        out.lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no row {name} in {out}"))
            .to_string()
    };
    assert!(
        !row("t0").contains("(kept)") && !row("tdeg").contains("(kept)"),
        "{out}"
    );
    assert!(row("tnan").contains("failed (kept)"), "{out}");
    // Nothing damaged: everything is kept, and counted as it was.
    let o = f.register("targets", "reg", &["--resume"]);
    let out = text(&o.stdout);
    assert!(
        !text(&o.stderr).contains("not usable"),
        "{}",
        text(&o.stderr)
    );
    for name in ["t0", "tdeg"] {
        let line = out
            .lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap();
        assert!(line.contains("ok (kept)"), "{out}");
    }
    assert!(
        out.contains(&format!("{} registered, {failed} failed", 4 - failed)),
        "{out}"
    );
    assert_no_partials(d);
}

/// Item 11: a manifest's header row or a byte-order mark does not become a target.
#[test]
fn manifest_headers_and_byte_order_marks_are_not_targets() {
    let f = Fixture::new();
    let d = f.d();
    put(
        d,
        "targets.csv",
        "\u{feff}mesh,landmarks\ntargets/t0.ply,targets/t0.json\n",
    );
    let o = f.register("targets.csv", "reg", &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(state(&d.join("reg")), "folder [\"t0\"]");
    // Without a header, a BOM before the first path is no part of it.
    put(d, "bom.csv", "\u{feff}targets/t0.ply,targets/t0.json\n");
    let o = f.register("bom.csv", "reg2", &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(state(&d.join("reg2")), "folder [\"t0\"]");
}

/// Items 7 and 8 in `posterior`: 2-D coordinates are an error naming the landmark; targets far
/// from the model or in metres are warned about.
#[test]
fn posterior_needs_3d_landmarks_and_warns_on_implausible_targets() {
    let f = Fixture::new();
    let d = f.d();
    let (prior, ref_json) = (f.p("prior.h5"), f.p("ref.json"));
    let out = d.join("post.h5");
    let flat = put(
        d,
        "flat.json",
        r#"[{"id": "v0", "coordinates": [1.0, 2.0]}, {"id": "v7", "coordinates": [3.0, 4.0, 5.0]}]"#,
    );
    let flat_csv = put(d, "flat.csv", "v0,1,2\nv7,3,4\n");
    for t in [&flat, &flat_csv] {
        let line = refused(
            &[
                "posterior",
                &prior,
                "--landmarks",
                &ref_json,
                "--targets",
                &s(t),
                "-o",
                &s(&out),
            ],
            &[&s(t), "landmark 'v0' has 2 coordinates", "3-D"],
            &[&out],
        );
        assert!(!line.contains("z = 0"), "{line}");
    }
    let refs = landmarks::read(&d.join("ref.json")).unwrap();
    let shifted = |name: &str, g: &dyn Fn([f64; 3]) -> [f64; 3]| {
        let l: Vec<Landmark> = refs
            .iter()
            .map(|l| Landmark {
                point: g(l.point),
                ..l.clone()
            })
            .collect();
        let p = d.join(name);
        landmarks::write(&p, &l).unwrap();
        p
    };
    let far = shifted("far.json", &|q| [q[0] + 1e6, q[1], q[2]]);
    let metres = shifted("metres.json", &|q| q.map(|c| c * 1e-3));
    let near = shifted("near.json", &|q| [q[0] + 2.0, q[1], q[2]]);
    for (t, warnings) in [
        (&far, &["from the model mean"][..]),
        (&metres, &["landmarks' bounding-box diagonal"][..]),
        (&near, &[][..]),
    ] {
        let o = run(&[
            "posterior",
            &prior,
            "--landmarks",
            &ref_json,
            "--targets",
            &s(t),
            "-o",
            &s(&out),
        ]);
        let err = text(&o.stderr);
        assert!(o.status.success(), "{err}");
        for l in err.lines() {
            assert!(
                l.starts_with(&format!("warning: {}: ", s(t))) && l.ends_with("are the units mm?"),
                "{l}"
            );
        }
        for w in warnings {
            assert!(err.lines().any(|l| l.contains(w)), "{w:?} not in {err}");
        }
        assert_eq!(err.is_empty(), warnings.is_empty(), "{err}");
    }
}

/// Item 8 (and 11) in `prepare-reference`: a size source in other units, or degenerate, is
/// refused outright, naming it, since the reference would be built at its size.
#[test]
fn prepare_reference_refuses_a_size_source_that_is_no_face_in_mm() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    let mesh = common::symmetric_grid(12, 80.0);
    mesh.write(&d.join("template.ply")).unwrap();
    let ids = facemorph::datasets::reference::james_to_ibug();
    // 68 template landmarks on vertices (iBUG order), and a "real face" in menpo's order.
    let mut ibug: Vec<[f64; 3]> = (0..68).map(|i| mesh.positions[(i * 2) % 144]).collect();
    // Outer eye corners 60 mm apart.
    ibug[36] = [-30.0, 20.0, 50.0];
    ibug[45] = [30.0, 20.0, 50.0];
    let template: Vec<Landmark> = ibug
        .iter()
        .enumerate()
        .map(|(i, &point)| Landmark {
            id: i.to_string(),
            point,
            noise: None,
        })
        .collect();
    landmarks::write(&d.join("template.json"), &template).unwrap();
    let size_from = |name: &str, g: &dyn Fn([f64; 3]) -> [f64; 3]| {
        let mut menpo = vec![[0.0; 3]; 68];
        for (k, &i) in ids.iter().enumerate() {
            menpo[i] = g(ibug[k]);
        }
        let l: Vec<Landmark> = menpo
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
    let out = d.join("reference");
    for (name, g, why) in [
        (
            "metres.json",
            &(|q: [f64; 3]| q.map(|c| c * 1e-3)) as &dyn Fn([f64; 3]) -> [f64; 3],
            "are the units mm?",
        ),
        (
            "huge.json",
            &|q: [f64; 3]| q.map(|c| c * 1e5),
            "are the units mm?",
        ),
        ("point.json", &|_| [1.0, 2.0, 3.0], "is 0.000 mm"),
    ] {
        let p = size_from(name, g);
        refused(
            &[
                "prepare-reference",
                "--template",
                &s(&d.join("template.ply")),
                "--landmarks",
                &s(&d.join("template.json")),
                "--size-from",
                &p,
                "-o",
                &s(&out),
            ],
            &[&p, "inter-ocular distance", why, "refused"],
            &[&out],
        );
    }
    // A good size source with an output folder that is a file: the file is named and kept.
    let good = size_from("good.json", &|q| q);
    let a_file = put(d, "a-file", "keep");
    refused(
        &[
            "prepare-reference",
            "--template",
            &s(&d.join("template.ply")),
            "--landmarks",
            &s(&d.join("template.json")),
            "--size-from",
            &good,
            "-o",
            &s(&a_file),
        ],
        &[&s(&a_file)],
        &[&a_file],
    );
    assert_no_partials(d);
}

/// Item 9: a concave polygon is ear-clipped (the L has area 75, its fan 100); a convex quad
/// is the fan it always was.
#[test]
fn concave_obj_polygons_are_triangulated_inside_their_outline() {
    let d = tempfile::tempdir().unwrap();
    let l = put(
        d.path(),
        "l.obj",
        "v 10 0 0\nv 10 5 0\nv 5 5 0\nv 5 10 0\nv 0 10 0\nv 0 0 0\nf 1 2 3 4 5 6\n",
    );
    let m = TriangleMesh::read(&l).unwrap();
    assert_eq!(m.triangles.len(), 4);
    assert!((m.area() - 75.0).abs() < 1e-9, "area {}", m.area());
    for n in m.vertex_normals() {
        assert!(n[2] > 0.99, "a triangle folds over: {:?}", m.triangles);
    }
    let info = text(&run(&["info", &s(&l)]).stdout);
    assert!(info.contains("area 75.0"), "{info}");
    // The same L as a PLY polygon.
    let ply = put(
        d.path(),
        "l.ply",
        "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\n\
         property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
         10 0 0\n10 5 0\n5 5 0\n5 10 0\n0 10 0\n0 0 0\n6 0 1 2 3 4 5\n",
    );
    assert!((TriangleMesh::read(&ply).unwrap().area() - 75.0).abs() < 1e-9);
    let quad = put(
        d.path(),
        "q.obj",
        "v 0 0 0\nv 2 0 0\nv 2 1 0\nv 0 1 0\nf 1 2 3 4\n",
    );
    let q = TriangleMesh::read(&quad).unwrap();
    assert_eq!(q.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    assert!((q.area() - 2.0).abs() < 1e-12);
}

/// Items 11 and 12 on the GPU path: `--backend gpu` without a Vulkan driver is one clear error
/// line (not "running the CPU twins instead" and then a failure), and no run leaves a
/// `facemorph-xdg-*` folder in the temporary folder.
#[test]
fn gpu_without_a_driver_is_one_line_and_no_run_leaves_a_runtime_folder() {
    let f = Fixture::new();
    let tmp = tempfile::tempdir().unwrap();
    let out = f.d().join("gpu.h5");
    let args = [
        "prior",
        "--reference",
        &f.p("ref.ply"),
        "--config",
        &config("gaussian-prior.toml"),
        "--rank",
        "4",
        "--backend",
        "gpu",
        "-o",
        &s(&out),
    ];
    let no_driver = |c: &mut Command| {
        c.env_remove("FACEMORPH_BACKEND")
            .env_remove("XDG_RUNTIME_DIR")
            .env_remove("WGPU_BACKEND")
            .env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
            .env("VK_DRIVER_FILES", "/nonexistent/icd.json")
            .env("TMPDIR", tmp.path());
    };
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_facemorph"));
    no_driver(&mut cmd);
    let o = cmd.args(args).output().unwrap();
    let err = text(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(!err.contains("CPU twins"), "{err}");
    let ours: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("error") || l.starts_with("warning"))
        .collect();
    assert_eq!(ours.len(), 1, "{err}");
    assert!(ours[0].contains("no usable GPU device"), "{err}");
    assert!(!out.exists());
    // The automatic backend falls back with one warning and succeeds.
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_facemorph"));
    no_driver(&mut cmd);
    let auto: Vec<&str> = args
        .iter()
        .map(|a| if *a == "gpu" { "auto" } else { a })
        .collect();
    let o = cmd.args(&auto).output().unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("running the CPU twins instead"));
    // And with whatever device this machine has, the same command leaves no runtime folder.
    let o = Command::new(env!("CARGO_BIN_EXE_facemorph"))
        .env_remove("XDG_RUNTIME_DIR")
        .env("TMPDIR", tmp.path())
        .args(&auto)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let left: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with("facemorph-xdg"))
        .collect();
    assert!(left.is_empty(), "left in the temporary folder: {left:?}");
    // An unknown FACEMORPH_BACKEND is named in a warning, not silently ignored.
    let o = Command::new(env!("CARGO_BIN_EXE_facemorph"))
        .env("FACEMORPH_BACKEND", "quantum")
        .env("TMPDIR", tmp.path())
        .args(&auto)
        .output()
        .unwrap();
    assert!(
        text(&o.stderr).contains("FACEMORPH_BACKEND=\"quantum\""),
        "{}",
        text(&o.stderr)
    );
}

/// The later commands over the same corpus: `build-model` (a broken registration or reference),
/// `fit` (a broken model, landmark file or photo) and `expression-fields` (a broken rig mesh).
#[test]
fn model_building_and_fitting_refuse_the_corpus() {
    let f = Fixture::new();
    let d = f.d();
    let (meshes, lms, models) = (bad_meshes(d), bad_landmarks(d), bad_models(d));
    let ok_reg = f.register("targets", "reg", &[]);
    assert!(ok_reg.status.success(), "{}", text(&ok_reg.stderr));
    let (refp, prior, ref_json) = (f.p("ref.ply"), f.p("prior.h5"), f.p("ref.json"));
    let good_reg = d.join("reg/t0/registered.ply");
    let model_out = d.join("model.h5");
    let fit_out = d.join("fit");

    // A photo and 2-D landmarks (the fixture's landmark ids) that a fit would accept.
    let photo = d.join("photo.png");
    image::RgbImage::from_pixel(96, 96, image::Rgb([120, 100, 90]))
        .save(&photo)
        .unwrap();
    let photo_lms = put(
        d,
        "photo.tlms",
        GRID_LANDMARKS
            .iter()
            .enumerate()
            .map(|(i, v)| format!("v{v} 1 {} {}\n", 30 + 6 * i, 40 + 3 * i))
            .collect::<String>(),
    );
    let (photo, photo_lms) = (s(&photo), s(&photo_lms));
    let fit = |model: &str, image: &str, landmarks: &str, needles: &[&str]| {
        refused(
            &[
                "fit",
                "--model",
                model,
                "--image",
                image,
                "--landmarks",
                landmarks,
                "-o",
                &s(&fit_out),
            ],
            needles,
            &[&fit_out],
        );
    };

    for (m, why) in &meshes {
        let m = s(m);
        if m.ends_with(".ply") && !m.ends_with("missing.ply") {
            // One good registration and one broken one.
            let regs = d.join(format!(
                "regs-{}",
                Path::new(&m).file_stem().unwrap().display()
            ));
            std::fs::create_dir_all(regs.join("a")).unwrap();
            std::fs::create_dir_all(regs.join("b")).unwrap();
            std::fs::copy(&good_reg, regs.join("a/registered.ply")).unwrap();
            std::fs::copy(&m, regs.join("b/registered.ply")).unwrap();
            let broken = s(&regs.join("b/registered.ply"));
            refused(
                &[
                    "build-model",
                    "--registrations",
                    &s(&regs),
                    "-o",
                    &s(&model_out),
                ],
                &[&broken, why],
                &[&model_out],
            );
        }
        refused(
            &[
                "build-model",
                "--registrations",
                &f.p("reg"),
                "--reference",
                &m,
                "-o",
                &s(&model_out),
            ],
            &[&m, why],
            &[&model_out],
        );
        refused(
            &[
                "expression-fields",
                "--prior",
                &prior,
                "--reference-landmarks",
                &ref_json,
                "--neutral",
                &m,
                "--landmarks",
                &ref_json,
                "--expressions",
                &f.p("targets"),
                "-o",
                &s(&model_out),
            ],
            &[&m, why],
            &[&model_out],
        );
    }
    for (m, why) in &models {
        let m = s(m);
        fit(&m, &photo, &photo_lms, &[&m, why]);
    }
    for (l, why) in &lms {
        let l = s(l);
        // Two coordinates are what a photo's landmarks have.
        if !l.ends_with("flat.json") {
            fit(&prior, &photo, &l, &[&l, why]);
        }
    }
    for (p, why) in [
        (put(d, "empty.png", b""), ""),
        (put(d, "text.png", b"v 1 2 3\n"), "image"),
        (d.join("missing.png"), "No such file"),
    ] {
        let p = s(&p);
        fit(&prior, &p, &photo_lms, &[&p, why]);
    }
    let _ = refp;
    assert_no_partials(d);
}
