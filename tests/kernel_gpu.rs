//! The kernel-matrix shader equals its CPU twin for every kernel type, on whatever Vulkan device is
//! present (lavapipe in CI). Without a device these tests fail loudly rather than pass vacuously,
//! unless FACEMORPH_BACKEND=cpu says the CPU-only run is intended.

mod common;

use facemorph::gpu::Backend;
use facemorph::kernel::matrix::KernelMatrix;
use facemorph::kernel::{region::Region, vertex_points, Kernel};

/// Points rounded to f32 so both sides start from identical inputs.
fn points(n: usize) -> Vec<[f64; 3]> {
    common::box_points(n, 7)
        .into_iter()
        .map(|p| p.map(|v| v as f32 as f64))
        .collect()
}

fn compare(kernel: &Kernel, name: &str) {
    let pts = points(300);
    let vp = vertex_points(&pts);
    let gpu = KernelMatrix::new(kernel, &vp, Backend::Gpu).expect("gpu kernel matrix");
    let cpu = KernelMatrix::new(kernel, &vp, Backend::Cpu).expect("cpu kernel matrix");
    let cols: Vec<u32> = (0..300).step_by(7).collect();
    let g = gpu.block(0, 300, &cols).expect("gpu block");
    let c = cpu.block(0, 300, &cols).expect("cpu block");
    let scale = c.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0, "{name}: kernel is identically zero");
    let mut worst = 0.0f64;
    for (a, b) in g.iter().zip(&c) {
        // Relative to the entry; entries below 1% of the kernel's largest are measured against that
        // 1%, since f32 cannot resolve 1e-5 of a value formed by cancellation (k − R·k at the plane).
        let err = (a - b).abs() / b.abs().max(1e-2 * scale);
        worst = worst.max(err);
    }
    assert!(
        worst < 1e-5,
        "{name}: GPU differs from the CPU twin by {worst:e} (relative)"
    );
    // A block away from row 0 goes through the same tiling path.
    let g2 = gpu.block(100, 50, &cols[..3]).unwrap();
    let c2 = cpu.block(100, 50, &cols[..3]).unwrap();
    for (a, b) in g2.iter().zip(&c2) {
        assert!(
            (a - b).abs() <= 1e-5 * b.abs().max(1e-2 * scale),
            "{name}: offset block differs"
        );
    }
}

fn eye_region() -> Region {
    Region {
        name: "eye".into(),
        balls: vec![([30.0, 40.0, 60.0], 10.0), ([-30.0, 40.0, 60.0], 10.0)],
        falloff: 40.0,
    }
}

#[test]
fn gaussian() {
    if common::gpu_available() {
        compare(&Kernel::gaussian(30.0, 10.0), "gaussian");
    }
}

#[test]
fn bspline_every_level() {
    if common::gpu_available() {
        for level in -6..=-2 {
            compare(&Kernel::bspline(level), &format!("bspline level {level}"));
        }
    }
}

#[test]
fn spatially_varying() {
    if common::gpu_available() {
        let k =
            Kernel::weighted(eye_region(), 10.0 * Kernel::bspline(-3)) + 64.0 * Kernel::bspline(-5);
        compare(&k, "spatially varying");
    }
}

#[test]
fn symmetric_axis_and_oblique_plane() {
    if common::gpu_available() {
        compare(
            &Kernel::symmetric_x(Kernel::gaussian(20.0, 3.0)),
            "symmetric x",
        );
        let n = [0.6, 0.0, 0.8];
        let k = Kernel::Symmetric {
            normal: n,
            offset: 5.0,
            inner: Box::new(Kernel::bspline(-4)),
        };
        compare(&k, "symmetric oblique");
    }
}

#[test]
fn sums_products_and_scaling() {
    if common::gpu_available() {
        let k =
            0.5 * (Kernel::gaussian(40.0, 2.0) * Kernel::gaussian(80.0, 1.0)) + Kernel::bspline(-4);
        compare(&k, "algebra");
    }
}

#[test]
fn face_prior_composition() {
    if common::gpu_available() {
        let inner = Kernel::Sum(vec![
            128.0 * Kernel::bspline(-6),
            Kernel::weighted(eye_region(), 10.0 * Kernel::bspline(-3)),
        ]);
        let k = 0.7 * Kernel::symmetric_x(inner.clone()) + 0.3 * inner;
        compare(&k, "face prior");
    }
}

#[test]
fn tiled_features_and_outputs_give_the_same_blocks() {
    if common::gpu_available() {
        let k = 0.7 * Kernel::symmetric_x(Kernel::bspline(-4) + Kernel::gaussian(30.0, 2.0))
            + 0.3 * Kernel::bspline(-5);
        let vp = vertex_points(&points(300));
        let whole = KernelMatrix::new(&k, &vp, Backend::Gpu).unwrap();
        // ~37 points per feature tile and ~3 rows per output: many tiles and dispatches.
        let tiny = KernelMatrix::with_tile_bytes(
            &k,
            &vp,
            Backend::Gpu,
            Some(4 * 37 * k.feature_len() as u64),
        )
        .unwrap();
        let cols = [0u32, 150, 299];
        for (r0, n) in [(0, 300), (30, 100), (290, 10)] {
            assert_eq!(
                whole.block(r0, n, &cols).unwrap(),
                tiny.block(r0, n, &cols).unwrap(),
                "rows {r0}..{}",
                r0 + n
            );
        }
    }
}

#[test]
fn driver_does_not_truncate_loops() {
    if common::gpu_available() {
        let ctx = facemorph::gpu::context().unwrap();
        let n = 300_000;
        assert_eq!(
            facemorph::gpu::probe::loop_count(ctx, n).unwrap(),
            (n, facemorph::gpu::probe::expected_hash(n)),
            "driver {} truncates shader loops",
            ctx.describe()
        );
    }
}
