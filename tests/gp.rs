//! Low-rank GP numerics against closed forms and dense computations.

mod common;

use facemorph::gp::posterior::{isotropic, Observation};
use facemorph::gp::{LowRankGp, Stop};
use facemorph::gpu::Backend;
use facemorph::kernel::{region::Region, Kernel, Point};
use faer::linalg::solvers::DenseSolveCore;
use faer::{Mat, Side};
use rand::SeedableRng;

fn build(
    kernel: &Kernel,
    mesh: &facemorph::mesh::TriangleMesh,
    rank: usize,
) -> (LowRankGp, facemorph::gp::BuildReport) {
    LowRankGp::pivoted_cholesky(
        kernel,
        mesh,
        Stop {
            max_rank: rank,
            variance: 1.0,
        },
        Backend::Auto,
        |_| {},
    )
    .unwrap()
}

fn scalar_matrix(k: &Kernel, pts: &[[f64; 3]], comp: usize) -> Mat<f64> {
    let p: Vec<Point> = pts.iter().map(|&p| Point { p }).collect();
    Mat::from_fn(pts.len(), pts.len(), |i, j| k.k(p[i], p[j])[comp][comp])
}

#[test]
fn pivoted_cholesky_reproduces_the_exact_leading_eigenvalues() {
    let mesh = common::symmetric_grid(45, 90.0); // 2025 vertices
    let k = Kernel::gaussian(30.0, 10.0);
    let (gp, report) = build(&k, &mesh, 900);
    let exact = scalar_matrix(&k, &mesh.positions, 0)
        .self_adjoint_eigenvalues(Side::Lower)
        .unwrap();
    let mut exact: Vec<f64> = exact.into_iter().rev().collect();
    // The 3N matrix is three copies of the scalar one: every eigenvalue three times.
    exact = exact.iter().flat_map(|v| [*v; 3]).collect();
    for i in 0..60 {
        let rel = (gp.variance[i] - exact[i]).abs() / exact[i];
        assert!(
            rel < 1e-3,
            "eigenvalue {i}: {} vs exact {} ({rel:e})",
            gp.variance[i],
            exact[i]
        );
    }
    // The reported captured fraction, checked against the basis' own marginal variances.
    let total = 3.0 * 100.0 * mesh.positions.len() as f64;
    assert!((report.total_variance - total).abs() < 1e-9 * total);
    let in_basis: f64 = gp
        .marginal_variance()
        .iter()
        .map(|v| v[0] + v[1] + v[2])
        .sum();
    assert!(
        (report.captured_fraction - in_basis / total).abs() < 1e-6,
        "{} vs {}",
        report.captured_fraction,
        in_basis / total
    );
    assert!(report.captured_fraction > 0.99 && report.captured_fraction <= 1.0 + 1e-12);
    // Orthonormal basis.
    for (a, b) in [(0, 0), (0, 1), (5, 17), (100, 100)] {
        let dot: f64 = gp
            .phi(a)
            .iter()
            .zip(gp.phi(b))
            .map(|(x, y)| *x as f64 * *y as f64)
            .sum();
        assert!((dot - if a == b { 1.0 } else { 0.0 }).abs() < 1e-5);
    }
}

#[test]
fn variance_stop_reports_the_fraction_reached() {
    let mesh = common::symmetric_grid(20, 90.0);
    let k = Kernel::gaussian(20.0, 1.0);
    let (_, report) = LowRankGp::pivoted_cholesky(
        &k,
        &mesh,
        Stop {
            max_rank: 10_000,
            variance: 0.9,
        },
        Backend::Auto,
        |_| {},
    )
    .unwrap();
    assert!(
        report.captured_fraction >= 0.9 && report.captured_fraction < 0.95,
        "{}",
        report.captured_fraction
    );
}

fn small_problem() -> (facemorph::mesh::TriangleMesh, Kernel) {
    (common::symmetric_grid(9, 60.0), Kernel::gaussian(40.0, 5.0))
}

#[test]
fn posterior_interpolates_landmarks_as_noise_vanishes() {
    let (mesh, k) = small_problem();
    let (gp, _) = build(&k, &mesh, 3 * 81);
    let obs: Vec<Observation> = [
        (0u32, [3.0, -2.0, 1.0]),
        (40, [0.0, 5.0, -4.0]),
        (77, [-6.0, 1.0, 2.0]),
    ]
    .iter()
    .map(|&(v, value)| Observation {
        at: vec![(v, 1.0)],
        value,
        noise: isotropic(1e-9),
    })
    .collect();
    let post = gp.posterior(&obs).unwrap();
    for o in &obs {
        let v = o.at[0].0 as usize;
        for a in 0..3 {
            assert!(
                (post.mean[3 * v + a] - o.value[a]).abs() < 1e-3,
                "vertex {v}: {} vs {}",
                post.mean[3 * v + a],
                o.value[a]
            );
        }
    }
}

#[test]
fn posterior_variance_at_a_landmark_shrinks_to_the_noise() {
    let (mesh, k) = small_problem();
    let (gp, _) = build(&k, &mesh, 3 * 81);
    let noise = 0.5;
    let post = gp
        .posterior(&[Observation {
            at: vec![(40, 1.0)],
            value: [1.0, 2.0, 3.0],
            noise: isotropic(noise),
        }])
        .unwrap();
    let prior = gp.marginal_variance()[40][0];
    let after = post.marginal_variance()[40][0];
    // One landmark: σ²_post = σ²·s²/(σ² + s²), close to the noise when the prior is wide.
    let want = noise * prior / (noise + prior);
    assert!(
        (after - want).abs() < 1e-3 * want,
        "{after} vs {want} (prior {prior})"
    );
    assert!(after < noise);
}

#[test]
fn posterior_matches_dense_gp_regression() {
    let (mesh, k) = small_problem();
    let n = mesh.positions.len();
    let (gp, _) = build(&k, &mesh, 3 * n);
    let obs_v = [3usize, 31, 64];
    let values = [[1.0, -1.0, 0.5], [2.0, 0.0, -3.0], [-1.0, 4.0, 1.0]];
    let noise = 0.3;
    let obs: Vec<Observation> = obs_v
        .iter()
        .zip(values)
        .map(|(&v, value)| Observation {
            at: vec![(v as u32, 1.0)],
            value,
            noise: isotropic(noise),
        })
        .collect();
    let post = gp.posterior(&obs).unwrap();
    // Dense: the kernel is diagonal, so each coordinate is an independent scalar GP.
    let kk = scalar_matrix(&k, &mesh.positions, 0);
    let kll = Mat::from_fn(3, 3, |i, j| {
        kk[(obs_v[i], obs_v[j])] + if i == j { noise } else { 0.0 }
    });
    let kinv = kll.llt(Side::Lower).unwrap().inverse();
    for a in 0..3 {
        let y = Mat::from_fn(3, 1, |i, _| values[i][a]);
        let w = &kinv * &y;
        for v in 0..n {
            let mean: f64 = (0..3).map(|i| kk[(v, obs_v[i])] * w[(i, 0)]).sum();
            assert!(
                (post.mean[3 * v + a] - mean).abs() < 1e-4,
                "mean at {v},{a}: {} vs {mean}",
                post.mean[3 * v + a]
            );
            let mut var = kk[(v, v)];
            for i in 0..3 {
                for j in 0..3 {
                    var -= kk[(v, obs_v[i])] * kinv[(i, j)] * kk[(obs_v[j], v)];
                }
            }
            let got = post.marginal_variance()[v][a];
            assert!(
                (got - var).abs() < 1e-3 * kk[(v, v)],
                "variance at {v},{a}: {got} vs {var}"
            );
        }
    }
}

/// Mean over vertices of |u(x̄) − R u(x)| for mirror-image vertex pairs.
fn asymmetry(u: &[f64], mirror: &[usize]) -> f64 {
    let mut s = 0.0;
    for (v, &m) in mirror.iter().enumerate() {
        let d = [
            u[3 * m] + u[3 * v],
            u[3 * m + 1] - u[3 * v + 1],
            u[3 * m + 2] - u[3 * v + 2],
        ];
        s += (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    }
    s / mirror.len() as f64
}

#[test]
fn symmetric_kernel_samples_are_mirror_symmetric() {
    let n = 25;
    let mesh = common::symmetric_grid(n, 80.0);
    let mirror = common::grid_mirror(n);
    let inner = Kernel::bspline(-5) + 8.0 * Kernel::bspline(-4);
    let sym = Kernel::symmetric_x(inner.clone());
    let (gs, _) = build(&sym, &mesh, 300);
    // The yardstick is the antisymmetric kernel k(x, y) − R·k(x, ȳ), whose samples are the
    // antisymmetric parts v(x) − R·v(x̄) of plain samples v (positive scalings only in the algebra).
    let (gp, _) = build(&inner, &mesh, 300);
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let (mut a_sym, mut a_anti) = (0.0, 0.0);
    for _ in 0..8 {
        a_sym += asymmetry(&gs.sample(&mut rng), &mirror);
        // Antisymmetric part of a plain sample: v − R v(x̄), as asymmetric as a field can be.
        let v = gp.sample(&mut rng);
        let mut w = v.clone();
        for (i, &m) in mirror.iter().enumerate() {
            w[3 * i] = v[3 * i] + v[3 * m];
            w[3 * i + 1] = v[3 * i + 1] - v[3 * m + 1];
            w[3 * i + 2] = v[3 * i + 2] - v[3 * m + 2];
        }
        a_anti += asymmetry(&w, &mirror);
    }
    assert!(a_anti > 0.0);
    assert!(
        a_sym < 0.05 * a_anti,
        "symmetric samples' asymmetry {a_sym} vs antisymmetric {a_anti}"
    );
}

/// Energy of a field's second differences along grid rows around vertex `c` (fine-scale content).
fn roughness(u: &[f64], n: usize, cx: usize, cy: usize, r: usize) -> f64 {
    let mut e = 0.0;
    for y in cy - r..=cy + r {
        for x in cx - r..=cx + r {
            let v = y * n + x;
            for a in 0..3 {
                let d = u[3 * (v - 1) + a] - 2.0 * u[3 * v + a] + u[3 * (v + 1) + a];
                e += d * d;
            }
        }
    }
    e
}

#[test]
fn spatially_varying_samples_are_finer_around_the_eyes_than_on_the_cheeks() {
    let n = 41;
    let mesh = common::symmetric_grid(n, 80.0); // 4 mm spacing
    let eye = mesh.positions[30 * n + 28];
    let region = Region {
        name: "eye".into(),
        balls: vec![(eye, 10.0)],
        falloff: 20.0,
    };
    let k = 64.0 * Kernel::bspline(-5) + Kernel::weighted(region, 4.0 * Kernel::bspline(-2));
    let (gp, _) = build(&k, &mesh, 600);
    let mut rng = rand::rngs::StdRng::seed_from_u64(9);
    let (mut at_eye, mut at_cheek) = (0.0, 0.0);
    for _ in 0..10 {
        let u = gp.sample(&mut rng);
        at_eye += roughness(&u, n, 28, 30, 3);
        at_cheek += roughness(&u, n, 8, 10, 3);
    }
    assert!(
        at_eye > 10.0 * at_cheek,
        "fine-scale energy: eye {at_eye}, cheek {at_cheek}"
    );
}

#[test]
fn coefficients_invert_instance_and_logpdf_is_standard_normal() {
    let (mesh, k) = small_problem();
    let (gp, _) = build(&k, &mesh, 20);
    let alpha: Vec<f64> = (0..20).map(|i| (i as f64 * 0.37).sin()).collect();
    let back = gp.coefficients(&gp.instance(&alpha));
    for (a, b) in alpha.iter().zip(&back) {
        assert!((a - b).abs() < 1e-4);
    }
    let lp = gp.logpdf(&alpha);
    let want =
        -0.5 * alpha.iter().map(|a| a * a).sum::<f64>() - 10.0 * (2.0 * std::f64::consts::PI).ln();
    assert!((lp - want).abs() < 1e-12);
}

#[test]
fn nystrom_approaches_the_pivoted_cholesky_spectrum() {
    let mesh = common::symmetric_grid(20, 90.0);
    let k = Kernel::gaussian(40.0, 10.0);
    let (pc, _) = build(&k, &mesh, 300);
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let (ny, rep) = LowRankGp::nystrom(&k, &mesh, 150, 300, Backend::Auto, &mut rng).unwrap();
    assert!(rep.captured_fraction > 0.99, "{}", rep.captured_fraction);
    for i in 0..15 {
        let rel = (ny.variance[i] - pc.variance[i]).abs() / pc.variance[i];
        assert!(
            rel < 1e-2,
            "eigenvalue {i}: {} vs {}",
            ny.variance[i],
            pc.variance[i]
        );
    }
}

#[test]
fn coefficient_posterior_equals_the_rotated_posterior() {
    let (mesh, k) = small_problem();
    let (gp, _) = build(&k, &mesh, 120);
    let obs: Vec<Observation> = [(5u32, [2.0, 0.0, -1.0]), (44, [0.5, 3.0, 0.0])]
        .iter()
        .map(|&(v, value)| Observation {
            at: vec![(v, 1.0)],
            value,
            noise: isotropic(0.2),
        })
        .collect();
    let full = gp.posterior(&obs).unwrap();
    let cp = gp.coefficient_posterior(&obs).unwrap();
    let mean = gp.instance(&cp.alpha(&vec![0.0; gp.rank()]));
    for (a, b) in mean.iter().zip(&full.mean) {
        assert!((a - b).abs() < 1e-6);
    }
    // Marginal variance at a vertex: ‖rows of Φ·Λ^½·L‖², L applied to unit vectors.
    let r = gp.rank();
    let cols: Vec<Vec<f64>> = (0..r)
        .map(|j| {
            let mut e = vec![0.0; r];
            e[j] = 1.0;
            let a = cp.alpha(&e);
            a.iter().zip(&cp.mean).map(|(x, m)| x - m).collect()
        })
        .collect();
    let fv = full.marginal_variance();
    for v in [0usize, 5, 44, 80] {
        for a in 0..3 {
            let row = 3 * v + a;
            let var: f64 = cols
                .iter()
                .map(|c| {
                    (0..r)
                        .map(|k| gp.phi(k)[row] as f64 * gp.variance[k].sqrt() * c[k])
                        .sum::<f64>()
                        .powi(2)
                })
                .sum();
            assert!(
                (var - fv[v][a]).abs() < 1e-4 * fv[v][a].max(1e-3),
                "vertex {v}: {var} vs {}",
                fv[v][a]
            );
        }
    }
    // β for a given α round-trips.
    let alpha: Vec<f64> = (0..r).map(|i| (i as f64).cos()).collect();
    let back = cp.alpha(&cp.beta_for(&alpha));
    for (a, b) in alpha.iter().zip(&back) {
        assert!((a - b).abs() < 1e-6);
    }
}

#[test]
fn adding_a_low_rank_part_equals_the_dense_sum() {
    let mesh = common::symmetric_grid(8, 50.0);
    let n = mesh.positions.len();
    let k = Kernel::gaussian(30.0, 4.0);
    let fields: Vec<Vec<f64>> = (0..4)
        .map(|f| {
            mesh.positions
                .iter()
                .flat_map(|p| {
                    [
                        (p[0] * 0.05 + f as f64).sin(),
                        0.3 * f as f64,
                        (p[1] * 0.04).cos() * f as f64,
                    ]
                })
                .collect()
        })
        .collect();
    // The expression part as the prior builds it: centred fields scaled by 1/√(n−1).
    let nf = fields.len() as f64;
    let mean: Vec<f64> = (0..3 * n)
        .map(|i| fields.iter().map(|f| f[i]).sum::<f64>() / nf)
        .collect();
    let cols: Vec<Vec<f64>> = fields
        .iter()
        .map(|f| {
            f.iter()
                .zip(&mean)
                .map(|(v, m)| (v - m) / (nf - 1.0).sqrt())
                .collect()
        })
        .collect();
    let (gp, _) = build(&k, &mesh, 3 * n);
    let joint = gp.plus_low_rank(&cols, 3 * n).unwrap();
    // Dense reference: K + Σᵢ dᵢdᵢᵀ over all 3N coordinates.
    let pts: Vec<Point> = mesh.positions.iter().map(|&p| Point { p }).collect();
    let dense = Mat::from_fn(3 * n, 3 * n, |i, j| {
        let kij = k.k(pts[i / 3], pts[j / 3])[i % 3][j % 3];
        kij + cols.iter().map(|c| c[i] * c[j]).sum::<f64>()
    });
    let mut want: Vec<f64> = dense
        .self_adjoint_eigenvalues(Side::Lower)
        .unwrap()
        .into_iter()
        .collect();
    want.sort_by(|a, b| b.total_cmp(a));
    for i in 0..20 {
        let rel = (joint.variance[i] - want[i]).abs() / want[i];
        assert!(
            rel < 1e-4,
            "eigenvalue {i}: {} vs {}",
            joint.variance[i],
            want[i]
        );
    }
    let a = joint.marginal_variance();
    for v in 0..n {
        for c in 0..3 {
            let b = dense[(3 * v + c, 3 * v + c)];
            assert!(
                (a[v][c] - b).abs() < 1e-3 * b.max(1e-3),
                "vertex {v}: {} vs {b}",
                a[v][c]
            );
        }
    }
}
