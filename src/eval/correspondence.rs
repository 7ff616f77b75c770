//! Where the true correspondence is known (`TRUTH/<name>.ply` in the reference topology), the
//! per-vertex error |registered_v − truth_v|.

use super::{registrations, skipped_summary, write_json, Skipped};
use crate::error::{Error, Result};
use crate::mesh::TriangleMesh;
use crate::stats::ErrorStats;
use crate::vec3::dist;
use serde::Serialize;
use std::path::Path;

#[derive(Clone, Debug, Serialize)]
pub struct TargetCorrespondence {
    pub name: String,
    #[serde(flatten)]
    pub stats: ErrorStats,
}

#[derive(Clone, Debug, Serialize)]
pub struct CorrespondenceEval {
    pub targets: Vec<TargetCorrespondence>,
    /// Over every vertex of every target.
    pub overall: ErrorStats,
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
        all.extend_from_slice(&e);
        targets.push(TargetCorrespondence {
            name: r.name.clone(),
            stats: ErrorStats::of(&e),
        });
    }
    let eval = CorrespondenceEval {
        targets,
        overall: ErrorStats::of(&all),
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
