//! Where the true correspondence is known (`TRUTH/<name>.ply` in the reference topology), the
//! per-vertex error |registered_v − truth_v|, overall and by distance from the reference's
//! border: a registration that shrinks away from its border (or slides along it) shows there
//! first, while its surface distance stays small.

use super::{registrations, skipped_summary, write_json, Skipped};
use crate::closest_point::SurfaceIndex;
use crate::error::{Error, Result};
use crate::mesh::TriangleMesh;
use crate::stats::ErrorStats;
use crate::vec3::dist;
use serde::Serialize;
use std::path::Path;

/// Upper ends (mm) of the border bands; the last band is everything farther in.
pub const BAND_EDGES: [f64; 3] = [8.0, 16.0, 30.0];

/// The errors of the vertices whose distance to the mesh's border lies in [from, to).
#[derive(Clone, Debug, Serialize)]
pub struct Band {
    pub from: f64,
    pub to: f64,
    #[serde(flatten)]
    pub stats: ErrorStats,
}

impl Band {
    pub fn label(&self) -> String {
        if self.to.is_finite() {
            format!("{:.0}-{:.0} mm", self.from, self.to)
        } else {
            format!(">{:.0} mm", self.from)
        }
    }
}

/// Per-vertex distance (mm, Euclidean) from `mesh`'s border; +inf for a closed mesh.
pub fn border_distance(mesh: &TriangleMesh) -> Result<Vec<f64>> {
    Ok(SurfaceIndex::new(mesh)?.vertex_boundary_distance().to_vec())
}

/// `errors` (one per vertex) grouped by border distance into the bands of [`BAND_EDGES`].
pub fn border_bands(border_distance: &[f64], errors: &[f64]) -> Vec<Band> {
    let mut edges = vec![0.0];
    edges.extend(BAND_EDGES);
    edges.push(f64::INFINITY);
    edges
        .windows(2)
        .map(|w| {
            let e: Vec<f64> = border_distance
                .iter()
                .zip(errors)
                .filter(|(d, _)| **d >= w[0] && (**d < w[1] || w[1] == f64::INFINITY))
                .map(|(_, e)| *e)
                .collect();
            Band {
                from: w[0],
                to: w[1],
                stats: ErrorStats::of(&e),
            }
        })
        .collect()
}

/// Bands summed over several meshes: (border distances, errors) of each.
pub fn pooled_bands<'a>(parts: impl IntoIterator<Item = (&'a [f64], &'a [f64])>) -> Vec<Band> {
    let (mut d, mut e) = (Vec::new(), Vec::new());
    for (bd, er) in parts {
        d.extend_from_slice(bd);
        e.extend_from_slice(er);
    }
    border_bands(&d, &e)
}

#[derive(Clone, Debug, Serialize)]
pub struct TargetCorrespondence {
    pub name: String,
    #[serde(flatten)]
    pub stats: ErrorStats,
    pub bands: Vec<Band>,
}

#[derive(Clone, Debug, Serialize)]
pub struct CorrespondenceEval {
    pub targets: Vec<TargetCorrespondence>,
    /// Over every vertex of every target.
    pub overall: ErrorStats,
    pub overall_bands: Vec<Band>,
    pub skipped: Vec<Skipped>,
}

/// Evaluates and writes `OUT/eval-correspondence.json`.
pub fn correspondence(registrations_dir: &Path, truth: &Path) -> Result<CorrespondenceEval> {
    if !truth.is_dir() {
        return Err(Error::file(
            truth,
            "not a folder of ground-truth meshes (<name>.ply)",
        ));
    }
    let mut skipped = Vec::new();
    let regs = registrations(registrations_dir, &mut skipped)?;
    let mut targets = Vec::new();
    let mut all = Vec::new();
    let mut all_border = Vec::new();
    for r in &regs {
        let mut skip = |reason: String| {
            skipped.push(Skipped {
                name: r.name.clone(),
                reason,
            })
        };
        let Some(tp) = ["ply", "obj"]
            .iter()
            .map(|e| truth.join(format!("{}.{e}", r.name)))
            .find(|p| p.is_file())
        else {
            skip(format!("no {}/{}.ply", truth.display(), r.name));
            continue;
        };
        let t = match TriangleMesh::read(&tp) {
            Ok(t) => t,
            Err(e) => {
                skip(e.to_string());
                continue;
            }
        };
        if t.positions.len() != r.mesh.positions.len() {
            skip(format!(
                "{} has {} vertices but registered.ply has {}: not the reference topology",
                tp.display(),
                t.positions.len(),
                r.mesh.positions.len()
            ));
            continue;
        }
        let e: Vec<f64> = r
            .mesh
            .positions
            .iter()
            .zip(&t.positions)
            .map(|(&a, &b)| dist(a, b))
            .collect();
        // The truth is in the reference topology, so its border is the reference's.
        let bd = match border_distance(&t) {
            Ok(bd) => bd,
            Err(e) => {
                skip(format!("{}: {e}", tp.display()));
                continue;
            }
        };
        all.extend_from_slice(&e);
        all_border.extend_from_slice(&bd);
        targets.push(TargetCorrespondence {
            name: r.name.clone(),
            stats: ErrorStats::of(&e),
            bands: border_bands(&bd, &e),
        });
    }
    let eval = CorrespondenceEval {
        targets,
        overall: ErrorStats::of(&all),
        overall_bands: border_bands(&all_border, &all),
        skipped,
    };
    if eval.targets.is_empty() {
        return Err(Error::file(
            registrations_dir,
            format!(
                "no registration could be evaluated ({})",
                skipped_summary(&eval.skipped)
            ),
        ));
    }
    let out = registrations_dir.join("eval-correspondence.json");
    write_json(&out, &eval)?;
    Ok(eval)
}

impl CorrespondenceEval {
    /// The per-target table and the border-band breakdown as `eval correspondence` prints them.
    pub fn lines(&self) -> Vec<String> {
        let row = |name: &str, s: &crate::stats::ErrorStats| {
            format!(
                "{:<24} {:>8} {:>10.3} {:>10.3} {:>10.3} {:>10.3}",
                name, s.n, s.mean, s.median, s.p95, s.max
            )
        };
        let mut out = vec![format!(
            "{:<24} {:>8} {:>10} {:>10} {:>10} {:>10}",
            "target", "vertices", "mean (mm)", "median", "p95", "max"
        )];
        out.extend(self.targets.iter().map(|t| row(&t.name, &t.stats)));
        out.push(row("overall", &self.overall));
        out.push(String::new());
        out.push("by distance from the reference's border (all targets):".into());
        out.extend(self.overall_bands.iter().map(|b| row(&b.label(), &b.stats)));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_split_the_errors_by_border_distance() {
        let d = [0.0, 7.9, 8.0, 20.0, 30.0, f64::INFINITY];
        let e = [1.0, 3.0, 5.0, 7.0, 9.0, 11.0];
        let b = border_bands(&d, &e);
        let means: Vec<f64> = b.iter().map(|b| b.stats.mean).collect();
        assert_eq!(means, [2.0, 5.0, 7.0, 10.0]);
        assert_eq!(b.iter().map(|b| b.stats.n).sum::<usize>(), 6);
        assert_eq!(b[3].label(), ">30 mm");
        assert_eq!(b[0].label(), "0-8 mm");
    }
}
