//! The training set: the registrations `register` wrote (`DIR/NAME/registered.ply`, all in the
//! reference's topology; or a flat folder of such meshes), and which of them are neutral faces and
//! which are expressions of one.
//!
//! Expression pairs are found by name: `ID_neutral` is the neutral face of `ID`, and `ID_EXPR`
//! (any other suffix after the last `_`) an expression of it when `ID_neutral` exists. Every
//! other registration is a neutral face of its own.

use crate::error::{Error, Result};
use crate::mesh::TriangleMesh;
use faer::Mat;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, PartialEq)]
pub struct Registration {
    pub name: String,
    pub mesh: PathBuf,
}

/// The registrations under `dir` whose `report.json` says "ok" (or that have none), sorted by
/// name; the names of those skipped (failed registrations) come second.
pub fn discover(dir: &Path) -> Result<(Vec<Registration>, Vec<String>)> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::file(dir, e))?;
    let mut found = Vec::new();
    let mut skipped = Vec::new();
    for e in entries {
        let e = e.map_err(|e| Error::file(dir, e))?;
        let sub = e.path();
        if !sub.is_dir() {
            continue;
        }
        let name = e.file_name().to_string_lossy().to_string();
        // A killed run's `.NAME.partial-PID` is no registration.
        if name.starts_with('.') {
            continue;
        }
        let report = sub.join("report.json");
        let ok = match std::fs::read_to_string(&report) {
            Err(_) => true,
            Ok(t) => {
                let v: serde_json::Value = serde_json::from_str(&t)
                    .map_err(|e| Error::file(&report, format!("invalid JSON: {e}")))?;
                v["status"] == "ok"
            }
        };
        let mesh = sub.join("registered.ply");
        if ok && mesh.is_file() {
            found.push(Registration { name, mesh });
        } else if report.is_file() {
            skipped.push(name);
        }
    }
    if found.is_empty() && skipped.is_empty() {
        // A flat folder of meshes in the reference's topology (e.g. `facemorph sample` output).
        for e in std::fs::read_dir(dir).map_err(|e| Error::file(dir, e))? {
            let p = e.map_err(|e| Error::file(dir, e))?.path();
            let ext = p.extension().map(|e| e.to_string_lossy().to_lowercase());
            if p.is_file() && matches!(ext.as_deref(), Some("ply" | "obj")) {
                let name = p
                    .file_stem()
                    .map_or(String::new(), |s| s.to_string_lossy().to_string());
                found.push(Registration { name, mesh: p });
            }
        }
    }
    found.sort_by(|a, b| a.name.cmp(&b.name));
    skipped.sort();
    if found.is_empty() {
        return Err(Error::file(
            dir,
            "no registrations (folders NAME/ with a registered.ply and an \"ok\" report.json, or \
             .ply/.obj meshes)",
        ));
    }
    Ok((found, skipped))
}

/// Neutral faces and expressions, as indices into the registrations.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pairs {
    pub neutral: Vec<usize>,
    /// (expression, its neutral).
    pub expressions: Vec<(usize, usize)>,
}

pub fn pair(regs: &[Registration]) -> Pairs {
    let neutral_of = |id: &str| regs.iter().position(|r| r.name == format!("{id}_neutral"));
    let mut p = Pairs::default();
    for (i, r) in regs.iter().enumerate() {
        match r.name.rsplit_once('_') {
            Some((_, "neutral")) => p.neutral.push(i),
            Some((id, _)) => match neutral_of(id) {
                Some(n) => p.expressions.push((i, n)),
                None => p.neutral.push(i),
            },
            None => p.neutral.push(i),
        }
    }
    p
}

/// Reads the meshes into the columns of a 3N × n matrix, checking each against the topology of
/// `reference` (vertex count and triangles). Memory: the matrix, plus one mesh per thread.
pub fn load(
    regs: &[Registration],
    reference: &TriangleMesh,
    progress: &(dyn Fn() + Sync),
) -> Result<Mat<f64>> {
    let d = 3 * reference.positions.len();
    let mut data = Mat::<f64>::zeros(d, regs.len());
    // In chunks, so only a few meshes beyond the matrix are in memory at once.
    for (c, chunk) in regs.chunks(16).enumerate() {
        let meshes: Vec<TriangleMesh> = chunk
            .par_iter()
            .map(|r| -> Result<TriangleMesh> {
                let m = TriangleMesh::read(&r.mesh)?;
                if m.positions.len() != reference.positions.len() {
                    return Err(Error::file(
                        &r.mesh,
                        format!(
                            "{} vertices, the reference has {}: not a registration of it",
                            m.positions.len(),
                            reference.positions.len()
                        ),
                    ));
                }
                if m.triangles != reference.triangles {
                    return Err(Error::file(
                        &r.mesh,
                        "its triangles differ from the reference's: not a registration of it",
                    ));
                }
                progress();
                Ok(m)
            })
            .collect::<Result<_>>()?;
        for (k, m) in meshes.iter().enumerate() {
            data.col_as_slice_mut(16 * c + k)
                .copy_from_slice(m.positions.as_flattened());
        }
    }
    Ok(data)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn regs(names: &[&str]) -> Vec<Registration> {
        names
            .iter()
            .map(|n| Registration {
                name: n.to_string(),
                mesh: PathBuf::new(),
            })
            .collect()
    }

    #[test]
    fn expressions_pair_with_the_neutral_of_the_same_id() {
        let r = regs(&[
            "a_neutral",
            "a_smile",
            "a_jawOpen",
            "b_smile",
            "c",
            "c_neutral",
        ]);
        let p = pair(&r);
        // b_smile has no b_neutral: a face of its own; c and c_neutral both neutral faces.
        assert_eq!(p.neutral, vec![0, 3, 4, 5]);
        assert_eq!(p.expressions, vec![(1, 0), (2, 0)]);
    }
}
