//! Which border of the target a closest point is near, for hole rejection. Its boundary loops are
//! the outer rim (the longest loop), the open mouth (the loop a lip landmark lies on) and holes.
//!
//! - Near the outer rim only points whose closest point is *on* it are dropped: dropping the
//!   paper's 8 mm band there leaves the reference's own border band without data, and the
//!   registration shrinks from it (known-truth benchmark: 0.546 → 0.510 mm mean error).
//! - Near the open mouth nothing around the lips is dropped: dropping them would let the
//!   closed-mouth reference's lips float.
//! - Near any other hole the band is dropped, also near the lips: a scan hole that merely lies
//!   near them (a beard, a hole cut under the lower lip) kept its points before, and they pulled
//!   the chin onto its rim (a 6 mm hole under the lip: 0.25 → 0.88 mm mean error).

use crate::mesh::TriangleMesh;
use crate::vec3::dist;

/// A lip landmark within this distance (mm) of a boundary loop makes that loop the mouth.
pub const ON_LOOP: f64 = 4.0;

/// The target's boundary loops (edges that one triangle uses), as vertex lists.
pub fn boundary_loops(mesh: &TriangleMesh) -> Vec<Vec<u32>> {
    let mut parent: Vec<u32> = (0..mesh.positions.len() as u32).collect();
    fn root(parent: &mut [u32], mut v: u32) -> u32 {
        while parent[v as usize] != v {
            let p = parent[parent[v as usize] as usize];
            parent[v as usize] = p;
            v = p;
        }
        v
    }
    let mut on_boundary = vec![false; mesh.positions.len()];
    for (u, v) in mesh.boundary_edges() {
        on_boundary[u as usize] = true;
        on_boundary[v as usize] = true;
        let (ru, rv) = (root(&mut parent, u), root(&mut parent, v));
        parent[ru as usize] = rv;
    }
    let mut by_root: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
    for v in 0..mesh.positions.len() as u32 {
        if on_boundary[v as usize] {
            let r = root(&mut parent, v);
            by_root.entry(r).or_default().push(v);
        }
    }
    by_root.into_values().collect()
}

/// The target's outer rim and open mouth, from its boundary loops (found once).
pub struct Borders {
    /// The loop with the most vertices.
    pub outer: Rim,
    /// The loops within `ON_LOOP` of any lip landmark; empty for a closed mouth.
    pub mouth: Rim,
}

impl Borders {
    /// `lips`: the target's lip landmarks, in the mesh's frame.
    pub fn find(mesh: &TriangleMesh, lips: &[[f64; 3]]) -> Borders {
        let loops = boundary_loops(mesh);
        let near_lips = |l: &&Vec<u32>| {
            l.iter().any(|&v| {
                lips.iter()
                    .any(|p| dist(*p, mesh.positions[v as usize]) < ON_LOOP)
            })
        };
        // Tolerance of the interpolated boundary distance: about one edge of the target.
        let slack = (2.0 * mesh.area() / mesh.triangles.len().max(1) as f64).sqrt();
        Borders {
            outer: Rim::of(mesh, loops.iter().max_by_key(|l| l.len()), slack),
            mouth: Rim::of(mesh, loops.iter().filter(near_lips), slack),
        }
    }
}

/// Some of the target's boundary loops.
pub struct Rim {
    rim: Vec<[f64; 3]>,
    /// Tolerance of the interpolated boundary distance: about one edge of the target.
    slack: f64,
}

impl Rim {
    fn of<'a>(
        mesh: &TriangleMesh,
        loops: impl IntoIterator<Item = &'a Vec<u32>>,
        slack: f64,
    ) -> Rim {
        Rim {
            rim: loops
                .into_iter()
                .flatten()
                .map(|&v| mesh.positions[v as usize])
                .collect(),
            slack,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.rim.is_empty()
    }

    /// Whether the border nearest to a target point `boundary_distance` from its nearest border
    /// is one of these loops.
    pub fn is_nearest_border(&self, point: [f64; 3], boundary_distance: f64) -> bool {
        self.rim
            .iter()
            .any(|m| dist(*m, point) <= boundary_distance + self.slack)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 30 × 30 grid (1 mm) with two holes: a "mouth" at (8, 15) and another at (20, 15).
    fn holed_grid() -> TriangleMesh {
        let n = 30;
        let positions: Vec<[f64; 3]> = (0..n * n)
            .map(|v| [(v % n) as f64, (v / n) as f64, 0.0])
            .collect();
        let hole = |x: f64, y: f64| {
            ((x - 8.0).powi(2) + (y - 15.0).powi(2)).sqrt() < 2.5
                || ((x - 20.0).powi(2) + (y - 15.0).powi(2)).sqrt() < 2.5
        };
        let triangles = crate::mesh::grid_triangles(n)
            .into_iter()
            .filter(|t| {
                let c =
                    [0, 1].map(|a| t.iter().map(|&v| positions[v as usize][a]).sum::<f64>() / 3.0);
                !hole(c[0], c[1])
            })
            .collect();
        TriangleMesh::new(positions, triangles).unwrap()
    }

    #[test]
    fn the_mouth_is_the_loop_a_lip_landmark_lies_on_and_the_rim_the_longest() {
        let m = holed_grid();
        let loops = boundary_loops(&m);
        assert_eq!(loops.len(), 3, "outer rim and two holes");
        let Borders { outer, mouth } = Borders::find(&m, &[[8.0, 17.6, 0.0]]);
        assert!(!mouth.is_empty());
        assert!(mouth
            .rim
            .iter()
            .all(|p| (p[0] - 8.0).abs() < 4.0 && (p[1] - 15.0).abs() < 4.0));
        // A point on the mouth's rim has it as its nearest border; one on the other hole's, or
        // 2 mm inside the surface from the outer rim, does not.
        assert!(mouth.is_nearest_border([8.0, 12.0, 0.0], 0.0));
        assert!(mouth.is_nearest_border([8.0, 10.5, 0.0], 1.5));
        assert!(!mouth.is_nearest_border([20.0, 12.0, 0.0], 0.0));
        assert!(!mouth.is_nearest_border([8.0, 2.0, 0.0], 2.0));
        // Lips far from every loop: a closed mouth, nothing exempt.
        assert!(Borders::find(&m, &[[14.0, 24.0, 0.0]]).mouth.is_empty());
        // The outer rim is the longest loop: points on the grid's edge, not the holes'.
        assert!(outer.is_nearest_border([0.0, 15.0, 0.0], 0.0));
        assert!(outer.is_nearest_border([2.0, 15.0, 0.0], 2.0));
        assert!(!outer.is_nearest_border([8.0, 12.0, 0.0], 0.0));
    }
}
