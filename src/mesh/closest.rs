//! Exact point–triangle closest point (Ericson, Real-Time Collision Detection, 5.1.5) and a
//! brute-force closest point on a mesh.

use super::TriangleMesh;
use crate::vec3::{add, dot, scale, sub};

/// Closest point to `p` on triangle (a, b, c) and its barycentric coordinates (weights of a,
/// b, c; they sum to 1). Works on degenerate triangles too: a sliver or a point is treated
/// as its segments.
pub fn point_triangle_closest(
    p: [f64; 3],
    a: [f64; 3],
    b: [f64; 3],
    c: [f64; 3],
) -> ([f64; 3], [f64; 3]) {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (add(a, scale(ab, v)), [1.0 - v, v, 0.0]);
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (add(a, scale(ac, w)), [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (add(b, scale(sub(c, b), w)), [0.0, 1.0 - w, w]);
    }
    let denom = va + vb + vc;
    // In exact arithmetic denom = |ab × ac|² > 0 here; rounding on slivers can break that.
    if !denom.is_finite() || denom <= 0.0 {
        return closest_on_edges(p, a, b, c);
    }
    let v = vb / denom;
    let w = vc / denom;
    (add(a, add(scale(ab, v), scale(ac, w))), [1.0 - v - w, v, w])
}

fn closest_on_segment(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> ([f64; 3], f64) {
    let ab = sub(b, a);
    let len2 = dot(ab, ab);
    let t = if len2 > 0.0 {
        (dot(sub(p, a), ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (add(a, scale(ab, t)), t)
}

fn closest_on_edges(p: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let (q_ab, t_ab) = closest_on_segment(p, a, b);
    let (q_bc, t_bc) = closest_on_segment(p, b, c);
    let (q_ca, t_ca) = closest_on_segment(p, c, a);
    let d = |q: [f64; 3]| dot(sub(p, q), sub(p, q));
    let mut best = (q_ab, [1.0 - t_ab, t_ab, 0.0]);
    let mut best_d = d(q_ab);
    if d(q_bc) < best_d {
        best = (q_bc, [0.0, 1.0 - t_bc, t_bc]);
        best_d = d(q_bc);
    }
    if d(q_ca) < best_d {
        best = (q_ca, [t_ca, 0.0, 1.0 - t_ca]);
    }
    best
}

pub(super) fn closest_point(mesh: &TriangleMesh, p: [f64; 3]) -> ([f64; 3], u32, f64) {
    let mut best = (p, u32::MAX, f64::INFINITY);
    let mut best_d2 = f64::INFINITY;
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let [a, b, c] = tri.map(|v| mesh.positions[v as usize]);
        let (q, _) = point_triangle_closest(p, a, b, c);
        let d = sub(p, q);
        let d2 = dot(d, d);
        if d2 < best_d2 {
            best_d2 = d2;
            best = (q, t as u32, 0.0);
        }
    }
    best.2 = best_d2.sqrt();
    best
}

/// Where a point lands on a surface: the closest surface point, its triangle's vertices and their
/// barycentric weights there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    pub point: [f64; 3],
    pub vertices: [u32; 3],
    pub weights: [f64; 3],
}

impl TriangleMesh {
    /// The closest surface point to `p`, as a point of one triangle (brute force over triangles).
    pub fn locate(&self, p: [f64; 3]) -> SurfacePoint {
        let (_, t, _) = self.closest_point(p);
        let tri = self.triangles[t as usize];
        let [a, b, c] = tri.map(|v| self.positions[v as usize]);
        let (point, weights) = point_triangle_closest(p, a, b, c);
        SurfacePoint {
            point,
            vertices: tri,
            weights,
        }
    }
}
