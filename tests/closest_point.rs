//! Closest points on a target mesh: the host BVH traversal (the CPU twin) equals brute force, the
//! GPU shader equals the twin, boundary flags and distances are right, and queries the shader
//! cannot finish within its visit cap still come back right through the host fallback.
//! GPU comparisons fail without a device unless FACEMORPH_BACKEND=cpu says a CPU-only run is meant.

mod common;

use facemorph::closest_point::gpu::{closest_all_auto, ClosestPointGpu, GpuOptions};
use facemorph::closest_point::{Closest, SurfaceIndex};
use facemorph::mesh::TriangleMesh;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use std::time::Instant;

fn real_mesh(rel: &str) -> Option<TriangleMesh> {
    let Some(dir) = common::shared_data() else {
        eprintln!("note: no shared data folder; skipping {rel}");
        return None;
    };
    let path = dir.join(rel);
    if !path.is_file() {
        eprintln!("note: {} missing; skipping", path.display());
        return None;
    }
    Some(TriangleMesh::read(&path).expect("read shared mesh"))
}

/// A closed UV sphere (no boundary).
fn sphere(center: [f64; 3], r: f64, n_lat: usize, n_lon: usize) -> TriangleMesh {
    let mut positions = vec![[center[0], center[1], center[2] + r]];
    for i in 1..n_lat {
        let th = std::f64::consts::PI * i as f64 / n_lat as f64;
        for j in 0..n_lon {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / n_lon as f64;
            positions.push([
                center[0] + r * th.sin() * ph.cos(),
                center[1] + r * th.sin() * ph.sin(),
                center[2] + r * th.cos(),
            ]);
        }
    }
    positions.push([center[0], center[1], center[2] - r]);
    let south = (positions.len() - 1) as u32;
    let ring = |i: usize, j: usize| (1 + (i - 1) * n_lon + j % n_lon) as u32;
    let mut triangles = Vec::new();
    for j in 0..n_lon {
        triangles.push([0, ring(1, j), ring(1, j + 1)]);
        triangles.push([ring(n_lat - 1, j), south, ring(n_lat - 1, j + 1)]);
    }
    for i in 1..n_lat - 1 {
        for j in 0..n_lon {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j),
                ring(i + 1, j + 1),
            );
            triangles.push([a, c, d]);
            triangles.push([a, d, b]);
        }
    }
    TriangleMesh::new(positions, triangles).expect("valid sphere")
}

/// Queries in and around the mesh's box, near its surface, and far away.
fn queries(mesh: &TriangleMesh, n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = StdRng::seed_from_u64(seed);
    let (lo, hi) = mesh.bounding_box();
    let diag = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    let center: [f64; 3] = std::array::from_fn(|k| 0.5 * (lo[k] + hi[k]));
    let near = mesh.sample_surface(n, &mut rng);
    let noise = Normal::new(0.0, 0.01 * diag).unwrap();
    let unit = Normal::new(0.0, 1.0).unwrap();
    (0..n)
        .map(|i| match i % 10 {
            // Uniform in the box grown by 20% on each side.
            0..=4 => std::array::from_fn(|k| {
                let w = hi[k] - lo[k];
                lo[k] - 0.2 * w + 1.4 * w * rng.random::<f64>()
            }),
            // Near the surface.
            5..=8 => {
                let p = near[i].0;
                std::array::from_fn(|k| p[k] + noise.sample(&mut rng))
            }
            // Far away: 3 to 30 box diagonals out.
            _ => {
                let d: [f64; 3] = std::array::from_fn(|_| unit.sample(&mut rng));
                let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let r = diag * rng.random_range(3.0..30.0);
                std::array::from_fn(|k| center[k] + r * d[k] / len)
            }
        })
        .collect()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// Host traversal == brute force (1e-9), and on a GPU: shader == host (f32 tolerance), the shader's
/// triangle is a nearest one, and the refined `closest_all_auto` answers == host.
fn compare_all(mesh: &TriangleMesh, name: &str, n: usize) {
    let target = SurfaceIndex::new(mesh).expect("target");
    let qs = queries(mesh, n, 42);
    let t = Instant::now();
    let brute: Vec<([f64; 3], u32, f64)> = qs.par_iter().map(|&p| mesh.closest_point(p)).collect();
    let t_brute = t.elapsed();
    let t = Instant::now();
    let cpu = target.closest_all(&qs);
    let t_cpu = t.elapsed();
    let mut worst = 0.0f64;
    for (i, (c, b)) in cpu.iter().zip(&brute).enumerate() {
        let err = (c.distance - b.2).abs();
        worst = worst.max(err);
        assert!(
            err <= 1e-9 * (1.0 + b.2),
            "{name}: query {i} {:?}: BVH distance {} vs brute force {} (triangles {} / {})",
            qs[i],
            c.distance,
            b.2,
            c.triangle,
            b.1
        );
        // The reported point is on the reported triangle and at the reported distance.
        let tri = mesh.triangles[c.triangle as usize].map(|v| mesh.positions[v as usize]);
        let interp: [f64; 3] =
            std::array::from_fn(|k| (0..3).map(|j| c.bary[j] * tri[j][k]).sum::<f64>());
        assert!(dist(interp, c.point) <= 1e-9 * (1.0 + c.distance));
        assert!((dist(qs[i], c.point) - c.distance).abs() <= 1e-12 * (1.0 + c.distance));
        assert!((c.bary.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
    eprintln!(
        "{name}: {} triangles, {n} queries: BVH == brute force (worst {worst:.1e}); \
         BVH {:.1} ms, brute force {:.0} ms (rayon)",
        mesh.triangles.len(),
        t_cpu.as_secs_f64() * 1e3,
        t_brute.as_secs_f64() * 1e3
    );

    if !common::gpu_available() {
        return;
    }
    let gpu = ClosestPointGpu::new(&target).expect("gpu target");
    let raw = gpu.query(&qs).expect("gpu query");
    assert_eq!(raw.len(), qs.len());
    let mut worst_rel = 0.0f64;
    let mut max_visits = 0;
    for (i, (g, c)) in raw.iter().zip(&cpu).enumerate() {
        assert!(
            g.complete,
            "{name}: query {i} incomplete ({} visits)",
            g.visits
        );
        max_visits = max_visits.max(g.visits);
        let tol = 1e-4 * c.distance.max(1.0);
        let err = (g.distance as f64 - c.distance).abs();
        worst_rel = worst_rel.max(err / c.distance.max(1.0));
        assert!(
            err <= tol,
            "{name}: query {i} {:?}: GPU distance {} vs CPU {}",
            qs[i],
            g.distance,
            c.distance
        );
        // The shader's triangle is a nearest one (ties allowed).
        let on_t = target.closest_on_triangle(qs[i], g.triangle);
        assert!(
            (on_t.distance - c.distance).abs() <= tol,
            "{name}: query {i}: GPU triangle {} is {} away, the nearest {} ({})",
            g.triangle,
            on_t.distance,
            c.distance,
            c.triangle
        );
        // Its point and barycentrics agree with each other.
        let fin = target.finish(qs[i], g.triangle, g.bary.map(|v| v as f64));
        assert!(dist(fin.point, g.point) <= 1e-4 * c.distance.max(1.0) + 1e-3);
    }
    let auto = closest_all_auto(&target, Some(&gpu), &qs).expect("auto");
    let mut exact = 0;
    for (i, (a, c)) in auto.iter().zip(&cpu).enumerate() {
        assert!((a.distance - c.distance).abs() <= 1e-5 * c.distance.max(1.0));
        if (a.distance - c.distance).abs() <= 1e-9 * (1.0 + c.distance) {
            exact += 1;
        }
        if a.triangle == c.triangle {
            assert_eq!(a.on_boundary, c.on_boundary, "{name}: query {i}");
        }
    }
    assert!(
        exact * 100 >= qs.len() * 99,
        "{name}: only {exact}/{} refined GPU answers equal the CPU's",
        qs.len()
    );
    eprintln!(
        "{name}: GPU == CPU (worst relative {worst_rel:.1e}, max {max_visits} visits); \
         refined: {exact}/{} exact",
        qs.len()
    );
}

#[test]
fn synthetic_grid_and_sphere_match_brute_force_and_gpu() {
    compare_all(&common::symmetric_grid(60, 80.0), "grid 60x60", 10_000);
    compare_all(&sphere([3.0, -2.0, 50.0], 40.0, 40, 60), "sphere", 10_000);
    // Tiny meshes: a root that is a leaf.
    let one = TriangleMesh::new(
        vec![[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 1.0]],
        vec![[0, 1, 2]],
    )
    .unwrap();
    compare_all(&one, "one triangle", 500);
}

#[test]
fn real_scans_match_brute_force_and_gpu() {
    let mut any = false;
    for rel in ["menpo3d/james.obj", "meshmonk/DemoFace_10K.obj"] {
        if let Some(mesh) = real_mesh(rel) {
            compare_all(&mesh, rel, 10_000);
            any = true;
        }
    }
    if !any {
        eprintln!("note: no real scan found; the synthetic test still ran");
    }
}

#[test]
fn non_finite_queries_find_no_triangle() {
    let mesh = common::symmetric_grid(10, 80.0);
    let target = SurfaceIndex::new(&mesh).unwrap();
    let nan = target.closest([f64::NAN, 0.0, 0.0]);
    assert_eq!(nan.triangle, u32::MAX);
    assert!(nan.distance.is_nan());
    let inf = target.closest([0.0, f64::INFINITY, 0.0]);
    assert_eq!(inf.triangle, u32::MAX);
    assert_eq!(inf.distance, f64::INFINITY);
    if common::gpu_available() {
        let gpu = ClosestPointGpu::new(&target).unwrap();
        let qs = [
            [f64::NAN, 0.0, 0.0],
            [0.0, 0.0, 60.0],
            [0.0, f64::INFINITY, 0.0],
        ];
        let raw = gpu.query(&qs).unwrap();
        assert!(!raw[0].complete && raw[1].complete && !raw[2].complete);
        let auto = closest_all_auto(&target, Some(&gpu), &qs).unwrap();
        assert_eq!(auto[0].triangle, u32::MAX);
        assert_eq!(auto[1], target.closest(qs[1]));
        assert_eq!(auto[2].distance, f64::INFINITY);
    }
}

#[test]
fn mesh_without_triangles_is_an_error() {
    let empty = TriangleMesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0]], vec![]).unwrap();
    let err = SurfaceIndex::new(&empty)
        .err()
        .expect("no triangles must fail");
    assert!(err.to_string().contains("no triangles"), "{err}");
}

/// Distance from each vertex to the nearest boundary vertex, by brute force.
fn brute_vertex_boundary_distance(mesh: &TriangleMesh) -> Vec<f64> {
    let b = mesh.boundary_vertices();
    let bp: Vec<[f64; 3]> = (0..mesh.positions.len())
        .filter(|&v| b[v])
        .map(|v| mesh.positions[v])
        .collect();
    mesh.positions
        .iter()
        .map(|&p| bp.iter().map(|&q| dist(p, q)).fold(f64::INFINITY, f64::min))
        .collect()
}

fn check_boundary_distance(target: &SurfaceIndex, brute: &[f64], c: &Closest) {
    let tri = target.mesh().triangles[c.triangle as usize];
    let expect: f64 = (0..3).map(|k| c.bary[k] * brute[tri[k] as usize]).sum();
    assert!(
        (c.boundary_distance - expect).abs() <= 1e-9 * (1.0 + expect),
        "boundary distance {} vs {expect}",
        c.boundary_distance
    );
}

#[test]
fn boundary_flags_and_distances_on_an_open_grid() {
    let n = 41;
    let hw = 80.0;
    let mesh = common::symmetric_grid(n, hw);
    let target = SurfaceIndex::new(&mesh).unwrap();
    assert!(target.has_boundary());
    let brute = brute_vertex_boundary_distance(&mesh);
    for (a, b) in target.vertex_boundary_distance().iter().zip(&brute) {
        assert!((a - b).abs() <= 1e-12 * (1.0 + b), "{a} vs {b}");
    }
    let mut rng = StdRng::seed_from_u64(5);
    let z = |x: f64, y: f64| 60.0 - (x * x + 0.5 * y * y) / 200.0;
    // Beyond the rim (outside |x| <= hw or |y| <= hw): closest point on the boundary.
    let mut beyond = Vec::new();
    for _ in 0..2000 {
        let along = rng.random_range(-1.5 * hw..1.5 * hw);
        let out = hw + rng.random_range(1.0..40.0);
        let side = rng.random_range(0..4);
        let (x, y) = match side {
            0 => (out, along),
            1 => (-out, along),
            2 => (along, out),
            _ => (along, -out),
        };
        // Below the rim's height: above it, the closest point of a query just outside the
        // (downward-curving) grid can be inside it.
        let below = rng.random_range(-10.0..0.0);
        beyond.push([x, y, z(x.clamp(-hw, hw), y.clamp(-hw, hw)) + below]);
    }
    // Above the middle: well inside.
    let middle: Vec<[f64; 3]> = (0..2000)
        .map(|_| {
            let x = rng.random_range(-0.6 * hw..0.6 * hw);
            let y = rng.random_range(-0.6 * hw..0.6 * hw);
            [x, y, z(x, y) + rng.random_range(-3.0..3.0)]
        })
        .collect();
    let b = target.closest_all(&beyond);
    for (p, c) in beyond.iter().zip(&b) {
        assert!(c.on_boundary, "{p:?} -> {c:?} should be on the boundary");
        assert_eq!(c.boundary_distance, 0.0, "{p:?} -> {c:?}");
    }
    let m = target.closest_all(&middle);
    let cell = 2.0 * hw / (n - 1) as f64;
    for (p, c) in middle.iter().zip(&m) {
        assert!(!c.on_boundary, "{p:?} -> {c:?}");
        check_boundary_distance(&target, &brute, c);
        // Roughly the distance to the rim in the plane (the surface is gently curved).
        let rim = hw - p[0].abs().max(p[1].abs());
        assert!(c.boundary_distance >= 0.8 * rim - cell && c.boundary_distance > 8.0);
    }

    // The same through the GPU and `finish`.
    if common::gpu_available() {
        let gpu = ClosestPointGpu::new(&target).unwrap();
        for (qs, cpu) in [(&beyond, &b), (&middle, &m)] {
            let auto = closest_all_auto(&target, Some(&gpu), qs).unwrap();
            let raw = gpu.query(qs).unwrap();
            for ((a, c), g) in auto.iter().zip(cpu).zip(&raw) {
                assert_eq!(a.on_boundary, c.on_boundary);
                // A near-tie across an interior edge may put the GPU on the neighbouring
                // triangle, ~1e-5 mm away: the interpolated distance moves by as much.
                assert!(
                    (a.boundary_distance - c.boundary_distance).abs() < 1e-3,
                    "{a:?} vs {c:?}"
                );
                let f = target.finish([0.0; 3], g.triangle, g.bary.map(|v| v as f64));
                assert_eq!(f.on_boundary, c.on_boundary);
            }
        }
    }
}

#[test]
fn holes_are_boundary_and_closed_meshes_have_none() {
    // A grid with a square hole in the middle: a query above the hole's centre lands on its rim.
    let n = 41;
    let full = common::symmetric_grid(n, 80.0);
    let cell = 160.0 / (n - 1) as f64;
    let triangles: Vec<[u32; 3]> = full
        .triangles
        .iter()
        .copied()
        .filter(|t| {
            let c: [f64; 3] = std::array::from_fn(|k| {
                t.iter()
                    .map(|&v| full.positions[v as usize][k])
                    .sum::<f64>()
                    / 3.0
            });
            !(c[0].abs() < 3.0 * cell && c[1].abs() < 3.0 * cell)
        })
        .collect();
    let holed = TriangleMesh::new(full.positions.clone(), triangles).unwrap();
    let target = SurfaceIndex::new(&holed).unwrap();
    let brute = brute_vertex_boundary_distance(&holed);
    let c = target.closest([0.0, 0.0, 60.0]);
    assert!(c.on_boundary && c.boundary_distance == 0.0, "{c:?}");
    // 8 mm from the hole's rim, boundary distance ~8 (rim vertices 2 cells = 8 mm away).
    let c = target.closest([3.0 * cell + 8.0, 0.0, 60.0]);
    assert!(!c.on_boundary);
    check_boundary_distance(&target, &brute, &c);
    assert!((c.boundary_distance - 8.0).abs() < 1.0, "{c:?}");

    let ball = sphere([0.0; 3], 50.0, 20, 30);
    let target = SurfaceIndex::new(&ball).unwrap();
    assert!(!target.has_boundary());
    for p in queries(&ball, 500, 3) {
        let c = target.closest(p);
        assert!(!c.on_boundary);
        assert_eq!(c.boundary_distance, f64::INFINITY);
    }
}

#[test]
fn visit_cap_and_tiling_fall_back_to_the_host() {
    if !common::gpu_available() {
        return;
    }
    let mesh = common::symmetric_grid(60, 80.0);
    let target = SurfaceIndex::new(&mesh).unwrap();
    let qs = queries(&mesh, 3000, 9);
    let cpu = target.closest_all(&qs);
    for cap in [0, 3, 40] {
        let opts = GpuOptions {
            max_visits: cap,
            tile_queries: Some(257),
        };
        let gpu = ClosestPointGpu::with_options(&target, opts).unwrap();
        let raw = gpu.query(&qs).unwrap();
        let incomplete = raw.iter().filter(|g| !g.complete).count();
        if cap < 10 {
            assert_eq!(
                incomplete,
                qs.len(),
                "cap {cap}: every query needs more visits"
            );
        } else {
            assert!(
                incomplete > 0 && incomplete < qs.len(),
                "cap {cap}: {incomplete} incomplete queries: want some, not all"
            );
        }
        assert!(raw.iter().all(|g| g.visits <= cap));
        let auto = closest_all_auto(&target, Some(&gpu), &qs).unwrap();
        for (i, (a, c)) in auto.iter().zip(&cpu).enumerate() {
            assert!(
                (a.distance - c.distance).abs() <= 1e-5 * c.distance.max(1.0),
                "cap {cap}: query {i}: {} vs {}",
                a.distance,
                c.distance
            );
        }
        eprintln!("cap {cap}: {incomplete}/{} redone on the host", qs.len());
    }
    // Tiled dispatches without a cap give the same answers as one dispatch.
    let one = ClosestPointGpu::new(&target).unwrap().query(&qs).unwrap();
    let tiled = ClosestPointGpu::with_options(
        &target,
        GpuOptions {
            tile_queries: Some(100),
            ..Default::default()
        },
    )
    .unwrap()
    .query(&qs)
    .unwrap();
    assert_eq!(one, tiled);
}
