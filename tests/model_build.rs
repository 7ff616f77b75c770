//! Model building from registrations with a known truth: folders written as `register` writes
//! them, shapes drawn from a known model and moved rigidly, expressions from a known expression
//! model; `build-model`'s library call must recover both subspaces and their variances.

mod common;

use facemorph::mesh::TriangleMesh;
use facemorph::model::align::Alignment;
use facemorph::model::build::{build, Options, Quiet};
use facemorph::model::pca::principal_angles;
use facemorph::model::Part;
use facemorph::similarity::{apply, rotation};
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use std::path::Path;

/// The six infinitesimal rigid motions of `mesh` (translations, rotations about its centroid),
/// orthonormalised: Procrustes removes whatever of a mode lies in their span.
fn rigid_fields(mesh: &TriangleMesh) -> Vec<Vec<f64>> {
    let n = mesh.positions.len();
    let c = mesh
        .positions
        .iter()
        .fold([0.0; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]])
        .map(|v| v / n as f64);
    let mut out: Vec<Vec<f64>> = Vec::new();
    for k in 0..6 {
        let mut v: Vec<f64> = mesh
            .positions
            .iter()
            .flat_map(|p| {
                let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
                match k {
                    0..=2 => {
                        let mut t = [0.0; 3];
                        t[k] = 1.0;
                        t
                    }
                    3 => [0.0, -d[2], d[1]],
                    4 => [d[2], 0.0, -d[0]],
                    _ => [-d[1], d[0], 0.0],
                }
            })
            .collect();
        for u in &out {
            let p: f64 = u.iter().zip(&v).map(|(a, b)| a * b).sum();
            v.iter_mut().zip(u).for_each(|(x, y)| *x -= p * y);
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        out.push(v.iter().map(|x| x / norm).collect());
    }
    out
}

/// A known part on `reference`: smooth random fields (sums of Gaussian bumps) without their
/// rigid part, orthonormalised, so its directions look like deformations rather than noise.
fn known(reference: &TriangleMesh, variance: Vec<f64>, mean: Vec<f64>, seed: u64) -> Part {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let n = reference.positions.len();
    let rigid = rigid_fields(reference);
    let mut cols: Vec<Vec<f64>> = Vec::new();
    while cols.len() < variance.len() {
        let mut v = vec![0.0; 3 * n];
        for _ in 0..4 {
            let c = reference.positions[rng.random_range(0..n)];
            let dir: [f64; 3] = [0.0; 3].map(|_: f64| rng.sample(StandardNormal));
            for (i, p) in reference.positions.iter().enumerate() {
                let w = (-facemorph::vec3::dist2(*p, c) / (2.0 * 25.0f64.powi(2))).exp();
                for a in 0..3 {
                    v[3 * i + a] += w * dir[a];
                }
            }
        }
        for _ in 0..2 {
            for c in rigid.iter().chain(&cols) {
                let p: f64 = c.iter().zip(&v).map(|(a, b)| a * b).sum();
                v.iter_mut().zip(c).for_each(|(x, y)| *x -= p * y);
            }
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        cols.push(v.iter().map(|x| x / norm).collect());
    }
    Part {
        mean,
        basis: cols.into_iter().flatten().map(|x| x as f32).collect(),
        variance,
        noise_variance: 0.0,
    }
}

fn write_registration(dir: &Path, name: &str, reference: &TriangleMesh, x: &[f64]) {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    let mut m = reference.clone();
    m.positions = x.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    m.write(&d.join("registered.ply")).unwrap();
    std::fs::write(d.join("report.json"), r#"{"status": "ok"}"#).unwrap();
}

#[test]
fn recovers_shape_and_expression_models_from_moved_registrations() {
    let reference = common::symmetric_grid(24, 70.0);
    let n3 = 3 * reference.positions.len();
    let ref_flat: Vec<f64> = reference.positions.as_flattened().to_vec();
    // Leading identity modes well above a small tail, as registrations of real faces have.
    let mut var: Vec<f64> = (0..8).map(|k| 40.0 * 0.8f64.powi(k)).collect();
    var.extend([0.02; 6]);
    let shape = known(&reference, var, ref_flat.clone(), 1);
    let expression = known(&reference, vec![16.0, 4.0], vec![0.0; n3], 2);
    let dir = tempfile::tempdir().unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let (identities, with_expressions) = (150, 40);
    for i in 0..identities {
        let a: Vec<f64> = (0..shape.rank())
            .map(|_| rng.sample(StandardNormal))
            .collect();
        let neutral = shape.instance(&a);
        // Each scan lies wherever the scanner put it: a random rigid motion per registration.
        let moved = |x: &[f64], rng: &mut rand::rngs::StdRng| -> Vec<f64> {
            let axis = [rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, 1.0];
            let len = facemorph::vec3::dist(axis, [0.0; 3]);
            let r = rotation(axis.map(|v| v / len), rng.random_range(-0.3..0.3));
            let t = [0.0; 3].map(|_: f64| rng.random_range(-50.0..50.0));
            x.chunks_exact(3)
                .flat_map(|c| apply(&(r, 1.0, t), [c[0], c[1], c[2]]))
                .collect()
        };
        let name = format!("id{i:03}");
        if i < with_expressions {
            write_registration(
                dir.path(),
                &format!("{name}_neutral"),
                &reference,
                &moved(&neutral, &mut rng),
            );
            let b: Vec<f64> = (0..2).map(|_| rng.sample(StandardNormal)).collect();
            let e: Vec<f64> = neutral
                .iter()
                .zip(expression.instance(&b))
                .map(|(x, d)| x + d)
                .collect();
            write_registration(
                dir.path(),
                &format!("{name}_smile"),
                &reference,
                &moved(&e, &mut rng),
            );
        } else {
            write_registration(dir.path(), &name, &reference, &moved(&neutral, &mut rng));
        }
    }
    // A failed registration is left out, not built in.
    std::fs::create_dir_all(dir.path().join("broken")).unwrap();
    std::fs::write(
        dir.path().join("broken/report.json"),
        r#"{"status": "failed", "error": "x"}"#,
    )
    .unwrap();
    let ref_path = dir.path().join("reference.ply");
    reference.write(&ref_path).unwrap();
    let mut o = Options::new(dir.path().to_path_buf());
    o.reference = Some(ref_path.clone());
    let (m, report) = build(&o, &Quiet).unwrap();
    assert_eq!(
        (report.neutral, report.expressions),
        (identities, with_expressions)
    );
    assert_eq!(report.skipped, vec!["broken".to_string()]);
    assert_eq!(report.alignment.alignment, Alignment::Procrustes);
    let angles = principal_angles(&m.shape, &shape, 8);
    eprintln!("shape: principal angles of the leading 8 (°) {angles:.3?}");
    eprintln!(
        "shape variances {:.3?} vs {:.3?}",
        &m.shape.variance[..8],
        &shape.variance[..8]
    );
    assert!(angles[7] < 2.0, "{angles:?}");
    // Sampling error of a variance from 150 faces: √(2/149) ≈ 12%; three of those.
    for (a, b) in m.shape.variance.iter().zip(&shape.variance).take(8) {
        assert!((a / b - 1.0).abs() < 0.35, "{a} vs {b}");
    }
    // The mean is in the reference's frame (the anchor), within the spread of the sample mean.
    let mean_err = m
        .shape
        .mean
        .chunks_exact(3)
        .zip(ref_flat.chunks_exact(3))
        .map(|(a, b)| facemorph::vec3::dist([a[0], a[1], a[2]], [b[0], b[1], b[2]]))
        .sum::<f64>()
        / reference.positions.len() as f64;
    assert!(mean_err < 1.0, "mean {mean_err} mm from the true mean");
    let e = m.expression.as_ref().expect("an expression part");
    let ea = principal_angles(e, &expression, 2);
    eprintln!(
        "expression: principal angles (°) {ea:.3?}, variances {:.3?}",
        &e.variance[..2]
    );
    assert!(ea[1] < 3.0, "{ea:?}");
    assert!(e.rank() < with_expressions);
    // The representer is the mean shape in the reference's topology.
    assert_eq!(m.reference.triangles, reference.triangles);
    assert_eq!(
        m.reference.positions.as_flattened(),
        m.shape.mean.as_slice()
    );

    // Without alignment the rigid motions become the leading "shape" modes.
    o.align = Alignment::None;
    let (raw, _) = build(&o, &Quiet).unwrap();
    let raw_angles = principal_angles(&raw.shape, &shape, 8);
    assert!(raw_angles[7] > 10.0, "{raw_angles:?}");

    // The commands, as a user runs them: build-model writes a BFM-layout file that info lists
    // and register's model reader takes; eval model writes the three curves.
    let fm = |args: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_facemorph"))
            .env("FACEMORPH_BACKEND", "cpu")
            .args(args)
            .output()
            .unwrap();
        let (out, err) = (
            String::from_utf8_lossy(&o.stdout).to_string(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        );
        assert!(o.status.success(), "{args:?}: {err}");
        out
    };
    // Outputs apart from the registrations folder (inside it they are refused).
    let outs = tempfile::tempdir().unwrap();
    let (d, model) = (dir.path().to_str().unwrap(), outs.path().join("model.h5"));
    let out = fm(&[
        "build-model",
        "--registrations",
        d,
        "--reference",
        ref_path.to_str().unwrap(),
        "--rank",
        "10",
        "-o",
        model.to_str().unwrap(),
    ]);
    assert!(out.contains("150 neutral, 40 expression pairs"), "{out}");
    let info = fm(&["info", model.to_str().unwrap()]);
    assert!(
        info.contains("shape") && info.contains("expression"),
        "{info}"
    );
    let (gp, _) = facemorph::gp::file::read_gp(&model).unwrap();
    assert_eq!((gp.rank(), gp.n_points()), (10, reference.positions.len()));
    let metrics = outs.path().join("metrics");
    let table = fm(&[
        "eval",
        "model",
        "--registrations",
        d,
        "--reference",
        ref_path.to_str().unwrap(),
        "--max-components",
        "12",
        "--samples",
        "20",
        "-o",
        metrics.to_str().unwrap(),
    ]);
    let csv = std::fs::read_to_string(metrics.join("metrics.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 12, "{table}");
    // Compactness reaches nearly all of the variance with the 8 real modes; generalization
    // falls with more components; image written.
    assert!(
        rows[7][1] > 0.97 && rows.windows(2).all(|w| w[1][1] >= w[0][1]),
        "{csv}"
    );
    assert!(rows[7][2] < 0.5 * rows[0][2], "{csv}");
    assert!(image::open(metrics.join("metrics.png")).unwrap().width() > 1000);
}
