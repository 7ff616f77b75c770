//! Closest points on a target mesh: a BVH over its triangles (built by obvhs, flattened into one
//! node array) with a nearest-first traversal and the exact point–triangle closest point, plus what
//! registration needs to reject holes: whether the closest point is on the target's boundary and
//! how far it is from it.
//!
//! This host traversal is the CPU twin of `shaders/closest_point.wgsl` (`closest_point::gpu`): both
//! walk the same `FlatBvh` nodes in the same order, the shader in f32 with a visit cap, this one in
//! f64 without.

pub mod gpu;

use crate::error::{Error, Result};
use crate::mesh::{point_triangle_closest, TriangleMesh};
use rayon::prelude::*;

/// The closest point on the target to one query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest {
    pub point: [f64; 3],
    /// Index into the target mesh's triangles.
    pub triangle: u32,
    /// Weights of the triangle's three vertices (they sum to 1); exactly 0 for a vertex the point
    /// does not depend on, so an edge or vertex position is recognisable.
    pub bary: [f64; 3],
    /// Euclidean distance from the query to `point`.
    pub distance: f64,
    /// The point lies on a boundary edge (used by one triangle) or a boundary vertex.
    pub on_boundary: bool,
    /// Barycentric interpolation of the per-vertex distance to the nearest boundary vertex: 0 on
    /// the boundary, +inf if the target has no boundary.
    pub boundary_distance: f64,
}

/// One BVH node. Inner nodes (`count == 0`) have their two children at `first` and `first + 1`;
/// leaves hold the leaf slots `first .. first + count` (see `FlatBvh::triangles`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlatNode {
    pub min: [f64; 3],
    pub max: [f64; 3],
    pub first: u32,
    pub count: u32,
}

/// The BVH as a plain node array, root at 0, children after their parent (so a reverse pass is
/// bottom-up), sibling pairs adjacent, leaves' triangles stored contiguously in depth-first order.
#[derive(Clone, Debug)]
pub struct FlatBvh {
    pub nodes: Vec<FlatNode>,
    /// Mesh triangle index of each leaf slot.
    pub triangles: Vec<u32>,
    /// Corner positions of each leaf slot's triangle (the mesh's f64 positions).
    pub corners: Vec<[[f64; 3]; 3]>,
    /// Number of nodes on the longest root-to-leaf path (1 for a root leaf).
    pub max_depth: usize,
}

/// Per triangle: bit k = the edge opposite corner k is a boundary edge; bit 3 + k = corner k is a
/// boundary vertex.
type TriFlags = u8;

/// A triangle mesh made ready for closest-point queries: the mesh, its BVH and its boundary data,
/// built once per target and queried at every registration step (the host path; `gpu` uploads
/// it for the shader).
pub struct SurfaceIndex {
    mesh: TriangleMesh,
    flat: FlatBvh,
    tri_flags: Vec<TriFlags>,
    /// Per vertex: distance to the nearest boundary vertex (0 on it; +inf without a boundary).
    vertex_boundary_distance: Vec<f64>,
    has_boundary: bool,
}

impl SurfaceIndex {
    pub fn new(mesh: &TriangleMesh) -> Result<Self> {
        if mesh.triangles.is_empty() {
            crate::bail!("the target mesh has no triangles: nothing to find closest points on");
        }
        mesh.validate()
            .map_err(|e| Error::msg(format!("target mesh: {e}")))?;
        let flat = build_flat_bvh(mesh);
        let tri_flags = triangle_flags(mesh);
        let boundary = mesh.boundary_vertices();
        let boundary_points: Vec<[f64; 3]> = mesh
            .positions
            .iter()
            .zip(&boundary)
            .filter(|(_, &b)| b)
            .map(|(p, _)| *p)
            .collect();
        let has_boundary = !boundary_points.is_empty();
        let tree = KdTree::new(boundary_points);
        let vertex_boundary_distance = mesh
            .positions
            .par_iter()
            .zip(&boundary)
            .map(|(p, &b)| if b { 0.0 } else { tree.nearest_d2(*p).sqrt() })
            .collect();
        Ok(SurfaceIndex {
            mesh: mesh.clone(),
            flat,
            tri_flags,
            vertex_boundary_distance,
            has_boundary,
        })
    }

    pub fn mesh(&self) -> &TriangleMesh {
        &self.mesh
    }

    /// What the GPU stage uploads.
    pub fn flat(&self) -> &FlatBvh {
        &self.flat
    }

    pub fn has_boundary(&self) -> bool {
        self.has_boundary
    }

    /// Per target vertex: Euclidean distance to the nearest boundary vertex.
    pub fn vertex_boundary_distance(&self) -> &[f64] {
        &self.vertex_boundary_distance
    }

    /// Exact closest point on the target (nearest-first BVH traversal, f64).
    ///
    /// A query with a NaN or infinite coordinate (or so far away that squared distances overflow)
    /// finds no triangle: it gets `triangle = u32::MAX`, `point = p`, and a NaN or +inf distance.
    pub fn closest(&self, p: [f64; 3]) -> Closest {
        let (slot, q, bary, d2) = self.nearest_slot(p);
        if slot == u32::MAX {
            let d = p.iter().map(|v| v.abs()).sum::<f64>();
            return Closest {
                point: p,
                triangle: u32::MAX,
                bary: [f64::NAN; 3],
                distance: if d.is_nan() { d } else { f64::INFINITY },
                on_boundary: false,
                boundary_distance: f64::NAN,
            };
        }
        self.make(self.flat.triangles[slot as usize], q, bary, d2.sqrt())
    }

    /// `closest` for every query, in parallel.
    pub fn closest_all(&self, queries: &[[f64; 3]]) -> Vec<Closest> {
        queries.par_iter().map(|&p| self.closest(p)).collect()
    }

    /// The `Closest` for query `p` given its closest point as (triangle, barycentric coordinates),
    /// e.g. from the GPU: the point is interpolated from the triangle's corners, and the boundary
    /// flag and distance derived as in `closest`.
    pub fn finish(&self, p: [f64; 3], triangle: u32, bary: [f64; 3]) -> Closest {
        let [a, b, c] = self.corners_of(triangle);
        let mut q = [0.0; 3];
        for k in 0..3 {
            q[k] = bary[0] * a[k] + bary[1] * b[k] + bary[2] * c[k];
        }
        self.make(triangle, q, bary, dist(p, q))
    }

    /// The exact (f64) closest point to `p` on one given triangle, as a `Closest`. The GPU path
    /// uses this to refine the triangle the shader chose.
    pub fn closest_on_triangle(&self, p: [f64; 3], triangle: u32) -> Closest {
        let [a, b, c] = self.corners_of(triangle);
        let (q, bary) = point_triangle_closest(p, a, b, c);
        self.make(triangle, q, bary, dist(p, q))
    }

    fn corners_of(&self, triangle: u32) -> [[f64; 3]; 3] {
        self.mesh.triangles[triangle as usize].map(|v| self.mesh.positions[v as usize])
    }

    fn make(&self, triangle: u32, q: [f64; 3], bary: [f64; 3], d: f64) -> Closest {
        let flags = self.tri_flags[triangle as usize];
        let zeros = bary.map(|w| w == 0.0);
        let on_boundary = match zeros.iter().filter(|&&z| z).count() {
            0 => false,
            // On the edge opposite the zero corner.
            1 => flags & (1 << zeros.iter().position(|&z| z).unwrap()) != 0,
            // At the one corner whose weight is not zero.
            _ => match zeros.iter().position(|&z| !z) {
                Some(k) => flags & (1 << (3 + k)) != 0,
                None => false,
            },
        };
        let boundary_distance = if !self.has_boundary {
            f64::INFINITY
        } else if on_boundary {
            0.0
        } else {
            let tri = self.mesh.triangles[triangle as usize];
            (0..3)
                .map(|k| bary[k] * self.vertex_boundary_distance[tri[k] as usize])
                .sum::<f64>()
                .max(0.0)
        };
        Closest {
            point: q,
            triangle,
            bary,
            distance: d,
            on_boundary,
            boundary_distance,
        }
    }

    /// Nearest-first traversal: (leaf slot, closest point, barycentrics, squared distance).
    fn nearest_slot(&self, p: [f64; 3]) -> (u32, [f64; 3], [f64; 3], f64) {
        let nodes = &self.flat.nodes;
        let corners = &self.flat.corners;
        let mut stack: Vec<(u32, f64)> = Vec::with_capacity(self.flat.max_depth + 2);
        stack.push((0, box_d2(p, &nodes[0])));
        let mut best = (u32::MAX, p, [1.0, 0.0, 0.0], f64::INFINITY);
        while let Some((ni, d)) = stack.pop() {
            if d >= best.3 {
                continue;
            }
            let node = &nodes[ni as usize];
            if node.count > 0 {
                for s in node.first..node.first + node.count {
                    let [a, b, c] = corners[s as usize];
                    let (q, bary) = point_triangle_closest(p, a, b, c);
                    let d2 = dist2(p, q);
                    if d2 < best.3 {
                        best = (s, q, bary, d2);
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
                if df < best.3 {
                    stack.push((far, df));
                }
                if dn < best.3 {
                    stack.push((near, dn));
                }
            }
        }
        best
    }
}

/// Where closest points come from: a target's `SurfaceIndex` (the host twin, also the fallback)
/// and, when a device exists, its GPU upload.
pub struct ClosestPoints<'a> {
    pub target: &'a SurfaceIndex,
    pub gpu: Option<&'a gpu::ClosestPointGpu>,
}

impl ClosestPoints<'_> {
    /// Closest points of `queries`, in order (see `gpu::closest_all_auto`).
    pub fn closest(&self, queries: &[[f64; 3]]) -> Result<Vec<Closest>> {
        gpu::closest_all_auto(self.target, self.gpu, queries)
    }
}

#[inline]
fn dist2(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

#[inline]
fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    dist2(a, b).sqrt()
}

/// Squared distance from `p` to the node's box (0 inside).
#[inline]
fn box_d2(p: [f64; 3], n: &FlatNode) -> f64 {
    let mut s = 0.0;
    for k in 0..3 {
        let v = (n.min[k] - p[k]).max(p[k] - n.max[k]).max(0.0);
        s += v * v;
    }
    s
}

/// Builds the BVH topology with obvhs (PLOC + reinsertion + leaf collapse, ≤ 8 triangles a leaf),
/// then lays it out again depth-first with exact f64 boxes: obvhs keeps f32 boxes, which need not
/// contain the f64 triangles, and the exact host traversal prunes with the boxes.
fn build_flat_bvh(mesh: &TriangleMesh) -> FlatBvh {
    let (lo, hi) = mesh.bounding_box();
    let center: [f64; 3] = std::array::from_fn(|k| 0.5 * (lo[k] + hi[k]));
    let tris: Vec<obvhs::triangle::Triangle> = mesh
        .triangles
        .iter()
        .map(|t| {
            let v = |i: u32| {
                let p = mesh.positions[i as usize];
                glam::Vec3A::new(
                    (p[0] - center[0]) as f32,
                    (p[1] - center[1]) as f32,
                    (p[2] - center[2]) as f32,
                )
            };
            obvhs::triangle::Triangle {
                v0: v(t[0]),
                v1: v(t[1]),
                v2: v(t[2]),
            }
        })
        .collect();
    let mut build_time = std::time::Duration::ZERO;
    let bvh = obvhs::bvh2::builder::build_bvh2_from_tris(
        &tris,
        obvhs::BvhBuildParams::medium_build(),
        &mut build_time,
    );

    // Depth-first relayout: each inner node's children get two adjacent slots when it is reached.
    let mut nodes: Vec<FlatNode> = Vec::with_capacity(bvh.nodes.len());
    let mut triangles: Vec<u32> = Vec::with_capacity(mesh.triangles.len());
    let empty = FlatNode {
        min: [f64::INFINITY; 3],
        max: [f64::NEG_INFINITY; 3],
        first: 0,
        count: 0,
    };
    nodes.push(empty);
    let mut max_depth = 0;
    // (obvhs node, new index, depth)
    let mut stack: Vec<(u32, u32, usize)> = vec![(0, 0, 1)];
    while let Some((old, new, depth)) = stack.pop() {
        max_depth = max_depth.max(depth);
        let n = &bvh.nodes[old as usize];
        if n.prim_count > 0 {
            let first = triangles.len() as u32;
            for i in n.first_index..n.first_index + n.prim_count {
                triangles.push(bvh.primitive_indices[i as usize]);
            }
            nodes[new as usize].first = first;
            nodes[new as usize].count = n.prim_count;
        } else {
            let c = nodes.len() as u32;
            nodes.push(empty);
            nodes.push(empty);
            nodes[new as usize].first = c;
            // Right pushed first: the left subtree is laid out first.
            stack.push((n.first_index + 1, c + 1, depth + 1));
            stack.push((n.first_index, c, depth + 1));
        }
    }
    let corners: Vec<[[f64; 3]; 3]> = triangles
        .iter()
        .map(|&t| mesh.triangles[t as usize].map(|v| mesh.positions[v as usize]))
        .collect();
    // Children come after parents: one reverse pass fits the boxes bottom-up.
    for i in (0..nodes.len()).rev() {
        let n = nodes[i];
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        if n.count > 0 {
            for tri in &corners[n.first as usize..(n.first + n.count) as usize] {
                for p in tri {
                    for k in 0..3 {
                        lo[k] = lo[k].min(p[k]);
                        hi[k] = hi[k].max(p[k]);
                    }
                }
            }
        } else {
            for c in [nodes[n.first as usize], nodes[n.first as usize + 1]] {
                for k in 0..3 {
                    lo[k] = lo[k].min(c.min[k]);
                    hi[k] = hi[k].max(c.max[k]);
                }
            }
        }
        nodes[i].min = lo;
        nodes[i].max = hi;
    }
    debug_assert_eq!(triangles.len(), mesh.triangles.len());
    FlatBvh {
        nodes,
        triangles,
        corners,
        max_depth,
    }
}

/// Boundary-edge and boundary-vertex bits per triangle (see `TriFlags`). An edge is a boundary
/// edge when exactly one triangle uses it, as in `TriangleMesh::boundary_vertices`.
fn triangle_flags(mesh: &TriangleMesh) -> Vec<TriFlags> {
    // (edge key, triangle, opposite corner)
    let mut edges: Vec<((u32, u32), u32, u8)> = Vec::with_capacity(mesh.triangles.len() * 3);
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (u, v) = (tri[(k + 1) % 3], tri[(k + 2) % 3]);
            edges.push(((u.min(v), u.max(v)), t as u32, k as u8));
        }
    }
    edges.sort_unstable_by_key(|e| e.0);
    let mut flags = vec![0u8; mesh.triangles.len()];
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j].0 == edges[i].0 {
            j += 1;
        }
        if j - i == 1 {
            let (_, t, k) = edges[i];
            flags[t as usize] |= 1 << k;
        }
        i = j;
    }
    let boundary = mesh.boundary_vertices();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            if boundary[tri[k] as usize] {
                flags[t] |= 1 << (3 + k);
            }
        }
    }
    flags
}

/// A kd-tree over points, stored implicitly (each subslice's median is its root), for the nearest
/// boundary vertex of every target vertex.
struct KdTree {
    points: Vec<[f64; 3]>,
}

impl KdTree {
    fn new(mut points: Vec<[f64; 3]>) -> Self {
        fn build(pts: &mut [[f64; 3]], depth: usize) {
            if pts.len() <= 1 {
                return;
            }
            let axis = depth % 3;
            let mid = pts.len() / 2;
            pts.select_nth_unstable_by(mid, |a, b| a[axis].total_cmp(&b[axis]));
            let (l, r) = pts.split_at_mut(mid);
            build(l, depth + 1);
            build(&mut r[1..], depth + 1);
        }
        build(&mut points, 0);
        KdTree { points }
    }

    /// Squared distance to the nearest point (+inf for an empty tree).
    fn nearest_d2(&self, q: [f64; 3]) -> f64 {
        fn search(pts: &[[f64; 3]], q: [f64; 3], depth: usize, best: &mut f64) {
            if pts.is_empty() {
                return;
            }
            let axis = depth % 3;
            let mid = pts.len() / 2;
            *best = best.min(dist2(q, pts[mid]));
            let diff = q[axis] - pts[mid][axis];
            let (near, far) = if diff < 0.0 {
                (&pts[..mid], &pts[mid + 1..])
            } else {
                (&pts[mid + 1..], &pts[..mid])
            };
            search(near, q, depth + 1, best);
            if diff * diff < *best {
                search(far, q, depth + 1, best);
            }
        }
        let mut best = f64::INFINITY;
        search(&self.points, q, 0, &mut best);
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kd_tree_matches_brute_force() {
        let mut s = 12345u64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / ((1u64 << 53) as f64) * 100.0
        };
        let pts: Vec<[f64; 3]> = (0..500).map(|_| [next(), next(), next()]).collect();
        let tree = KdTree::new(pts.clone());
        for _ in 0..200 {
            let q = [next() - 20.0, next(), next() + 10.0];
            let brute = pts
                .iter()
                .map(|&p| dist2(q, p))
                .fold(f64::INFINITY, f64::min);
            assert_eq!(tree.nearest_d2(q), brute);
        }
        assert_eq!(KdTree::new(vec![]).nearest_d2([0.0; 3]), f64::INFINITY);
    }

    #[test]
    fn flat_bvh_is_consistent() {
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        let n = 20u32;
        for j in 0..n {
            for i in 0..n {
                positions.push([i as f64, j as f64, ((i * j) as f64).sin()]);
            }
        }
        for j in 0..n - 1 {
            for i in 0..n - 1 {
                let a = j * n + i;
                triangles.push([a, a + 1, a + n + 1]);
                triangles.push([a, a + n + 1, a + n]);
            }
        }
        let mesh = TriangleMesh::new(positions, triangles).unwrap();
        let f = build_flat_bvh(&mesh);
        let mut seen = f.triangles.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..mesh.triangles.len() as u32).collect::<Vec<_>>());
        for (i, n) in f.nodes.iter().enumerate() {
            if n.count == 0 {
                assert!(n.first as usize > i, "children after parents");
                for c in [n.first, n.first + 1] {
                    let c = f.nodes[c as usize];
                    for k in 0..3 {
                        assert!(n.min[k] <= c.min[k] && c.max[k] <= n.max[k]);
                    }
                }
            } else {
                for tri in &f.corners[n.first as usize..(n.first + n.count) as usize] {
                    for p in tri {
                        for k in 0..3 {
                            assert!(n.min[k] <= p[k] && p[k] <= n.max[k]);
                        }
                    }
                }
            }
        }
    }
}
