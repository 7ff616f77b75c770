//! The host nearest-first traversal: the CPU twin of `shaders/closest_point.wgsl`. Same nodes, same
//! visiting order (nearer child next, ties to the left), same answer (leaf slot, point,
//! barycentrics, squared distance); in f64 and without the shader's visit cap or stack bound.

use super::bvh::{FlatBvh, FlatNode};
use crate::mesh::point_triangle_closest;
use glam::DVec3;

/// A leaf slot's closest point to a query.
#[derive(Clone, Copy, Debug)]
pub(super) struct Hit {
    /// Leaf slot (`u32::MAX` if no triangle was nearer than +inf: a non-finite query).
    pub slot: u32,
    pub point: [f64; 3],
    pub bary: [f64; 3],
    pub d2: f64,
}

pub(super) fn nearest(flat: &FlatBvh, p: [f64; 3]) -> Hit {
    let nodes = &flat.nodes;
    let mut stack: Vec<(u32, f64)> = Vec::with_capacity(flat.max_depth + 2);
    stack.push((0, box_d2(p, &nodes[0])));
    let mut best = Hit {
        slot: u32::MAX,
        point: p,
        bary: [1.0, 0.0, 0.0],
        d2: f64::INFINITY,
    };
    while let Some((ni, d)) = stack.pop() {
        if d >= best.d2 {
            continue;
        }
        let node = &nodes[ni as usize];
        if node.count > 0 {
            for slot in node.first..node.first + node.count {
                let [a, b, c] = flat.corners[slot as usize];
                let (q, bary) = point_triangle_closest(p, a, b, c);
                let d2 = DVec3::from(p).distance_squared(q.into());
                if d2 < best.d2 {
                    best = Hit {
                        slot,
                        point: q,
                        bary,
                        d2,
                    };
                }
            }
        } else {
            let (l, r) = (node.first, node.first + 1);
            let dl = box_d2(p, &nodes[l as usize]);
            let dr = box_d2(p, &nodes[r as usize]);
            // Push the farther child first so the nearer one is visited next.
            let ((near, dn), (far, df)) = if dr < dl {
                ((r, dr), (l, dl))
            } else {
                ((l, dl), (r, dr))
            };
            if df < best.d2 {
                stack.push((far, df));
            }
            if dn < best.d2 {
                stack.push((near, dn));
            }
        }
    }
    best
}

/// Squared distance from `p` to the node's box (0 inside). For a NaN query it is 0 (the last `max`
/// drops the NaN, as `f64::max` did), so the query is not pruned away but finds no triangle.
#[inline]
fn box_d2(p: [f64; 3], n: &FlatNode) -> f64 {
    let p = DVec3::from(p);
    let v = (DVec3::from(n.min) - p)
        .max(p - DVec3::from(n.max))
        .max(DVec3::ZERO);
    v.length_squared()
}
