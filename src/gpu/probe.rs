//! Detects drivers that silently cut shader loops short (Mesa 22.3's lavapipe stops every invocation
//! after 65535 loop iterations in total, with no error). Run before trusting any GPU result.
//!
//! The loop body hashes values read from a buffer, so no compiler can replace the loop by its
//! closed form (as it may for `count += 1`, which would hide a truncating driver).

use super::{Binding, Context};
use crate::error::Result;

const SHADER: &str = r#"
@group(0) @binding(0) var<uniform> n: vec4<u32>;
@group(0) @binding(1) var<storage, read> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> out: array<u32>;
@compute @workgroup_size(1)
fn main() {
    var count = 0u;
    var h = 2166136261u;
    for (var i = 0u; i < n.x; i++) {
        h = (h ^ data[i & 15u]) * 16777619u;
        count += 1u;
    }
    out[0] = count;
    out[1] = h;
}
"#;

/// The buffer the loop reads (any values that differ).
const DATA: [u32; 16] = [
    3, 141, 59, 26, 535, 89, 79, 323, 846, 26, 43, 383, 279, 502, 884, 197,
];

/// The hash the shader computes after `n` iterations, on the host.
pub fn expected_hash(n: u32) -> u32 {
    let mut h = 2166136261u32;
    for i in 0..n {
        h = (h ^ DATA[(i & 15) as usize]).wrapping_mul(16777619);
    }
    h
}

/// How many iterations a single invocation completed of a loop asked to run `n` times, and the
/// hash of the values its body read.
pub fn loop_count(ctx: &Context, n: u32) -> Result<(u32, u32)> {
    let pipeline = ctx.pipeline(
        SHADER,
        &[Binding::Uniform, Binding::Read, Binding::ReadWrite],
    )?;
    let u = ctx.uniform(&[n, 0u32, 0, 0]);
    let data = ctx.storage(&DATA)?;
    let out = ctx.output(8);
    let bytes = ctx.run(&pipeline, &[&u, &data, &out], [1, 1, 1], &out, 8)?;
    Ok((
        bytemuck::pod_read_unaligned(&bytes[..4]),
        bytemuck::pod_read_unaligned(&bytes[4..8]),
    ))
}

/// Err if the driver truncates long loops.
pub fn check_loops(ctx: &Context) -> Result<()> {
    let n = 200_000;
    let (got, hash) = loop_count(ctx, n)?;
    if got != n || hash != expected_hash(n) {
        return Err(crate::error::Error::gpu(format!(
            "the GPU driver {} stopped a {n}-iteration shader loop after {got}: results would be wrong \
             (Mesa < 25 lavapipe does this; install mesa-vulkan-drivers from bookworm-backports)",
            ctx.describe()
        )));
    }
    Ok(())
}
