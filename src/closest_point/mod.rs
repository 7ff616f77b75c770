//! Closest points on a target mesh, the registration's data term: for each query the nearest
//! surface point, its triangle and barycentric weights, and where it lies relative to the mesh's
//! border (registration drops points whose closest point is on or near a hole).
//!
//! One layout, two traversals (vello's "stage beside its CPU twin"):
//! - `bvh`: obvhs builds the tree, which is then relaid out depth-first into `FlatBvh` — root at
//!   0, sibling pairs adjacent, children after parents, each leaf's triangles in consecutive leaf
//!   slots with their corners beside them. This node array is the contract between host and
//!   shader: neither knows obvhs.
//! - `traverse`: the CPU twin, a nearest-first walk of those nodes in f64, exact and unbounded.
//! - `gpu`: uploads the same nodes (boxes refit around the centred f32 corners) and the
//!   slot-ordered corners to `shaders/closest_point.wgsl`, which walks them in the same order in
//!   f32 with a visit cap. Its answers are refined in f64 on the triangle it chose, and those it
//!   could not finish are redone by the twin, so both paths return the same `Closest` up to ties.
//! - `boundary` (with `kdtree`): border flags per triangle and border distances per vertex,
//!   precomputed so that either path turns (triangle, barycentrics) into the same `Closest`.
//! - `ray`: the nearest crossing of a line with the surface within a distance (the same nodes,
//!   walked nearest box first): colours of a scan along registered normals.
//! - `bench`: host against GPU timings.
//!
//! `ClosestPoints` is what the rest of the crate asks: "closest points of these queries", on the
//! GPU when there is one. tests/closest_point.rs checks twin == brute force and shader == twin.
//!
//! The stage sits just above `mesh`: it may use `mesh`, `gpu` and `error`, nothing else of the
//! crate (a test below keeps it so), so every later stage can use it.

pub mod bench;
mod boundary;
mod bvh;
pub mod gpu;
mod kdtree;
mod ray;
mod traverse;

pub use bvh::{FlatBvh, FlatNode};
pub use ray::LineHit;

use crate::error::{Error, Result};
use crate::mesh::{point_triangle_closest, TriangleMesh};
use boundary::Boundary;
use glam::DVec3;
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

/// A triangle mesh made ready for closest-point queries: the mesh, its BVH and its boundary data,
/// built once per target and queried at every registration step (the host path; `gpu` uploads
/// it for the shader).
pub struct SurfaceIndex {
    mesh: TriangleMesh,
    flat: FlatBvh,
    boundary: Boundary,
}

impl SurfaceIndex {
    pub fn new(mesh: &TriangleMesh) -> Result<Self> {
        if mesh.triangles.is_empty() {
            crate::bail!("the target mesh has no triangles: nothing to find closest points on");
        }
        mesh.validate()
            .map_err(|e| Error::msg(format!("target mesh: {e}")))?;
        Ok(SurfaceIndex {
            mesh: mesh.clone(),
            flat: FlatBvh::build(mesh),
            boundary: Boundary::new(mesh),
        })
    }

    /// The same surface index for `positions`, a deformed copy of the mesh (same topology): the
    /// BVH is refitted, not rebuilt, and boundary flags are topological. Boundary *distances*
    /// stay those of the mesh the index was built from.
    pub fn refit(&mut self, positions: &[[f64; 3]]) -> Result<()> {
        if positions.len() != self.mesh.positions.len() {
            crate::bail!(
                "refit with {} positions for a mesh of {} vertices",
                positions.len(),
                self.mesh.positions.len()
            );
        }
        if let Some(p) = positions.iter().find(|p| !p.iter().all(|c| c.is_finite())) {
            crate::bail!("refit: a vertex has a non-finite coordinate {p:?}");
        }
        self.mesh.positions.copy_from_slice(positions);
        self.flat.refit(&self.mesh);
        Ok(())
    }

    pub fn mesh(&self) -> &TriangleMesh {
        &self.mesh
    }

    /// What the GPU stage uploads.
    pub fn flat(&self) -> &FlatBvh {
        &self.flat
    }

    pub fn has_boundary(&self) -> bool {
        self.boundary.exists
    }

    /// Per target vertex: Euclidean distance to the nearest boundary vertex.
    pub fn vertex_boundary_distance(&self) -> &[f64] {
        &self.boundary.vertex_distance
    }

    /// Exact closest point on the target (nearest-first BVH traversal, f64).
    ///
    /// A query with a NaN or infinite coordinate (or so far away that squared distances overflow)
    /// finds no triangle: it gets `triangle = u32::MAX`, `point = p`, and a NaN or +inf distance.
    pub fn closest(&self, p: [f64; 3]) -> Closest {
        let hit = traverse::nearest(&self.flat, p);
        if hit.slot == u32::MAX {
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
        let triangle = self.flat.triangles[hit.slot as usize];
        self.make(triangle, hit.point, hit.bary, hit.d2.sqrt())
    }

    /// `closest` for every query, in parallel.
    pub fn closest_all(&self, queries: &[[f64; 3]]) -> Vec<Closest> {
        queries.par_iter().map(|&p| self.closest(p)).collect()
    }

    /// The `Closest` for query `p` given its closest point as (triangle, barycentric coordinates),
    /// e.g. from the GPU: the point is interpolated from the triangle's corners, and the boundary
    /// flag and distance derived as in `closest`.
    pub fn finish(&self, p: [f64; 3], triangle: u32, bary: [f64; 3]) -> Closest {
        let [a, b, c] = self.corners_of(triangle).map(DVec3::from);
        let q = a * bary[0] + b * bary[1] + c * bary[2];
        self.make(triangle, q.to_array(), bary, q.distance(p.into()))
    }

    /// The exact (f64) closest point to `p` on one given triangle, as a `Closest`. The GPU path
    /// uses this to refine the triangle the shader chose.
    pub fn closest_on_triangle(&self, p: [f64; 3], triangle: u32) -> Closest {
        let [a, b, c] = self.corners_of(triangle);
        let (q, bary) = point_triangle_closest(p, a, b, c);
        self.make(triangle, q, bary, DVec3::from(p).distance(q.into()))
    }

    fn corners_of(&self, triangle: u32) -> [[f64; 3]; 3] {
        self.mesh.triangles[triangle as usize].map(|v| self.mesh.positions[v as usize])
    }

    fn make(&self, triangle: u32, q: [f64; 3], bary: [f64; 3], d: f64) -> Closest {
        let tri = self.mesh.triangles[triangle as usize];
        let (on_boundary, boundary_distance) = self.boundary.at(triangle, tri, bary);
        Closest {
            point: q,
            triangle,
            bary,
            distance: d,
            on_boundary,
            boundary_distance,
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refitted_index_finds_the_closest_points_of_the_deformed_mesh() {
        let n = 24;
        let flat: Vec<[f64; 3]> = (0..n * n)
            .map(|k| [(k % n) as f64 * 2.0, (k / n) as f64 * 2.0, 0.0])
            .collect();
        let mesh = TriangleMesh::new(flat.clone(), crate::mesh::grid_triangles(n)).unwrap();
        let mut index = SurfaceIndex::new(&mesh).unwrap();
        // Bend and stretch it.
        let bent: Vec<[f64; 3]> = flat
            .iter()
            .map(|p| [1.1 * p[0], p[1], 0.02 * (p[0] - 23.0).powi(2) + 0.1 * p[1]])
            .collect();
        index.refit(&bent).unwrap();
        let fresh =
            SurfaceIndex::new(&TriangleMesh::new(bent, mesh.triangles.clone()).unwrap()).unwrap();
        for k in 0..300 {
            let q = [
                (k * 7 % 60) as f64 - 5.0,
                (k * 13 % 55) as f64 - 4.0,
                (k % 11) as f64 - 3.0,
            ];
            let (a, b) = (index.closest(q), fresh.closest(q));
            assert!(
                (a.distance - b.distance).abs() < 1e-12,
                "{q:?}: {a:?} vs {b:?}"
            );
            assert_eq!(a.on_boundary, b.on_boundary);
        }
        assert!(index.refit(&[[0.0; 3]]).is_err());
    }

    /// Every path from the crate root in this stage's sources starts at an allowed module: the
    /// stage must not reach up into the stages that use it (register, gp, model, ...), or the
    /// house has a loop.
    #[test]
    fn uses_only_mesh_gpu_and_error() {
        const ALLOWED: [&str; 5] = ["mesh", "gpu", "error", "closest_point", "bail"];
        // Spelled in two halves so that this file's own needle is not a hit.
        let needle = concat!("crate", "::");
        // Read at run time, so that a file added later is checked too.
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/src/closest_point");
        let mut sources = Vec::new();
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "rs") {
                let file = path.file_name().unwrap().to_string_lossy().into_owned();
                sources.push((file, std::fs::read_to_string(&path).unwrap()));
            }
        }
        assert!(sources.len() >= 7, "{dir}: {} sources", sources.len());
        for (file, src) in &sources {
            for (i, _) in src.match_indices(needle) {
                let rest = &src[i + needle.len()..];
                // A braced group names several modules, a plain path one.
                let names: Vec<&str> = match rest.strip_prefix('{') {
                    Some(group) => group[..group.find('}').unwrap_or(group.len())]
                        .split(',')
                        .map(|item| item.trim().split("::").next().unwrap_or(""))
                        .filter(|name| !name.is_empty())
                        .collect(),
                    None => vec![rest
                        .split(|c: char| !(c.is_alphanumeric() || c == '_'))
                        .next()
                        .unwrap_or("")],
                };
                for name in names {
                    assert!(
                        ALLOWED.contains(&name),
                        "src/closest_point/{file} uses {needle}{name}: the stage may use only {ALLOWED:?}"
                    );
                }
            }
        }
    }
}
