// Kernel matrix block: out[(c * n_rows + r) * 9 + 3 * a + b] = k(x_{row0 + r}, y_c)[a][b].
// The kernel's node functions (generated from the kernel tree, see src/kernel/wgsl.rs) are appended
// below this template; `kernel_root` is replaced by the root node's name.
// Row features come from one tile of the point set (each tile under the 128 MiB binding limit),
// column features from a small per-dispatch buffer. Each invocation computes one 3×3 entry; its
// only loop is the fixed 4×4 B-spline window, so the per-invocation loop count is bounded by
// construction.

struct Params {
    n_rows: u32,
    // First row of this dispatch, relative to the tile's first point.
    row0: u32,
    n_cols: u32,
    feat_len: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> feats: array<f32>;
@group(0) @binding(2) var<storage, read> col_feats: array<f32>;
@group(0) @binding(3) var<storage, read_write> out: array<f32>;

fn fx(i: u32) -> f32 {
    return feats[i];
}

fn fy(i: u32) -> f32 {
    return col_feats[i];
}

fn diag3(v: f32) -> mat3x3<f32> {
    return mat3x3<f32>(vec3<f32>(v, 0.0, 0.0), vec3<f32>(0.0, v, 0.0), vec3<f32>(0.0, 0.0, v));
}

// One axis of the cubic B-spline kernel: Σ over the knots both 4-wide basis windows share.
fn bspline_dim(ox: u32, oy: u32) -> f32 {
    let o = i32(fy(oy) - fx(ox));
    var s = 0.0;
    for (var a = 0; a < 4; a++) {
        let b = a - o;
        if (b >= 0 && b < 4) {
            s += fx(ox + 1u + u32(a)) * fy(oy + 1u + u32(b));
        }
    }
    return s;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = gid.x;
    let c = gid.y;
    if (r >= params.n_rows || c >= params.n_cols) {
        return;
    }
    let ox = (params.row0 + r) * params.feat_len;
    let oy = c * params.feat_len;
    let m = kernel_root(ox, oy);
    let base = (c * params.n_rows + r) * 9u;
    for (var a = 0u; a < 3u; a++) {
        for (var b = 0u; b < 3u; b++) {
            out[base + 3u * a + b] = m[b][a];
        }
    }
}
