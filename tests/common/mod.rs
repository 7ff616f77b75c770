//! Helpers shared by the integration tests.
#![allow(dead_code)]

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
    let mut triangles = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = (j * n + i) as u32;
            let b = a + 1;
            let c = a + n as u32;
            let d = c + 1;
            triangles.push([a, b, d]);
            triangles.push([a, d, c]);
        }
    }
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
