//! What registration needs to reject holes: whether a closest point lies on the target's border,
//! and how far it is from it. Both are precomputed per triangle and per vertex so that a query
//! costs only a look-up and a barycentric interpolation, on either path.

use super::kdtree::KdTree;
use crate::mesh::TriangleMesh;
use rayon::prelude::*;

/// Per triangle: bit k = the edge opposite corner k is a boundary edge; bit 3 + k = corner k is a
/// boundary vertex.
type TriFlags = u8;

pub(super) struct Boundary {
    tri_flags: Vec<TriFlags>,
    /// Per vertex: distance to the nearest boundary vertex (0 on it; +inf without a boundary).
    pub(super) vertex_distance: Vec<f64>,
    pub(super) exists: bool,
}

impl Boundary {
    pub(super) fn new(mesh: &TriangleMesh) -> Self {
        let boundary = mesh.boundary_vertices();
        let tri_flags = triangle_flags(mesh, &boundary);
        let tree = KdTree::new(
            mesh.positions
                .iter()
                .zip(&boundary)
                .filter(|(_, &b)| b)
                .map(|(p, _)| *p),
        );
        let vertex_distance = mesh
            .positions
            .par_iter()
            .zip(&boundary)
            .map(|(p, &b)| if b { 0.0 } else { tree.nearest_d2(*p).sqrt() })
            .collect();
        Boundary {
            tri_flags,
            vertex_distance,
            exists: !tree.is_empty(),
        }
    }

    /// (on the boundary, distance to it) of the point with weights `bary` in triangle `triangle`
    /// (corners `tri`). Exact zeros in `bary` tell an edge or vertex position from an interior one.
    pub(super) fn at(&self, triangle: u32, tri: [u32; 3], bary: [f64; 3]) -> (bool, f64) {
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
        let distance = if !self.exists {
            f64::INFINITY
        } else if on_boundary {
            0.0
        } else {
            (0..3)
                .map(|k| bary[k] * self.vertex_distance[tri[k] as usize])
                .sum::<f64>()
                .max(0.0)
        };
        (on_boundary, distance)
    }
}

/// Boundary-edge and boundary-vertex bits per triangle (see `TriFlags`). An edge is a boundary
/// edge when exactly one triangle uses it, as in `TriangleMesh::boundary_vertices`.
fn triangle_flags(mesh: &TriangleMesh, boundary_vertices: &[bool]) -> Vec<TriFlags> {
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
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            if boundary_vertices[tri[k] as usize] {
                flags[t] |= 1 << (3 + k);
            }
        }
    }
    flags
}
