//! Detects drivers that silently cut shader loops short (Mesa 22.3's lavapipe stops every invocation
//! after 65535 loop iterations in total, with no error). Run before trusting any GPU result.

use super::{Binding, Context};
use crate::error::Result;

const SHADER: &str = r#"
@group(0) @binding(0) var<uniform> n: vec4<u32>;
@group(0) @binding(1) var<storage, read_write> out: array<u32>;
@compute @workgroup_size(1)
fn main() {
    var count = 0u;
    for (var i = 0u; i < n.x; i++) {
        count += 1u;
    }
    out[0] = count;
}
"#;

/// How many iterations a single invocation completed of a loop asked to run `n` times.
pub fn loop_count(ctx: &Context, n: u32) -> Result<u32> {
    let pipeline = ctx.pipeline(SHADER, &[Binding::Uniform, Binding::ReadWrite])?;
    let u = ctx.uniform(&[n, 0u32, 0, 0]);
    let out = ctx.output(4);
    let bytes = ctx.run(&pipeline, &[&u, &out], [1, 1, 1], &out, 4)?;
    Ok(bytemuck::pod_read_unaligned(&bytes[..4]))
}

/// Err if the driver truncates long loops.
pub fn check_loops(ctx: &Context) -> Result<()> {
    let n = 200_000;
    let got = loop_count(ctx, n)?;
    if got != n {
        crate::bail!(
            "the GPU driver {} stopped a {n}-iteration shader loop after {got}: results would be wrong \
             (Mesa < 25 lavapipe does this; install mesa-vulkan-drivers from bookworm-backports)",
            ctx.describe()
        );
    }
    Ok(())
}
