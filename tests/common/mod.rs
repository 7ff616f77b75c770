//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod cli;

use facemorph::mesh::TriangleMesh;
use std::path::PathBuf;

/// `../shared/data` beside the checkout (or $FACEMORPH_SHARED_DATA), if present: tests that need
/// third-party data skip without it, so the README test command passes on any machine.
pub fn shared_data() -> Option<PathBuf> {
    let p = std::env::var_os("FACEMORPH_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data")));
    p.is_dir().then_some(p)
}

/// A file under the shared data folder, or None with a note (the test then skips that part).
pub fn shared_file(rel: &str) -> Option<PathBuf> {
    let p = std::env::var_os("FACEMORPH_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data")))
        .join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("note: {} not found, skipping", p.display());
        None
    }
}

/// Whether GPU comparisons run: they do unless FACEMORPH_BACKEND=cpu says a CPU-only run is
/// intended, and a missing device then fails the test instead of passing it vacuously.
pub fn gpu_available() -> bool {
    if std::env::var("FACEMORPH_BACKEND").is_ok_and(|v| v == "cpu") {
        eprintln!("FACEMORPH_BACKEND=cpu: skipping GPU comparison");
        return false;
    }
    assert!(
        facemorph::gpu::context().is_some(),
        "no usable GPU device: install lavapipe (mesa-vulkan-drivers >= 25)"
    );
    true
}

/// A face-sized, mirror-symmetric (about x = 0) curved grid mesh, `n × n` vertices, in mm.
pub fn symmetric_grid(n: usize, half_width: f64) -> TriangleMesh {
    let mut positions = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let x = -half_width + 2.0 * half_width * i as f64 / (n - 1) as f64;
            let y = -half_width + 2.0 * half_width * j as f64 / (n - 1) as f64;
            let z = 60.0 - (x * x + 0.5 * y * y) / 200.0;
            positions.push([x, y, z]);
        }
    }
    let triangles = facemorph::mesh::grid_triangles(n);
    TriangleMesh::new(positions, triangles).expect("valid grid")
}

/// Index of each grid vertex's mirror image about x = 0.
pub fn grid_mirror(n: usize) -> Vec<usize> {
    (0..n * n).map(|v| (v / n) * n + (n - 1 - v % n)).collect()
}

/// Deterministic pseudo-random points in a face-sized box.
pub fn box_points(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut next = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64) / ((1u64 << 53) as f64)
    };
    (0..n)
        .map(|_| {
            [
                next() * 160.0 - 80.0,
                next() * 200.0 - 100.0,
                next() * 100.0,
            ]
        })
        .collect()
}

const NON_ASCII_SCRIPT: &str = r#"
import sys, h5py, numpy as np
from h5py import h5t
f = h5py.File(sys.argv[1], 'r')
seen, bad = [0], []
def check(where, t, read):
    if t.get_class() != h5t.STRING:
        return
    seen[0] += 1
    if t.get_cset() != h5t.CSET_ASCII:
        bad.append('%s: character set is not ASCII' % where)
    for v in np.atleast_1d(read()).tolist():
        b = v.encode('utf-8') if isinstance(v, str) else v
        if any(c >= 128 for c in b):
            bad.append('%s: %r' % (where, b))
def attrs(where, obj):
    for a in obj.attrs:
        check('%s @%s' % (where, a), obj.attrs.get_id(a).get_type(), lambda: obj.attrs[a])
def visit(name, obj):
    if not name.isascii():
        bad.append('name %a is not ASCII' % name)
    attrs('/' + name, obj)
    if isinstance(obj, h5py.Dataset):
        check('/' + name, obj.id.get_type(), lambda: obj[()])
attrs('/', f)
f.visititems(visit)
print(seen[0])
for b in bad:
    print(b.encode('ascii', 'backslashreplace').decode())
"#;

/// Every string dataset and attribute in the HDF5 file at `path` that is not ASCII (by its
/// character set or its bytes), after how many strings the file holds; None, with a note, where
/// /usr/bin/python3 has no h5py.
pub fn non_ascii_strings(path: &std::path::Path) -> Option<(usize, Vec<String>)> {
    let python = std::process::Command::new("/usr/bin/python3")
        .args(["-c", "import h5py"])
        .status();
    if !python.is_ok_and(|s| s.success()) {
        eprintln!("note: /usr/bin/python3 with h5py is missing; string check skipped");
        return None;
    }
    let out = std::process::Command::new("/usr/bin/python3")
        .args(["-c", NON_ASCII_SCRIPT])
        .arg(path)
        .output()
        .expect("run python3");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).expect("the script prints ASCII");
    let mut lines = text.lines();
    let seen = lines.next().and_then(|l| l.parse().ok()).expect("a count");
    Some((seen, lines.map(str::to_string).collect()))
}

/// A face-like dome with a nose (`n × n` vertices, ±80 mm wide): self-occludes when turned.
pub fn dome_face(n: usize) -> TriangleMesh {
    let mut positions = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let x = -80.0 + 160.0 * i as f64 / (n - 1) as f64;
            let y = -100.0 + 200.0 * j as f64 / (n - 1) as f64;
            let r2 = (x / 90.0).powi(2) + (y / 115.0).powi(2);
            let nose = 25.0 * (-(x * x + (y + 5.0).powi(2) / 4.0) / 150.0).exp();
            positions.push([x, y, 80.0 * (1.0 - r2).max(0.0).sqrt() + nose]);
        }
    }
    TriangleMesh::new(positions, facemorph::mesh::grid_triangles(n)).expect("valid grid")
}

/// `dome_face` as a morphable: `shape` smooth position modes (a few mm each) and `color` smooth
/// colour modes around a skin tone that varies over the face.
pub fn dome_morphable(
    n: usize,
    shape: usize,
    color: usize,
) -> facemorph::render::morphable::Morphable {
    use facemorph::render::morphable::{Basis, Morphable};
    let mesh = dome_face(n);
    let mean: Vec<f32> = mesh
        .positions
        .iter()
        .flat_map(|p| p.map(|v| v as f32))
        .collect();
    let mode = |k: usize, p: [f64; 3], c: usize| -> f32 {
        let f = 0.02 + 0.007 * k as f64;
        (((k + 1) as f64 * 0.7 + c as f64 * 1.3 + f * p[0] + 0.8 * f * p[1]).sin()
            * (0.5 * f * p[1] - 0.3 * c as f64).cos()) as f32
    };
    let columns: Vec<f32> = (0..shape)
        .flat_map(|k| {
            let mesh = &mesh;
            mesh.positions
                .iter()
                .flat_map(move |&p| (0..3).map(move |c| 4.0 / (1.0 + k as f32) * mode(k, p, c)))
        })
        .collect();
    let cmean: Vec<f32> = mesh
        .positions
        .iter()
        .flat_map(|p| {
            let t = 0.5 + 0.3 * (p[0] * 0.05).sin() * (p[1] * 0.04).cos();
            [0.55 + 0.3 * t, 0.4 + 0.2 * t, 0.3 + 0.15 * t].map(|v| v as f32)
        })
        .collect();
    let ccols: Vec<f32> = (0..color)
        .flat_map(|k| {
            let mesh = &mesh;
            mesh.positions
                .iter()
                .flat_map(move |&p| (0..3).map(move |c| 0.05 * mode(k + 7, p, c)))
        })
        .collect();
    Morphable {
        triangles: mesh.triangles.clone(),
        positions: Basis::new(mean, columns),
        colors: Basis::new(cmean, ccols),
    }
}

/// `dome_face` as a BFM-layout model: orthonormal smooth shape / expression / colour modes and
/// ten landmarks ("0"…"9") on the face.
pub fn dome_momo(
    n: usize,
    shape: usize,
    expression: usize,
    color: usize,
) -> facemorph::model::Momo {
    use facemorph::landmarks::Landmark;
    use facemorph::model::{Momo, Part};
    let mesh = dome_face(n);
    let d = 3 * mesh.positions.len();
    let basis = |rank: usize, seed: usize| -> Vec<f32> {
        let mut cols: Vec<Vec<f64>> = vec![];
        for k in 0..rank {
            let f = 0.015 + 0.006 * k as f64;
            let mut c: Vec<f64> = mesh
                .positions
                .iter()
                .flat_map(|p| {
                    (0..3).map(move |ch| {
                        ((seed + k + 1) as f64 * 0.9 + ch as f64 * 1.7 + f * p[0] + 0.7 * f * p[1])
                            .sin()
                            * (0.6 * f * p[1] - 0.4 * ch as f64 + seed as f64).cos()
                    })
                })
                .collect();
            for o in &cols {
                let dot: f64 = c.iter().zip(o).map(|(a, b)| a * b).sum();
                for (a, b) in c.iter_mut().zip(o) {
                    *a -= dot * b;
                }
            }
            let len = c.iter().map(|a| a * a).sum::<f64>().sqrt();
            c.iter_mut().for_each(|a| *a /= len);
            cols.push(c);
        }
        cols.into_iter().flatten().map(|v| v as f32).collect()
    };
    // `sd`: the typical change of one coordinate for a unit coefficient of the leading mode.
    let part = |mean: Vec<f64>, rank: usize, seed: usize, sd: f64| Part {
        mean,
        basis: basis(rank, seed),
        variance: (0..rank)
            .map(|k| (sd * (d as f64).sqrt() / (1.0 + 0.5 * k as f64)).powi(2))
            .collect(),
        noise_variance: 0.0,
    };
    let positions: Vec<f64> = mesh.positions.iter().flatten().copied().collect();
    let colors: Vec<f64> = mesh
        .positions
        .iter()
        .flat_map(|p| {
            let t = 0.5 + 0.3 * (p[0] * 0.05).sin() * (p[1] * 0.04).cos();
            [0.55 + 0.3 * t, 0.4 + 0.2 * t, 0.3 + 0.15 * t]
        })
        .collect();
    // Twenty landmarks spread over the face as iBUG's are: nose, eyes, mouth, brows, and a
    // contour along the sides and the chin.
    let spots = [
        [0.0, -5.0],
        [0.0, 15.0],
        [-35.0, 25.0],
        [-12.0, 25.0],
        [12.0, 25.0],
        [35.0, 25.0],
        [-20.0, -40.0],
        [20.0, -40.0],
        [0.0, -35.0],
        [0.0, -48.0],
        [-30.0, 45.0],
        [30.0, 45.0],
        [-65.0, 10.0],
        [65.0, 10.0],
        [-58.0, -40.0],
        [58.0, -40.0],
        [-35.0, -75.0],
        [35.0, -75.0],
        [0.0, -88.0],
        [-12.0, -10.0],
    ];
    let landmarks = spots
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let v = (0..mesh.positions.len())
                .min_by(|&a, &b| {
                    let da = (mesh.positions[a][0] - s[0]).powi(2)
                        + (mesh.positions[a][1] - s[1]).powi(2);
                    let db = (mesh.positions[b][0] - s[0]).powi(2)
                        + (mesh.positions[b][1] - s[1]).powi(2);
                    da.total_cmp(&db)
                })
                .unwrap();
            Landmark {
                id: i.to_string(),
                point: mesh.positions[v],
                noise: None,
            }
        })
        .collect();
    let expression = (expression > 0).then(|| part(vec![0.0; d], expression, 5, 2.0));
    Momo {
        shape: part(positions, shape, 1, 3.0),
        expression,
        color: (color > 0).then(|| part(colors, color, 9, 0.05)),
        reference: mesh,
        landmarks,
        info: Default::default(),
    }
}

/// A python that imports `modules` (e.g. "OpenEXR, numpy"): $FACEMORPH_PYTHON, else the venv
/// scripts/install-deps makes at target/pyvenv (Debian 12 packages neither OpenEXR's bindings nor
/// tflite_runtime, so the system python does not qualify). Panics naming the fix without one.
pub fn venv_python(modules: &str) -> PathBuf {
    let venv = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/target/pyvenv/bin/python"
    ));
    let mut candidates: Vec<PathBuf> = std::env::var_os("FACEMORPH_PYTHON")
        .map(PathBuf::from)
        .into_iter()
        .collect();
    candidates.push(venv.clone());
    candidates
        .into_iter()
        .find(|p| {
            std::process::Command::new(p)
                .args(["-c", &format!("import {modules}")])
                .output()
                .is_ok_and(|o| o.status.success())
        })
        .unwrap_or_else(|| {
            panic!(
                "this test needs {} with {modules}: run scripts/install-deps (it creates that \
                 venv); set FACEMORPH_PYTHON to use another interpreter",
                venv.display()
            )
        })
}
