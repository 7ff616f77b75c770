//! Line landmarks: annotated contour polylines (lips, eyelids). The reference's lines are vertex
//! chains; a target's lines are polylines in space. Before each level, every reference line vertex
//! is pinned to its closest point on the target line of the same name.

use crate::error::{Error, Result};
use crate::mesh::TriangleMesh;
use std::collections::BTreeMap;
use std::path::Path;

/// Named polylines, `{"upper_lip": [[x, y, z], …], …}` in a JSON file.
pub type Lines = BTreeMap<String, Vec<[f64; 3]>>;

pub fn read(path: &Path) -> Result<Lines> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::file(path, e))?;
    let lines: Lines = serde_json::from_str(&text)
        .map_err(|e| Error::file(path, format!("not a line-landmark file ({e})")))?;
    for (name, pts) in &lines {
        if pts.len() < 2 {
            return Err(Error::file(
                path,
                format!("line '{name}' needs at least two points"),
            ));
        }
        if pts.iter().flatten().any(|v| !v.is_finite()) {
            return Err(Error::file(
                path,
                format!("line '{name}' has a non-finite coordinate"),
            ));
        }
    }
    Ok(lines)
}

pub fn write(path: &Path, lines: &Lines) -> Result<()> {
    let text = serde_json::to_string_pretty(lines).map_err(|e| Error::file(path, e))?;
    std::fs::write(path, text).map_err(|e| Error::file(path, e))
}

/// Reference lines as vertex chains: each point snapped to its nearest vertex, repeats removed.
pub fn snap_to_vertices(lines: &Lines, mesh: &TriangleMesh) -> BTreeMap<String, Vec<u32>> {
    lines
        .iter()
        .map(|(name, pts)| {
            let mut chain: Vec<u32> = Vec::new();
            for p in pts {
                let v = nearest_vertex(mesh, *p);
                if chain.last() != Some(&v) {
                    chain.push(v);
                }
            }
            (name.clone(), chain)
        })
        .collect()
}

pub fn nearest_vertex(mesh: &TriangleMesh, p: [f64; 3]) -> u32 {
    let d = |q: &[f64; 3]| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2);
    mesh.positions
        .iter()
        .enumerate()
        .min_by(|a, b| d(a.1).total_cmp(&d(b.1)))
        .map_or(0, |(i, _)| i as u32)
}

/// Closest point to `p` on a polyline.
pub fn closest_on_polyline(p: [f64; 3], line: &[[f64; 3]]) -> [f64; 3] {
    let mut best = line[0];
    let mut best_d = f64::INFINITY;
    for w in line.windows(2) {
        let (a, b) = (w[0], w[1]);
        let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let len2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
        let t = if len2 > 0.0 {
            (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1] + (p[2] - a[2]) * ab[2]) / len2)
                .clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = [a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]];
        let d = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2);
        if d < best_d {
            best_d = d;
            best = q;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_point_on_a_polyline() {
        let line = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 10.0, 0.0]];
        assert_eq!(closest_on_polyline([5.0, 3.0, 0.0], &line), [5.0, 0.0, 0.0]);
        assert_eq!(
            closest_on_polyline([12.0, 4.0, 1.0], &line),
            [10.0, 4.0, 0.0]
        );
        assert_eq!(
            closest_on_polyline([-3.0, -1.0, 0.0], &line),
            [0.0, 0.0, 0.0]
        );
    }
}
