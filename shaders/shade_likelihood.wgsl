// Per pixel of a 16 × 16 tile: perspective-correct normal and albedo, Lambertian SH shading, the
// colour transform, and the pixel's likelihood term (foreground Gaussian against the photo, minus
// the background density it replaces; with an occlusion prior ρ, never below ln ρ) and 1 go to `terms` (0, 0
// off the face) summed over strips of pixels, which `reduce.wgsl` sums further. CPU twin: render::shade.
@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<storage, read> screen: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> eye_normals: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> colors: array<f32>;
@group(0) @binding(4) var<storage, read> triangles: array<u32>;
@group(0) @binding(5) var<storage, read> ids: array<u32>;
@group(0) @binding(6) var<storage, read> photo: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> terms: array<vec2<f32>>;
// With view.offset.w = 1, the rendered colour (rgb, 1) of face pixels, (0, 0, 0, 0) elsewhere:
// for pictures and tests (the fit's evaluations leave it, saving the bandwidth).
@group(0) @binding(8) var<storage, read_write> rendered: array<vec4<f32>>;

fn albedo(v: u32) -> vec3<f32> {
    return vec3<f32>(colors[3u * v], colors[3u * v + 1u], colors[3u * v + 2u]);
}

fn term(x: u32, y: u32) -> f32 {
    let i = y * view.size.x + x;
    let id = ids[i];
    let t = view.size.z - id;
    let v0 = triangles[3u * t];
    let v1 = triangles[3u * t + 1u];
    let v2 = triangles[3u * t + 2u];
    let a = screen[v0];
    var b = screen[v1];
    var c = screen[v2];
    var area = edge(a, b, c.x, c.y);
    var swapped = false;
    if (area < 0.0) {
        let s = b;
        b = c;
        c = s;
        area = -area;
        swapped = true;
    }
    let px = f32(x) + 0.5;
    let py = f32(y) + 0.5;
    let l0 = edge(b, c, px, py) / area;
    let l1 = edge(c, a, px, py) / area;
    let l2 = edge(a, b, px, py) / area;
    let q0 = l0 * a.z;
    let q1 = l1 * b.z;
    let q2 = l2 * c.z;
    let sum = q0 + q1 + q2;
    // Barycentrics of the triangle's own vertices 0, 1, 2.
    var m = vec3<f32>(q0 / sum, q1 / sum, q2 / sum);
    if (swapped) {
        m = vec3<f32>(m.x, m.z, m.y);
    }
    var n = vec3<f32>(0.0);
    n += m.x * eye_normals[v0].xyz;
    n += m.y * eye_normals[v1].xyz;
    n += m.z * eye_normals[v2].xyz;
    var alb = vec3<f32>(0.0);
    alb += m.x * albedo(v0);
    alb += m.y * albedo(v1);
    alb += m.z * albedo(v2);
    let len = sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
    var u = vec3<f32>(0.0, 0.0, 1.0);
    if (len > 0.0) {
        u = n / len;
    }
    let poly = array<f32, 9>(1.0, u.y, u.z, u.x, u.x * u.y, u.y * u.z, 3.0 * u.z * u.z - 1.0, u.x * u.z, u.x * u.x - u.y * u.y);
    var shading = vec3<f32>(0.0);
    for (var j = 0u; j < 9u; j++) {
        shading += poly[j] * view.light[j].xyz;
    }
    let lit = alb * shading;
    let lum = 0.299 * lit.x + 0.587 * lit.y + 0.114 * lit.z;
    let g = view.gain_contrast;
    let col = clamp(g.xyz * (g.w * lit + (1.0 - g.w) * lum) + view.offset.xyz, vec3<f32>(0.0), vec3<f32>(1.0));
    if (view.offset.w != 0.0) {
        rendered[i] = vec4<f32>(col, 1.0);
    }
    let obs = photo[i];
    let d = col - obs.xyz;
    let fg = view.likelihood.x - (d.x * d.x + d.y * d.y + d.z * d.z) * view.likelihood.y;
    let bg = obs.w;
    if (view.likelihood.w != 0.0) {
        return max(fg, bg + view.likelihood.z) - bg;
    }
    return fg - bg;
}

// Pixels per invocation, summed locally: the per-pixel buffer and most of the reduction go.
const STRIP: u32 = 8u;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let inv = flat_id(gid, nw, 64u);
    let n = view.size.x * view.size.y;
    let start = inv * STRIP;
    if (start >= n) {
        return;
    }
    var s = vec2<f32>(0.0);
    for (var i = start; i < min(start + STRIP, n); i++) {
        if (ids[i] != 0u) {
            s += vec2<f32>(term(i % view.size.x, i / view.size.x), 1.0);
        } else if (view.offset.w != 0.0) {
            rendered[i] = vec4<f32>(0.0);
        }
    }
    terms[inv] = s;
}
