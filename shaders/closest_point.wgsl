// Closest point on a triangle mesh, one invocation per query: nearest-first traversal of the
// flattened BVH (`FlatBvh`, src/closest_point/bvh.rs; its CPU twin is src/closest_point/traverse.rs)
// and Ericson's exact point–triangle closest point, in f32, coordinates relative to the mesh's box
// centre.
//
// The traversal is bounded: at most `max_visits` stack pops per invocation (each leaf tests at most
// 255 triangles, 8 with the builder's settings), and a stack of STACK_SIZE entries. A query that
// runs out of either is reported incomplete (status != 1) for the host to redo, never silently
// answered wrong.

struct Params {
    n_queries: u32,
    max_visits: u32,
    _pad0: u32,
    _pad1: u32,
}

// Inner node: children at `first` and `first + 1` (count == 0); leaf: slots first .. first + count.
struct Node {
    lo: vec3<f32>,
    first: u32,
    hi: vec3<f32>,
    count: u32,
}

struct Out {
    point: vec3<f32>,
    distance: f32,
    bary: vec3<f32>,
    // Leaf slot of the closest triangle (the host maps it to the mesh triangle).
    slot: u32,
    // 1 complete, 0 visit cap reached, 2 stack overflow.
    status: u32,
    visits: u32,
    _pad0: u32,
    _pad1: u32,
}

// Replaced by the host with max(BVH depth + 2, 8), rounded up to a multiple of 8.
const STACK_SIZE: u32 = 64u;
const BIG: f32 = 3.0e38;

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> nodes: array<Node>;
// Three corners per leaf slot (w unused).
@group(0) @binding(2) var<storage, read> tris: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> queries: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> out: array<Out>;

struct Hit {
    q: vec3<f32>,
    bary: vec3<f32>,
}

fn box_d2(p: vec3<f32>, lo: vec3<f32>, hi: vec3<f32>) -> f32 {
    let d = max(max(lo - p, p - hi), vec3<f32>(0.0));
    return dot(d, d);
}

fn segment_t(p: vec3<f32>, a: vec3<f32>, b: vec3<f32>) -> f32 {
    let ab = b - a;
    let len2 = dot(ab, ab);
    if (len2 > 0.0) {
        return clamp(dot(p - a, ab) / len2, 0.0, 1.0);
    }
    return 0.0;
}

// Fallback for slivers whose area rounds away: the nearest of the three edges.
fn closest_on_edges(p: vec3<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>) -> Hit {
    let t_ab = segment_t(p, a, b);
    let t_bc = segment_t(p, b, c);
    let t_ca = segment_t(p, c, a);
    let q_ab = a + t_ab * (b - a);
    let q_bc = b + t_bc * (c - b);
    let q_ca = c + t_ca * (a - c);
    var best = Hit(q_ab, vec3<f32>(1.0 - t_ab, t_ab, 0.0));
    var best_d = dot(p - q_ab, p - q_ab);
    let d_bc = dot(p - q_bc, p - q_bc);
    if (d_bc < best_d) {
        best = Hit(q_bc, vec3<f32>(0.0, 1.0 - t_bc, t_bc));
        best_d = d_bc;
    }
    if (dot(p - q_ca, p - q_ca) < best_d) {
        best = Hit(q_ca, vec3<f32>(t_ca, 0.0, 1.0 - t_ca));
    }
    return best;
}

// Ericson, Real-Time Collision Detection, 5.1.5; the same branches as mesh::point_triangle_closest.
fn point_triangle(p: vec3<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>) -> Hit {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if (d1 <= 0.0 && d2 <= 0.0) {
        return Hit(a, vec3<f32>(1.0, 0.0, 0.0));
    }
    let bp = p - b;
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if (d3 >= 0.0 && d4 <= d3) {
        return Hit(b, vec3<f32>(0.0, 1.0, 0.0));
    }
    let vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
        let v = d1 / (d1 - d3);
        return Hit(a + v * ab, vec3<f32>(1.0 - v, v, 0.0));
    }
    let cp = p - c;
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if (d6 >= 0.0 && d5 <= d6) {
        return Hit(c, vec3<f32>(0.0, 0.0, 1.0));
    }
    let vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
        let w = d2 / (d2 - d6);
        return Hit(a + w * ac, vec3<f32>(1.0 - w, 0.0, w));
    }
    let va = d3 * d6 - d5 * d4;
    if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return Hit(b + w * (c - b), vec3<f32>(0.0, 1.0 - w, w));
    }
    let denom = va + vb + vc;
    if (!(denom > 0.0) || denom > BIG) {
        return closest_on_edges(p, a, b, c);
    }
    let v = vb / denom;
    let w = vc / denom;
    return Hit(a + v * ab + w * ac, vec3<f32>(1.0 - v - w, v, w));
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.n_queries) {
        return;
    }
    let p = queries[i].xyz;
    var stack_node: array<u32, STACK_SIZE>;
    var stack_d2: array<f32, STACK_SIZE>;
    let root = nodes[0];
    stack_node[0] = 0u;
    stack_d2[0] = box_d2(p, root.lo, root.hi);
    var sp = 1u;
    var best = BIG;
    var best_slot = 0xffffffffu;
    var best_q = p;
    var best_bary = vec3<f32>(1.0, 0.0, 0.0);
    var visits = 0u;
    var status = 1u;
    loop {
        if (sp == 0u) {
            break;
        }
        if (visits >= params.max_visits) {
            status = 0u;
            break;
        }
        visits += 1u;
        sp -= 1u;
        if (stack_d2[sp] >= best) {
            continue;
        }
        let node = nodes[stack_node[sp]];
        if (node.count > 0u) {
            for (var k = 0u; k < node.count; k++) {
                let s = node.first + k;
                let h = point_triangle(p, tris[3u * s].xyz, tris[3u * s + 1u].xyz, tris[3u * s + 2u].xyz);
                let e = p - h.q;
                let d2 = dot(e, e);
                if (d2 < best) {
                    best = d2;
                    best_slot = s;
                    best_q = h.q;
                    best_bary = h.bary;
                }
            }
        } else {
            let l = nodes[node.first];
            let r = nodes[node.first + 1u];
            let dl = box_d2(p, l.lo, l.hi);
            let dr = box_d2(p, r.lo, r.hi);
            // Push the farther child first so the nearer is popped next.
            var near = node.first;
            var far = node.first + 1u;
            var dn = dl;
            var df = dr;
            if (dr < dl) {
                near = node.first + 1u;
                far = node.first;
                dn = dr;
                df = dl;
            }
            if (df < best) {
                if (sp >= STACK_SIZE) {
                    status = 2u;
                    break;
                }
                stack_node[sp] = far;
                stack_d2[sp] = df;
                sp += 1u;
            }
            if (dn < best) {
                if (sp >= STACK_SIZE) {
                    status = 2u;
                    break;
                }
                stack_node[sp] = near;
                stack_d2[sp] = dn;
                sp += 1u;
            }
        }
    }
    out[i] = Out(best_q, sqrt(best), best_bary, best_slot, status, visits, 0u, 0u);
}
