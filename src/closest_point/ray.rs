//! Where a line through a point meets the surface nearest to that point, within a distance: the
//! query that reads a scan's colour along a registered vertex's normal, which may point to
//! either side of the scan. A walk of the same `FlatBvh` nodes as the closest-point twin, nearest
//! box first and pruned by the best |t| so far; exact in f64.

use super::bvh::{FlatBvh, FlatNode};
use glam::DVec3;

/// A line's nearest crossing with the surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineHit {
    /// Index into the mesh's triangles.
    pub triangle: u32,
    /// Signed position along the direction (a distance, for a unit direction).
    pub t: f64,
    /// Weights of the triangle's three corners at the crossing (≥ 0, summing to 1).
    pub bary: [f64; 3],
}

impl FlatBvh {
    /// The crossing of the line `origin + t·dir` with the mesh of smallest |t| ≤ `max_t`, if any.
    /// A crossing exactly on an edge belongs to either triangle; a degenerate triangle or one
    /// parallel to the line is never crossed.
    pub fn nearest_on_line(&self, origin: [f64; 3], dir: [f64; 3], max_t: f64) -> Option<LineHit> {
        let (o, d) = (DVec3::from(origin), DVec3::from(dir));
        if !(o.is_finite() && d.is_finite() && d != DVec3::ZERO && max_t >= 0.0) {
            return None;
        }
        let mut best: Option<(u32, f64, [f64; 3])> = None;
        let mut limit = max_t;
        let mut stack: Vec<(u32, f64)> = Vec::with_capacity(self.max_depth + 2);
        if let Some(b) = box_bound(o, d, &self.nodes[0], limit) {
            stack.push((0, b));
        }
        while let Some((ni, bound)) = stack.pop() {
            if bound > limit {
                continue;
            }
            let node = &self.nodes[ni as usize];
            if node.count > 0 {
                for slot in node.first..node.first + node.count {
                    let [a, b, c] = self.corners[slot as usize].map(DVec3::from);
                    if let Some((t, bary)) = crossing(o, d, a, b, c) {
                        if t.abs() <= limit
                            && best.is_none_or(|(_, bt, _)| {
                                t.abs() < bt.abs() || (t.abs() == bt.abs() && t > bt)
                            })
                        {
                            best = Some((slot, t, bary));
                            limit = t.abs();
                        }
                    }
                }
            } else {
                let (l, r) = (node.first, node.first + 1);
                let bl = box_bound(o, d, &self.nodes[l as usize], limit);
                let br = box_bound(o, d, &self.nodes[r as usize], limit);
                // The farther child goes on the stack first, so the nearer one is walked next.
                match (bl, br) {
                    (Some(x), Some(y)) if y < x => {
                        stack.push((l, x));
                        stack.push((r, y));
                    }
                    (Some(x), Some(y)) => {
                        stack.push((r, y));
                        stack.push((l, x));
                    }
                    (Some(x), None) => stack.push((l, x)),
                    (None, Some(y)) => stack.push((r, y)),
                    (None, None) => {}
                }
            }
        }
        best.map(|(slot, t, bary)| LineHit {
            triangle: self.triangles[slot as usize],
            t,
            bary,
        })
    }
}

/// The least |t| at which the line is inside the node's box, for t in [−limit, limit]; None if
/// it never is.
fn box_bound(o: DVec3, d: DVec3, n: &FlatNode, limit: f64) -> Option<f64> {
    let (lo, hi) = (DVec3::from(n.min), DVec3::from(n.max));
    let (mut t0, mut t1) = (-limit, limit);
    for k in 0..3 {
        if d[k] == 0.0 {
            // Parallel to this slab: inside for every t or for none.
            if o[k] < lo[k] || o[k] > hi[k] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[k];
        let (a, b) = ((lo[k] - o[k]) * inv, (hi[k] - o[k]) * inv);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    if t0 > t1 {
        return None;
    }
    Some(if t0 <= 0.0 && t1 >= 0.0 {
        0.0
    } else {
        t0.abs().min(t1.abs())
    })
}

/// Möller–Trumbore: the line's crossing with triangle abc as (t, barycentrics), any sign of t.
/// Edges are closed (with a relative tolerance of a few ulps, so that a line through a shared
/// edge does not slip between its two triangles); the weights are clamped back into the triangle.
fn crossing(o: DVec3, d: DVec3, a: DVec3, b: DVec3, c: DVec3) -> Option<(f64, [f64; 3])> {
    const EPS: f64 = 1e-12;
    let (e1, e2) = (b - a, c - a);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - a;
    let u = s.dot(p) * inv;
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if u < -EPS || v < -EPS || u + v > 1.0 + EPS {
        return None;
    }
    let t = e2.dot(q) * inv;
    let (u, v) = (u.clamp(0.0, 1.0), v.clamp(0.0, 1.0));
    let sum = u + v;
    let (u, v) = if sum > 1.0 {
        (u / sum, v / sum)
    } else {
        (u, v)
    };
    Some((t, [1.0 - u - v, u, v]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{grid_triangles, TriangleMesh};

    /// Brute force over every triangle: what the walk must agree with.
    fn brute(mesh: &TriangleMesh, o: DVec3, d: DVec3, max_t: f64) -> Option<f64> {
        mesh.triangles
            .iter()
            .filter_map(|t| {
                let [a, b, c] = t.map(|v| DVec3::from(mesh.positions[v as usize]));
                crossing(o, d, a, b, c).map(|(t, _)| t)
            })
            .filter(|t| t.abs() <= max_t)
            .min_by(|x, y| x.abs().total_cmp(&y.abs()))
    }

    #[test]
    fn the_walk_finds_the_nearest_crossing_on_either_side() {
        // Two wavy sheets, z ≈ 0 and z ≈ 3: rays from between them find the nearer one.
        let n = 30;
        let mut positions = Vec::new();
        for layer in [0.0, 3.0] {
            for k in 0..n * n {
                let (x, y) = ((k % n) as f64, (k / n) as f64);
                positions.push([x, y, layer + 0.3 * (0.7 * x).sin() * (0.5 * y).cos()]);
            }
        }
        let mut triangles = grid_triangles(n);
        let second: Vec<[u32; 3]> = triangles
            .iter()
            .map(|t| t.map(|v| v + (n * n) as u32))
            .collect();
        triangles.extend(second);
        let mesh = TriangleMesh::new(positions, triangles).unwrap();
        let flat = FlatBvh::build(&mesh);
        let mut hits = 0;
        for k in 0..500 {
            let o = DVec3::new(
                (k * 7 % 290) as f64 / 10.0,
                (k * 13 % 290) as f64 / 10.0,
                (k % 31) as f64 / 10.0,
            );
            let d = DVec3::new(0.1 * (k as f64).sin(), 0.2 * (k as f64).cos(), 1.0).normalize();
            for max_t in [0.5, 2.0, 10.0] {
                let got = flat.nearest_on_line(o.to_array(), d.to_array(), max_t);
                let want = brute(&mesh, o, d, max_t);
                assert_eq!(
                    got.map(|h| h.t.abs()),
                    want.map(f64::abs),
                    "{o} {d} {max_t}"
                );
                if let Some(h) = got {
                    hits += 1;
                    let t = mesh.triangles[h.triangle as usize];
                    let p: DVec3 = (0..3)
                        .map(|i| DVec3::from(mesh.positions[t[i] as usize]) * h.bary[i])
                        .sum();
                    assert!(p.distance(o + d * h.t) < 1e-9);
                }
            }
        }
        assert!(hits > 500, "{hits}");
        // Straight down the z axis (two zero direction components) onto a vertex of the grid.
        let h = flat.nearest_on_line([5.0, 5.0, 1.0], [0.0, 0.0, -1.0], 2.0);
        assert!(h.is_some());
    }
}
