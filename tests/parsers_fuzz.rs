//! Mutation fuzzing of every reader: valid files of each format (PLY, OBJ, every landmark
//! format, the prior TOML, target manifests, line landmarks) are truncated, bit-flipped and
//! salted with garbage; statismo HDF5 has its own byte-mutation test in tests/statismo_io.rs. A reader may accept or reject the result, but must never panic, must
//! reject with a one-line message naming the file, and anything it accepts must satisfy the
//! invariants the rest of the crate relies on. Plus round-trip properties of the writers.

use facemorph::landmarks::{self, Landmark};
use facemorph::mesh::TriangleMesh;
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, TestRunner};
use std::path::Path;

/// Cases per format; `FACEMORPH_FUZZ_CASES` raises it for a deeper run.
fn cases() -> u32 {
    std::env::var("FACEMORPH_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200)
}

fn runner(cases: u32) -> TestRunner {
    TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    })
}

#[derive(Clone, Debug)]
enum Mutation {
    Truncate(Index),
    Flip(Vec<(Index, u8)>),
    Insert(Index, Vec<u8>),
    /// Replace a byte range with a token that is valid somewhere in these formats.
    Splice(Index, usize, &'static [u8]),
}

const TOKENS: &[&[u8]] = &[
    b"-1",
    b"0",
    b"nan",
    b"inf",
    b"-0",
    b"1e999",
    b"4294967295",
    b"2147483648",
    b"255",
    b"256",
    b"65536",
    b"1,5",
    b"\n",
    b"\r",
    b"\r\n",
    b" ",
    b"{",
    b"}",
    b"[",
    b"]",
    b"null",
    b"\"",
    b",",
    b"/",
    b"//",
    b"#",
    b"\\",
    b"f 1 1 1\n",
    b"v 1 2\n",
    b"end_header\n",
    b"element face 9\n",
    b"property list uint int vertex_indices\n",
    b"\xff\xff\xff\xff",
    b"\0\0\0\0",
];

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<Index>().prop_map(Mutation::Truncate),
        prop::collection::vec((any::<Index>(), 1u8..=255), 1..8).prop_map(Mutation::Flip),
        (any::<Index>(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(i, g)| Mutation::Insert(i, g)),
        (any::<Index>(), 0usize..4, prop::sample::select(TOKENS))
            .prop_map(|(i, n, t)| Mutation::Splice(i, n, t)),
    ]
}

fn apply(m: &Mutation, original: &[u8]) -> Vec<u8> {
    let mut b = original.to_vec();
    match m {
        Mutation::Truncate(i) => b.truncate(i.index(b.len() + 1)),
        Mutation::Flip(flips) => {
            for (i, mask) in flips {
                let i = i.index(b.len());
                b[i] ^= mask;
            }
        }
        Mutation::Insert(i, garbage) => {
            let i = i.index(b.len() + 1);
            b.splice(i..i, garbage.iter().copied());
        }
        Mutation::Splice(i, n, token) => {
            let i = i.index(b.len() + 1);
            let end = (i + n).min(b.len());
            b.splice(i..end, token.iter().copied());
        }
    }
    b
}

fn check_error(e: &facemorph::error::Error, path: &Path) -> Result<(), TestCaseError> {
    let msg = e.to_string();
    prop_assert!(
        !msg.contains('\n') && !msg.contains('\r'),
        "multi-line error: {:?}",
        msg
    );
    prop_assert!(
        msg.starts_with(&path.display().to_string()),
        "error without file: {}",
        msg
    );
    Ok(())
}

/// A small mesh with colours whose faces include a quad once written by hand.
fn small_mesh() -> TriangleMesh {
    let mut positions = Vec::new();
    for j in 0..3 {
        for i in 0..3 {
            positions.push([i as f64 * 0.5, j as f64 / 3.0, ((i + j) % 2) as f64 * 0.1]);
        }
    }
    let mut triangles = Vec::new();
    for j in 0..2 {
        for i in 0..2 {
            let v = j * 3 + i;
            triangles.push([v, v + 1, v + 4]);
            triangles.push([v, v + 4, v + 3]);
        }
    }
    let mut m = TriangleMesh::new(positions, triangles).unwrap();
    m.colors = Some((0..9).map(|v| [v as f32 / 8.0, 0.5, 1.0, 1.0]).collect());
    m
}

fn big_endian_ply(m: &TriangleMesh) -> Vec<u8> {
    let mut out = format!(
        "ply\r\nformat binary_big_endian 1.0\r\nelement vertex {}\r\nproperty float x\r\n\
         property float y\r\nproperty float z\r\nproperty uchar red\r\nproperty uchar green\r\n\
         property uchar blue\r\nelement face {}\r\nproperty list uchar uint vertex_indices\r\n\
         end_header\r\n",
        m.positions.len(),
        m.triangles.len()
    )
    .into_bytes();
    for (p, c) in m.positions.iter().zip(m.colors.as_ref().unwrap()) {
        for x in p {
            out.extend_from_slice(&(*x as f32).to_be_bytes());
        }
        out.extend(c[..3].iter().map(|c| (c * 255.0) as u8));
    }
    for t in &m.triangles {
        out.push(3);
        for v in t {
            out.extend_from_slice(&v.to_be_bytes());
        }
    }
    out
}

#[test]
fn mesh_readers_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = small_mesh();
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    for name in ["valid.ply", "valid.obj"] {
        let p = dir.path().join(name);
        mesh.write(&p).unwrap();
        files.push((name.to_string(), std::fs::read(&p).unwrap()));
    }
    let p = dir.path().join("ascii.ply");
    mesh.write_ply_ascii(&p).unwrap();
    files.push(("ascii.ply".into(), std::fs::read(&p).unwrap()));
    files.push(("be.ply".into(), big_endian_ply(&mesh)));
    files.push((
        "forms.obj".into(),
        b"o a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1 4/1/1\n\
          g b\nf -4//1 -2//1 -1//1\n"
            .to_vec(),
    ));
    // Polygons, concave ones among them, for the ear clipping.
    files.push((
        "polygons.obj".into(),
        b"v 10 0 0\nv 10 5 0\nv 5 5 1\nv 5 10 0\nv 0 10 0\nv 0 0 0\nv 3 3 3\n\
          f 1 2 3 4 5 6\nf 6 1 7\nf 7 1 2 3\n"
            .to_vec(),
    ));
    files.push((
        "polygons.ply".into(),
        b"ply\nformat ascii 1.0\nelement face 2\nproperty list uchar int vertex_indices\n\
          element vertex 7\nproperty double x\nproperty double y\nproperty double z\n\
          end_header\n6 0 1 2 3 4 5\n4 6 0 1 2\n10 0 0\n10 5 0\n5 5 1\n5 10 0\n0 10 0\n\
          0 0 0\n3 3 3\n"
            .to_vec(),
    ));

    for (name, original) in &files {
        // The unmutated file must read, or the fuzzing would only exercise error paths.
        let path = dir.path().join(format!("fuzz-{name}"));
        std::fs::write(&path, original).unwrap();
        TriangleMesh::read(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        runner(cases())
            .run(&mutation(), |m| {
                std::fs::write(&path, apply(&m, original)).unwrap();
                match TriangleMesh::read(&path) {
                    Ok(mesh) => prop_assert!(mesh.validate().is_ok()),
                    Err(e) => check_error(&e, &path)?,
                }
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn landmark_readers_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let noise = [[2.0, 0.5, 0.0], [0.5, 1.0, 0.0], [0.0, 0.0, 3.0]];
    let lms = vec![
        Landmark {
            id: "nose".into(),
            point: [1.0, -2.5, 3e-3],
            noise: Some(noise),
        },
        Landmark {
            id: "chin".into(),
            point: [0.0, 10.0, -1e3],
            noise: None,
        },
        Landmark {
            id: "7".into(),
            point: [4.25, 5.0, 6.0],
            noise: None,
        },
    ];
    let flat: Vec<Landmark> = (0..3)
        .map(|i| Landmark {
            id: i.to_string(),
            point: [i as f64 * 1.5, 2.0, 0.0],
            noise: None,
        })
        .collect();
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    for (name, set) in [
        ("valid.json", &lms),
        ("valid.ljson", &lms),
        ("valid.tlms", &lms),
        ("valid.csv", &lms),
        ("valid.pts", &flat),
    ] {
        let p = dir.path().join(name);
        landmarks::write(&p, set).unwrap();
        files.push((name.to_string(), std::fs::read(&p).unwrap()));
    }
    files.push((
        "bare.csv".into(),
        b"x,y,z\r\n1,2,3\r\n4.5,-6,7e1\r\n".to_vec(),
    ));
    files.push(("v2.ljson".into(), br#"{"version":2,"landmarks":{"points":[[1,2,3],[null,null,null],[4,5,6]]},"labels":[{"label":"all","mask":[0,1,2]}]}"#.to_vec()));
    files.push((
        "two.tlms".into(),
        b"a 1 10 20\nb 0 -1 -1\nc 1 3 4\n".to_vec(),
    ));

    for (name, original) in &files {
        let path = dir.path().join(format!("fuzz-{name}"));
        std::fs::write(&path, original).unwrap();
        landmarks::read(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        runner(cases())
            .run(&mutation(), |m| {
                std::fs::write(&path, apply(&m, original)).unwrap();
                match landmarks::read(&path) {
                    Ok(lms) => {
                        prop_assert!(!lms.is_empty());
                        for l in &lms {
                            prop_assert!(l.point.iter().all(|c| c.is_finite()));
                            if let Some(n) = l.noise {
                                prop_assert!(n.iter().flatten().all(|c| c.is_finite()));
                            }
                        }
                        let mut ids: Vec<_> = lms.iter().map(|l| &l.id).collect();
                        ids.sort();
                        ids.dedup();
                        prop_assert_eq!(ids.len(), lms.len());
                    }
                    Err(e) => check_error(&e, &path)?,
                }
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

fn coord() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e6..1e6f64,
        -1.0..1.0f64,
        // What a mesh may hold: finite, and within MAX_COORDINATE (farther is refused).
        any::<f64>().prop_filter("finite", |x| x.is_finite()
            && x.abs() <= facemorph::mesh::MAX_COORDINATE)
    ]
}

#[test]
fn mesh_writers_round_trip_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let strategy = (
        prop::collection::vec([coord(), coord(), coord()], 3..12),
        any::<bool>(),
    )
        .prop_flat_map(|(positions, colours)| {
            let n = positions.len() as u32;
            (
                Just(positions),
                prop::collection::vec([0..n, 0..n, 0..n], 0..20),
                if colours {
                    prop::collection::vec(any::<[u8; 3]>(), n as usize)
                        .prop_map(Some)
                        .boxed()
                } else {
                    Just(None).boxed()
                },
            )
        });
    runner(64)
        .run(&strategy, |(positions, triangles, colours)| {
            let mut mesh = TriangleMesh {
                positions,
                triangles,
                colors: None,
            };
            mesh.triangles.retain(|t| {
                TriangleMesh {
                    positions: mesh.positions.clone(),
                    triangles: vec![*t],
                    colors: None,
                }
                .validate()
                .is_ok()
            });
            mesh.colors = colours.map(|c| {
                c.iter()
                    .map(|c| {
                        [
                            c[0] as f32 / 255.0,
                            c[1] as f32 / 255.0,
                            c[2] as f32 / 255.0,
                            1.0,
                        ]
                    })
                    .collect()
            });
            for name in ["m.ply", "m.obj"] {
                let p = dir.path().join(name);
                mesh.write(&p).unwrap();
                prop_assert_eq!(&TriangleMesh::read(&p).unwrap(), &mesh);
            }
            let p = dir.path().join("a.ply");
            mesh.write_ply_ascii(&p).unwrap();
            prop_assert_eq!(&TriangleMesh::read(&p).unwrap(), &mesh);
            Ok(())
        })
        .unwrap();
}

#[test]
fn landmark_writers_round_trip_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let id = "[A-Za-z][A-Za-z0-9_.-]{0,8}";
    let strategy = prop::collection::vec((id, [coord(), coord(), coord()]), 1..10);
    runner(64)
        .run(&strategy, |raw| {
            let mut lms: Vec<Landmark> = Vec::new();
            for (id, point) in raw {
                if !lms.iter().any(|l| l.id == id) {
                    lms.push(Landmark {
                        id,
                        point,
                        noise: None,
                    });
                }
            }
            for name in ["l.json", "l.ljson", "l.tlms", "l.csv"] {
                let p = dir.path().join(name);
                landmarks::write(&p, &lms).unwrap();
                prop_assert_eq!(&landmarks::read(&p).unwrap(), &lms, "{}", name);
            }
            Ok(())
        })
        .unwrap();
}

/// Every mutation of `original` through `read` (the file is rewritten at `path` first): a reader
/// may accept or reject, but never panic, and rejects in one line naming the file.
fn fuzz_file<T>(
    name: &str,
    path: &Path,
    original: &[u8],
    read: impl Fn(&Path) -> facemorph::Result<T>,
    accepted: impl Fn(T) -> Result<(), TestCaseError>,
) {
    std::fs::write(path, original).unwrap();
    read(path).unwrap_or_else(|e| panic!("{name}: {e}"));
    runner(cases())
        .run(&mutation(), |m| {
            std::fs::write(path, apply(&m, original)).unwrap();
            match read(path) {
                Ok(v) => accepted(v)?,
                Err(e) => check_error(&e, path)?,
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
}

/// The prior configuration (TOML): whatever parses also builds its kernel (or refuses in one
/// line), and the kernel evaluates without a panic.
#[test]
fn prior_config_parser_never_panics() {
    use facemorph::kernel::config::PriorConfig;
    let dir = tempfile::tempdir().unwrap();
    let lms: Vec<Landmark> = (0..68)
        .map(|i| Landmark {
            id: i.to_string(),
            point: [i as f64 - 34.0, (i % 7) as f64 * 10.0, 40.0],
            noise: None,
        })
        .collect();
    let points = facemorph::kernel::vertex_points(&[[0.0, 1.0, 50.0], [-20.0, 30.0, 40.0]]);
    let assets = concat!(env!("CARGO_MANIFEST_DIR"), "/assets");
    for name in ["face-prior.toml", "gaussian-prior.toml"] {
        let original = std::fs::read(format!("{assets}/{name}")).unwrap();
        let path = dir.path().join(name);
        fuzz_file(name, &path, &original, PriorConfig::read, |c| {
            match c.kernel(Some(&lms)) {
                Ok(k) => {
                    // Huge scales may overflow to inf; evaluating must still not panic.
                    let _ = k.k(points[0], points[1]);
                    prop_assert!(!k.describe().is_empty());
                }
                Err(e) => {
                    let m = e.to_string();
                    prop_assert!(!m.contains('\n'), "multi-line error: {:?}", m);
                }
            }
            Ok(())
        });
    }
}

/// Manifests of targets (`mesh[,landmarks[,lines]]`, header row and BOM allowed) and line
/// landmark files (`{"name": [[x, y, z], …]}`).
#[test]
fn manifest_and_line_readers_never_panic() {
    use facemorph::register::{batch::discover, lines};
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.ply"), "").unwrap();
    let manifest = b"\xef\xbb\xbfmesh,landmarks,lines\r\n# comment\na.ply,a.json\nsub/b.obj, b.pts ,b.lines.json\n\nc.PLY\n";
    fuzz_file(
        "manifest",
        &dir.path().join("targets.csv"),
        manifest,
        discover,
        |t| {
            prop_assert!(!t.is_empty());
            let mut names: Vec<_> = t.iter().map(|t| &t.name).collect();
            names.sort();
            names.dedup();
            prop_assert_eq!(names.len(), t.len());
            Ok(())
        },
    );
    let lines_json = br#"{"upper_lip": [[1.0, 2.0, 3.0], [4, 5, 6e1]], "lower_lip": [[-1, 0, 0], [0, 0, 0], [1e-3, 2, 3]]}"#;
    fuzz_file(
        "lines",
        &dir.path().join("l.lines.json"),
        lines_json,
        lines::read,
        |l| {
            for pts in l.values() {
                prop_assert!(pts.len() >= 2);
                prop_assert!(pts.iter().flatten().all(|v| v.is_finite()));
            }
            Ok(())
        },
    );
}
