//! statismo HDF5 files: exact round trips, the layout as h5py and h5dump see it (the reference is
//! `shared/reference/statismo-layout.md`), other writers' types, and broken files.

mod common;

use facemorph::statismo::{self, ModelInfo, StatismoModel};
use std::path::{Path, PathBuf};
use std::process::Command;

/// xorshift64*: deterministic values without a dev-dependency.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    /// Uniform in [-1, 1).
    fn signed(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

const BUILD_TIME: &str = "Mon Apr 13 14:08:29 CET 2015"; // 28 characters: |S29 as in Basel's file

fn random_model(n: usize, rank: usize, seed: u64) -> StatismoModel {
    let mut rng = Rng(seed);
    let points: Vec<[f32; 3]> = (0..n)
        .map(|_| [0; 3].map(|_: i32| (100.0 * rng.signed()) as f32))
        .collect();
    let mut mean: Vec<f32> = points
        .iter()
        .flatten()
        .map(|&p| p + rng.signed() as f32)
        .collect();
    // Values a lossy path would change: the sign of zero and a subnormal.
    mean[0] = -0.0;
    mean[1] = 1e-40;
    let len = 3 * n;
    let mut columns: Vec<Vec<f64>> = Vec::new();
    while columns.len() < rank {
        let mut v: Vec<f64> = (0..len).map(|_| rng.signed()).collect();
        for c in &columns {
            let d: f64 = v.iter().zip(c).map(|(a, b)| a * b).sum();
            v.iter_mut().zip(c).for_each(|(a, b)| *a -= d * b);
        }
        let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        columns.push(v.into_iter().map(|a| a / norm).collect());
    }
    let basis = columns.iter().flatten().map(|&a| a as f32).collect();
    let variance = (0..rank)
        .map(|i| (50.0 / (i + 1) as f64 * (1.0 + 0.1 * rng.signed())) as f32)
        .collect();
    let cells = (0..2 * n)
        .map(|_| loop {
            let c = [0; 3].map(|_: i32| rng.below(n) as u32);
            if c[0] != c[1] && c[1] != c[2] && c[0] != c[2] {
                break c;
            }
        })
        .collect();
    StatismoModel {
        mean,
        basis,
        rank,
        variance,
        noise_variance: 0.25,
        points,
        cells,
        info: ModelInfo {
            build_time: BUILD_TIME.into(),
            builder_name: "facemorph statismo_io test".into(),
            parameters: vec![
                (
                    "kernel".into(),
                    "[[levels]]\nspacing = 64.0\nscale = 128.0\n".into(),
                ),
                ("rank".into(), rank.to_string()),
            ],
        },
    }
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn assert_bitwise_equal(a: &StatismoModel, b: &StatismoModel) {
    assert_eq!(a, b);
    assert_eq!(bits(&a.mean), bits(&b.mean));
    assert_eq!(bits(&a.basis), bits(&b.basis));
    assert_eq!(bits(&a.variance), bits(&b.variance));
    assert_eq!(a.noise_variance.to_bits(), b.noise_variance.to_bits());
    assert_eq!(bits(a.points.as_flattened()), bits(b.points.as_flattened()));
}

fn written(dir: &Path, name: &str, m: &StatismoModel) -> PathBuf {
    let path = dir.join(name);
    statismo::write(&path, m).unwrap();
    path
}

/// Replaces the dataset at `at` (relative to the root) with one of the given type and shape.
fn replace<T: hdf5::H5Type>(path: &Path, at: &str, shape: impl Into<hdf5::Extents>, data: &[T]) {
    let file = open_rw(path);
    if file.link_exists(at) {
        file.unlink(at).unwrap();
    }
    let (parent, name) = at.rsplit_once('/').unwrap_or(("", at));
    let group = file
        .group(if parent.is_empty() { "/" } else { parent })
        .unwrap();
    let ds = group.new_dataset::<T>().shape(shape).create(name).unwrap();
    ds.write_raw(data).unwrap();
}

fn unlink(path: &Path, at: &str) {
    open_rw(path).unlink(at).unwrap();
}

/// Without HDF5's file lock, which the h5py and h5dump processes other tests start would inherit
/// (see `statismo::create_file`).
fn open_rw(path: &Path) -> hdf5::File {
    hdf5::File::with_options()
        .with_fapl(|p| p.file_locking(false))
        .open_rw(path)
        .unwrap()
}

fn row_major_basis(m: &StatismoModel) -> Vec<f32> {
    let len = 3 * m.points.len();
    (0..len * m.rank)
        .map(|k| m.basis[(k % m.rank) * len + k / m.rank])
        .collect()
}

#[test]
fn round_trip_is_bitwise_exact() {
    let dir = tempfile::tempdir().unwrap();
    let m = random_model(50, 5, 1);
    let path = written(dir.path(), "model.h5", &m);
    assert_bitwise_equal(&statismo::read(&path).unwrap(), &m);

    let mut bare = random_model(7, 1, 2);
    bare.info = ModelInfo::default();
    bare.noise_variance = 0.0;
    bare.cells.clear();
    let path = written(dir.path(), "bare.h5", &bare);
    assert_bitwise_equal(&statismo::read(&path).unwrap(), &bare);
}

#[test]
fn rank_zero_models_are_refused_on_write_and_on_read() {
    let dir = tempfile::tempdir().unwrap();
    let mut m = random_model(10, 0, 3);
    m.info.parameters.clear();
    let path = dir.path().join("mean_only.h5");
    let err = statismo::write(&path, &m).unwrap_err().to_string();
    assert_eq!(
        err,
        format!("{}: model has rank 0 (no basis functions)", path.display())
    );
    assert!(!path.exists());
    let file = statismo::create_file(&path).unwrap();
    let err = statismo::write_in_group(&file, "shape", &m).unwrap_err();
    assert!(err.to_string().contains("rank 0"), "{err}");
    drop(file);

    // Such files come from other writers, and from facemorph before it refused them.
    let one = random_model(10, 1, 3);
    let path = written(dir.path(), "rank0.h5", &one);
    replace(&path, "model/pcaBasis", (30, 0), &[] as &[f32]);
    replace(&path, "model/pcaVariance", 0, &[] as &[f32]);
    let err = statismo::read(&path).unwrap_err().to_string();
    assert_eq!(
        err,
        format!("{}: model has rank 0 (no basis functions)", path.display())
    );
    // `facemorph info` still lists it, and says why nothing else will use it.
    let text = statismo::describe(&path).unwrap();
    assert!(text.contains("rank r = 0"), "{text}");
    assert!(
        text.contains("model has rank 0 (no basis functions)"),
        "{text}"
    );

    let bfm = dir.path().join("bfm_rank0.h5");
    {
        let file = statismo::create_file(&bfm).unwrap();
        statismo::write_in_group(&file, "shape", &one).unwrap();
        statismo::write_in_group(&file, "expression", &one).unwrap();
    }
    replace(&bfm, "expression/model/pcaBasis", (30, 0), &[] as &[f32]);
    replace(&bfm, "expression/model/pcaVariance", 0, &[] as &[f32]);
    let file = statismo::open_file(&bfm).unwrap();
    statismo::read_from_group(&file, "shape", &bfm).unwrap();
    let err = statismo::read_from_group(&file, "expression", &bfm).unwrap_err();
    assert_eq!(
        err.to_string(),
        format!(
            "{}: /expression: model has rank 0 (no basis functions)",
            bfm.display()
        )
    );
}

#[test]
fn parameters_keep_utf8_and_read_back_sorted_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let mut m = random_model(12, 2, 4);
    m.info.parameters = vec![
        ("zeta".into(), "σ² = 3 mm²".into()),
        ("alpha".into(), String::new()),
        ("mid".into(), "x".repeat(10_000)),
        // Text that looks like the writer's escapes comes back as it was.
        ("escapes".into(), r"\u{3c3} \u{5c} C:\faces\u{".into()),
    ];
    m.info.builder_name = "Gerig & Lüthi".into();
    let path = written(dir.path(), "params.h5", &m);
    let back = statismo::read(&path).unwrap();
    let mut sorted = m.info.parameters.clone();
    sorted.sort();
    assert_eq!(back.info.parameters, sorted);
    assert_eq!(back.info.builder_name, m.info.builder_name);
}

#[test]
fn every_string_in_the_file_is_ascii() {
    let dir = tempfile::tempdir().unwrap();
    let mut m = random_model(12, 2, 4);
    m.info.parameters = vec![
        ("kernel".into(), "w[mâchoire]·bspline3(level=-2)".into()),
        ("sigma σ".into(), "σ² = 3 mm², 😀".into()),
    ];
    m.info.builder_name = "Gerig & Lüthi".into();
    m.info.build_time = "13 avril 2015, 14 h 08 — CET".into();
    let path = written(dir.path(), "utf8.h5", &m);
    let Some((seen, bad)) = common::non_ascii_strings(&path) else {
        return;
    };
    // 4 representer attributes, 3 modelinfo strings, 2 parameters.
    assert_eq!(seen, 9);
    assert!(bad.is_empty(), "{bad:#?}");
    assert_eq!(statismo::read(&path).unwrap().info, m.info);
}

#[test]
fn groups_round_trip_and_share_the_root_version() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bfm_like.h5");
    let shape = random_model(30, 4, 5);
    let mut color = random_model(30, 3, 6);
    color.points = shape.points.clone();
    color.cells = shape.cells.clone();
    {
        let file = statismo::create_file(&path).unwrap();
        statismo::write_in_group(&file, "shape", &shape).unwrap();
        statismo::write_in_group(&file, "/color/", &color).unwrap();
    }
    let file = statismo::open_file(&path).unwrap();
    assert_bitwise_equal(
        &statismo::read_from_group(&file, "shape", &path).unwrap(),
        &shape,
    );
    assert_bitwise_equal(
        &statismo::read_from_group(&file, "/color", &path).unwrap(),
        &color,
    );
    assert!(file.link_exists("version"));
    assert!(!file.group("shape").unwrap().link_exists("version"));
    let err = statismo::read_from_group(&file, "expression", &path).unwrap_err();
    assert!(
        err.to_string().contains("/expression: no such group"),
        "{err}"
    );
    let err = statismo::read(&path).unwrap_err();
    assert!(err.to_string().contains("/model: missing"), "{err}");
}

#[test]
fn float64_and_int64_datasets_are_converted() {
    let dir = tempfile::tempdir().unwrap();
    let m = random_model(20, 3, 7);
    let path = written(dir.path(), "doubles.h5", &m);
    let wide = |v: &[f32]| v.iter().map(|&x| x as f64).collect::<Vec<f64>>();
    let len = 3 * m.points.len();
    replace(&path, "model/mean", len, &wide(&m.mean));
    replace(
        &path,
        "model/pcaBasis",
        (len, m.rank),
        &wide(&row_major_basis(&m)),
    );
    replace(&path, "model/pcaVariance", m.rank, &wide(&m.variance));
    replace(&path, "model/noiseVariance", 1, &[m.noise_variance as f64]);
    let n = m.points.len();
    let coords: Vec<f64> = (0..3 * n).map(|k| m.points[k % n][k / n] as f64).collect();
    replace(&path, "representer/points", (3, n), &coords);
    let t = m.cells.len();
    let cells: Vec<i64> = (0..3 * t).map(|k| m.cells[k % t][k / t] as i64).collect();
    replace(&path, "representer/cells", (3, t), &cells);
    // Other writers leave out provenance and, before 0.9, the version.
    unlink(&path, "modelinfo");
    unlink(&path, "version");
    let back = statismo::read(&path).unwrap();
    let expected = StatismoModel {
        info: ModelInfo::default(),
        ..m
    };
    assert_bitwise_equal(&back, &expected);
}

#[test]
fn version_0_8_basis_is_rescaled_to_orthonormal() {
    let dir = tempfile::tempdir().unwrap();
    let m = random_model(20, 3, 8);
    let path = written(dir.path(), "v08.h5", &m);
    let len = 3 * m.points.len();
    let scaled: Vec<f32> = row_major_basis(&m)
        .iter()
        .enumerate()
        .map(|(k, &x)| x * m.variance[k % m.rank].sqrt())
        .collect();
    replace(&path, "model/pcaBasis", (len, m.rank), &scaled);
    replace(&path, "version/minorVersion", (), &[8i32]);
    let back = statismo::read(&path).unwrap();
    for (a, b) in back.basis.iter().zip(&m.basis) {
        assert!((a - b).abs() < 1e-6, "{a} vs {b}");
    }

    replace(&path, "version/minorVersion", (), &[7i32]);
    let err = statismo::read(&path).unwrap_err().to_string();
    assert!(err.contains("unsupported statismo version 0.7"), "{err}");
}

fn h5py_available() -> bool {
    Path::new("/usr/bin/python3").exists()
        && Command::new("/usr/bin/python3")
            .args(["-c", "import h5py"])
            .status()
            .is_ok_and(|s| s.success())
}

const LAYOUT_SCRIPT: &str = r#"
import sys, h5py
from h5py import h5t
f = h5py.File(sys.argv[1], 'r')
def text(t):
    return ' strpad=%s cset=%s' % (
        {h5t.STR_NULLTERM: 'nullterm', h5t.STR_NULLPAD: 'nullpad'}.get(t.get_strpad(), '?'),
        {h5t.CSET_ASCII: 'ascii', h5t.CSET_UTF8: 'utf8'}.get(t.get_cset(), '?'))
def show(name, obj):
    if isinstance(obj, h5py.Group):
        print('/%s/' % name)
    else:
        t = obj.id.get_type()
        line = '/%s %s %s layout=%s compression=%s' % (name, obj.dtype.str, obj.shape,
            'contiguous' if obj.id.get_create_plist().get_layout() == h5py.h5d.CONTIGUOUS else 'other',
            obj.compression)
        if t.get_class() == h5t.STRING:
            line += text(t) + ' ' + repr(obj[0])
        elif obj.shape == ():
            line += ' ' + repr(obj[()])
        print(line)
    for a in obj.attrs:
        aid = obj.attrs.get_id(a)
        print('  @%s %s %s %r%s' % (a, aid.dtype.str, aid.shape, obj.attrs[a], text(aid.get_type())))
f.visititems(show)
"#;

#[test]
fn layout_matches_statismo() {
    if !h5py_available() {
        eprintln!("note: /usr/bin/python3 with h5py is missing; layout check skipped");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = random_model(50, 5, 9);
    let path = written(dir.path(), "layout.h5", &m);
    let out = Command::new("/usr/bin/python3")
        .args(["-c", LAYOUT_SCRIPT])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = String::from_utf8(out.stdout).unwrap();
    println!("{got}");
    let expected = r#"/model/
/model/mean <f4 (150,) layout=contiguous compression=None
/model/noiseVariance <f4 (1,) layout=contiguous compression=None
/model/pcaBasis <f4 (150, 5) layout=contiguous compression=None
/model/pcaVariance <f4 (5,) layout=contiguous compression=None
/modelinfo/
/modelinfo/build-time |S29 (1,) layout=contiguous compression=None strpad=nullterm cset=ascii b'Mon Apr 13 14:08:29 CET 2015'
/modelinfo/modelBuilder-0/
/modelinfo/modelBuilder-0/buildTime |S29 (1,) layout=contiguous compression=None strpad=nullterm cset=ascii b'Mon Apr 13 14:08:29 CET 2015'
/modelinfo/modelBuilder-0/builderName |S27 (1,) layout=contiguous compression=None strpad=nullterm cset=ascii b'facemorph statismo_io test'
/modelinfo/modelBuilder-0/dataInfo/
/modelinfo/modelBuilder-0/parameters/
/modelinfo/modelBuilder-0/parameters/kernel |S41 (1,) layout=contiguous compression=None strpad=nullterm cset=ascii b'[[levels]]\nspacing = 64.0\nscale = 128.0\n'
/modelinfo/modelBuilder-0/parameters/rank |S2 (1,) layout=contiguous compression=None strpad=nullterm cset=ascii b'5'
/representer/
  @datasetType |S13 (1,) array([b'POLYGON_MESH'], dtype='|S13') strpad=nullterm cset=ascii
  @name |S27 (1,) array([b'itkStandardMeshRepresenter'], dtype='|S27') strpad=nullterm cset=ascii
  @version/majorVersion |S2 (1,) array([b'0'], dtype='|S2') strpad=nullterm cset=ascii
  @version/minorVersion |S2 (1,) array([b'9'], dtype='|S2') strpad=nullterm cset=ascii
/representer/cells <i4 (3, 100) layout=contiguous compression=None
/representer/points <f4 (3, 50) layout=contiguous compression=None
/version/
/version/majorVersion <i4 () layout=contiguous compression=None 0
/version/minorVersion <i4 () layout=contiguous compression=None 9
"#;
    assert_eq!(got, expected);
}

#[test]
fn h5dump_reads_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = written(dir.path(), "dump.h5", &random_model(8, 2, 10));
    let Ok(out) = Command::new("h5dump").arg("-H").arg(&path).output() else {
        eprintln!("note: h5dump is missing; check skipped");
        return;
    };
    let text = String::from_utf8_lossy(&out.stdout);
    let errors = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{text}{errors}");
    assert!(
        text.contains(r#"ATTRIBUTE "version/majorVersion""#),
        "{text}"
    );
    assert!(text.contains("STRPAD H5T_STR_NULLTERM"), "{text}");
    assert!(!text.contains("H5T_STR_NULLPAD"), "{text}");
}

fn assert_fails(path: &Path, needle: &str) {
    let err = statismo::read(path)
        .expect_err("a broken file must not read")
        .to_string();
    assert!(
        err.contains(&path.display().to_string()),
        "error does not name the file: {err}"
    );
    assert!(err.contains(needle), "expected {needle:?} in: {err}");
    println!("{err}");
}

#[test]
fn unreadable_files_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();

    assert_fails(&d.join("absent.h5"), "cannot read");
    assert_fails(d, "directory");

    let empty = d.join("empty.h5");
    std::fs::write(&empty, b"").unwrap();
    assert_fails(&empty, "empty file");

    let mut rng = Rng(11);
    let noise = d.join("noise.h5");
    let bytes: Vec<u8> = (0..4096).map(|_| rng.next_u64() as u8).collect();
    std::fs::write(&noise, bytes).unwrap();
    assert_fails(&noise, "not a readable HDF5 file");

    let text = d.join("text.h5");
    std::fs::write(&text, "v 1 2 3\n").unwrap();
    assert_fails(&text, "not a readable HDF5 file");

    let good = written(d, "good.h5", &random_model(50, 5, 12));
    let all = std::fs::read(&good).unwrap();
    let truncated = d.join("truncated.h5");
    std::fs::write(&truncated, &all[..all.len() / 2]).unwrap();
    assert_fails(&truncated, "");
    // Only the superblock: HDF5 notices the missing end before anything else.
    let header = d.join("header.h5");
    std::fs::write(&header, &all[..64]).unwrap();
    assert_fails(&header, "HDF5");
}

#[test]
fn corrupted_bytes_never_panic() {
    // Flipped bytes anywhere: in metadata they must give an error, not a panic or an abort from
    // allocating for a garbage shape; in raw data they may go unnoticed (statismo files carry
    // no checksums). libhdf5 1.10.8 itself segfaults on a few such files (so does h5dump), so
    // this is a fixed, checked sample rather than open-ended fuzzing.
    let dir = tempfile::tempdir().unwrap();
    let good = written(dir.path(), "good.h5", &random_model(50, 5, 17));
    let bytes = std::fs::read(&good).unwrap();
    let bad = dir.path().join("bad.h5");
    let mut rng = Rng(18);
    let mut failed = 0;
    for _ in 0..300 {
        let mut b = bytes.clone();
        for _ in 0..1 + rng.below(8) {
            let at = rng.below(b.len());
            b[at] = rng.next_u64() as u8;
        }
        std::fs::write(&bad, &b).unwrap();
        if let Err(e) = statismo::read(&bad) {
            assert!(e.to_string().contains(&bad.display().to_string()), "{e}");
            failed += 1;
        }
    }
    assert!(failed > 0);
}

#[test]
fn malformed_models_are_errors_naming_file_and_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let m = random_model(50, 5, 13);
    let len = 3 * m.points.len();
    let fresh = |name: &str| written(dir.path(), name, &m);

    let p = fresh("no_basis.h5");
    unlink(&p, "model/pcaBasis");
    assert_fails(&p, "/model/pcaBasis: missing");

    let p = fresh("no_cells.h5");
    unlink(&p, "representer/cells");
    assert_fails(&p, "/representer/cells: missing");

    let p = fresh("basis_rows.h5");
    replace(
        &p,
        "model/pcaBasis",
        (len - 3, 5),
        &vec![0f32; (len - 3) * 5],
    );
    assert_fails(
        &p,
        "/model/pcaBasis: shape (147, 5), expected (3N, r) = (150, 5)",
    );

    let p = fresh("variance_len.h5");
    replace(&p, "model/pcaVariance", 4, &[1f32; 4]);
    assert_fails(
        &p,
        "/model/pcaBasis: 5 columns but pcaVariance has 4 values",
    );

    let p = fresh("mean_len.h5");
    replace(&p, "model/mean", len + 1, &vec![0f32; len + 1]);
    assert_fails(&p, "/model/mean: shape (151,), expected (3N,) = (150,)");

    let p = fresh("points_rows.h5");
    replace(&p, "representer/points", (50, 3), &vec![0f32; 150]);
    assert_fails(&p, "/representer/points: shape (50, 3), expected (3, N)");

    let p = fresh("quads.h5");
    replace(&p, "representer/cells", (4, 10), &[0i32; 40]);
    assert_fails(&p, "/representer/cells: shape (4, 10), expected (3, M)");

    let p = fresh("cell_index.h5");
    let mut cells = vec![0i32; 3 * m.cells.len()];
    cells[7] = 50;
    replace(&p, "representer/cells", (3, m.cells.len()), &cells);
    assert_fails(
        &p,
        "/representer/cells: triangle 7 [50, 0, 0] indexes outside the 50 points",
    );

    let p = fresh("float_cells.h5");
    replace(&p, "representer/cells", (3, 2), &[0f32; 6]);
    assert_fails(&p, "/representer/cells: expected integers, found float32");

    let p = fresh("nan_mean.h5");
    let mut mean = m.mean.clone();
    mean[3] = f32::NAN;
    replace(&p, "model/mean", len, &mean);
    assert_fails(&p, "/model/mean: value 3 is NaN");

    let p = fresh("inf_basis.h5");
    let mut basis = row_major_basis(&m);
    basis[5 * 10 + 2] = f32::INFINITY;
    replace(&p, "model/pcaBasis", (len, 5), &basis);
    assert_fails(&p, "/model/pcaBasis: value at row 10, column 2 is inf");

    let p = fresh("huge_double.h5");
    let mut mean = m.mean.iter().map(|&x| x as f64).collect::<Vec<_>>();
    mean[0] = 1e300;
    replace(&p, "model/mean", len, &mean);
    assert_fails(&p, "/model/mean: value 0 is inf");

    let p = fresh("negative_variance.h5");
    replace(&p, "model/pcaVariance", 5, &[3.0f32, 2.0, -1.0, 0.5, 0.1]);
    assert_fails(&p, "/model/pcaVariance: variance 2 is negative");

    let p = fresh("negative_noise.h5");
    replace(&p, "model/noiseVariance", 1, &[-0.5f32]);
    assert_fails(&p, "/model/noiseVariance: negative");

    let p = fresh("string_mean.h5");
    unlink(&p, "model/mean");
    {
        let file = open_rw(&p);
        let s: hdf5::types::VarLenUnicode = "not numbers".parse().unwrap();
        file.group("model")
            .unwrap()
            .new_dataset::<hdf5::types::VarLenUnicode>()
            .shape(len)
            .create("mean")
            .unwrap()
            .write_raw(&vec![s; len])
            .unwrap();
    }
    assert_fails(&p, "/model/mean: expected numbers");

    let p = fresh("group_for_dataset.h5");
    unlink(&p, "model/noiseVariance");
    open_rw(&p).create_group("model/noiseVariance").unwrap();
    assert_fails(&p, "/model/noiseVariance: not a dataset");
}

#[test]
fn write_refuses_inconsistent_models_and_keeps_the_old_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.h5");
    let good = random_model(10, 2, 14);
    let cases: Vec<(StatismoModel, &str)> = vec![
        (
            StatismoModel {
                basis: vec![0.0; 5],
                ..good.clone()
            },
            "basis has 5 values",
        ),
        (
            StatismoModel {
                variance: vec![1.0],
                ..good.clone()
            },
            "1 variances for rank 2",
        ),
        (
            StatismoModel {
                cells: vec![[0, 1, 10]],
                ..good.clone()
            },
            "indexes past the 10 points",
        ),
        (
            StatismoModel {
                noise_variance: f32::NAN,
                ..good.clone()
            },
            "noise variance",
        ),
        (
            StatismoModel {
                info: ModelInfo {
                    parameters: vec![("a/b".into(), "x".into())],
                    ..ModelInfo::default()
                },
                ..good.clone()
            },
            "cannot name an HDF5 dataset",
        ),
    ];
    for (m, needle) in &cases {
        let err = statismo::write(&path, m).unwrap_err().to_string();
        assert!(err.contains(&path.display().to_string()), "{err}");
        assert!(err.contains(needle), "expected {needle:?} in: {err}");
        assert!(!path.exists());
    }
    // A refused write leaves the file that was there, and a good one leaves nothing beside it.
    statismo::write(&path, &good).unwrap();
    statismo::write(&path, &cases[0].0).unwrap_err();
    assert_eq!(statismo::read(&path).unwrap(), good);
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["bad.h5"]);
    // Like every output, a missing folder is created; a path below a file cannot be.
    statismo::write(&dir.path().join("new_dir").join("m.h5"), &good).unwrap();
    let unwritable = path.join("m.h5");
    let err = statismo::write(&unwritable, &good).unwrap_err().to_string();
    assert!(err.contains(&unwritable.display().to_string()), "{err}");
}

#[test]
fn describe_lists_layout_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let m = random_model(50, 5, 15);
    let path = written(dir.path(), "describe.h5", &m);
    let text = statismo::describe(&path).unwrap();
    println!("{text}");
    let total: f64 = m.variance.iter().map(|&v| v as f64).sum();
    for needle in [
        "/model/pcaBasis  (150, 5)  float32",
        "/representer/cells  (3, 100)  int32",
        "/representer @version/majorVersion  (1,)  ascii string[2]  \"0\"",
        "/version/minorVersion  ()  int32  9",
        "/model/noiseVariance  (1,)  float32  0.25",
        "/modelinfo/build-time  (1,)  ascii string[29]  \"Mon Apr 13 14:08:29 CET 2015\"",
        "model at / (statismo 0.9)",
        "N = 50 points, M = 100 triangles, rank r = 5",
        &format!("total variance {total:.6e}"),
        "builder: facemorph statismo_io test",
        "parameter rank = 5",
        "parameter kernel = [[levels]]",
        "      spacing = 64.0",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in:\n{text}");
    }

    let bfm = dir.path().join("groups.h5");
    {
        let file = statismo::create_file(&bfm).unwrap();
        statismo::write_in_group(&file, "shape", &m).unwrap();
        statismo::write_in_group(&file, "expression", &random_model(50, 2, 16)).unwrap();
    }
    let text = statismo::describe(&bfm).unwrap();
    assert!(text.contains("model at /expression"), "{text}");
    assert!(text.contains("model at /shape"), "{text}");

    let plain = dir.path().join("plain.h5");
    statismo::create_file(&plain)
        .unwrap()
        .create_group("other")
        .unwrap();
    let err = statismo::describe(&plain).unwrap_err().to_string();
    assert!(err.contains("no statismo model"), "{err}");
}
