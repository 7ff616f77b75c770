//! How good a folder of registrations (`facemorph register` output) is.
//!
//! - `eval landmarks`: the paper's Table I. Each reference landmark is placed on the reference
//!   surface (closest point, as a triangle and barycentric weights), carried to every registered
//!   mesh (same topology) by those weights, and compared with the target's annotated landmark of
//!   the same id. Mean ± std (population std, mm) per face region of the iBUG 68 scheme.
//! - `eval correspondence`: where the true correspondence is known (`TRUTH/<name>.ply` in the
//!   reference topology), the per-vertex error |registered_v − truth_v|.
//!
//! Targets whose registration failed, or whose files are missing or corrupt, are skipped with a
//! reason (listed under "skipped" in the JSON); bad inputs are errors.

pub mod correspondence;
pub mod landmarks;
pub mod regions;
pub mod scan_error;

use crate::error::{Error, Result};
use crate::mesh::TriangleMesh;
use crate::output::write_atomic;
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Skipped {
    pub name: String,
    pub reason: String,
}

/// A registration whose report says "ok", with its mesh.
pub(crate) struct Registered {
    pub name: String,
    pub mesh: TriangleMesh,
}

/// Sub-folders of `out` (not hidden: `.name.partial` folders are unfinished), in name order; the
/// ones that cannot be used go to `skipped`, with the reason.
pub(crate) fn registrations(out: &Path, skipped: &mut Vec<Skipped>) -> Result<Vec<Registered>> {
    if !out.is_dir() {
        return Err(Error::file(
            out,
            "not a folder of registrations (facemorph register -o)",
        ));
    }
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(out)
        .map_err(|e| Error::file(out, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .filter(|p| {
            !p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with('.'))
        })
        .collect();
    dirs.sort();
    let mut found = Vec::new();
    for dir in dirs {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        let mut skip = |reason: String| {
            skipped.push(Skipped {
                name: name.clone(),
                reason,
            })
        };
        let rp = dir.join("report.json");
        let text = match std::fs::read_to_string(&rp) {
            Ok(t) => t,
            Err(e) => {
                skip(format!("{}: {e}", rp.display()));
                continue;
            }
        };
        let v: serde_json::Value = match serde_json::from_str(&text) {
            Ok(v) => v,
            Err(e) => {
                skip(format!("{}: corrupt report ({e})", rp.display()));
                continue;
            }
        };
        match v["status"].as_str() {
            Some("ok") => {}
            Some(s) => {
                let why = v["error"].as_str().unwrap_or("no error given");
                skip(format!("registration {s}: {why}"));
                continue;
            }
            None => {
                skip(format!("{}: no \"status\"", rp.display()));
                continue;
            }
        }
        match TriangleMesh::read(&dir.join("registered.ply")) {
            Ok(mesh) => found.push(Registered {
                name: name.clone(),
                mesh,
            }),
            Err(e) => skip(e.to_string()),
        }
    }
    Ok(found)
}

/// The reference mesh: the representer of a statismo model or of a BFM-2017 model's shape
/// (`.h5`), or a mesh file.
pub fn read_reference(path: &Path) -> Result<TriangleMesh> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if ext == "ply" || ext == "obj" {
        return TriangleMesh::read(path);
    }
    Ok(crate::gp::file::read_gp(path)?.0.reference)
}

pub(crate) fn write_json(path: &Path, v: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(v).map_err(|e| Error::msg(e.to_string()))?;
    crate::output::not_a_link(path)?;
    write_atomic(path, |tmp| {
        std::fs::write(tmp, &text).map_err(|e| Error::file(tmp, e))
    })
}

/// "a: why; b: why" for an error message, the first few.
pub(crate) fn skipped_summary(s: &[Skipped]) -> String {
    if s.is_empty() {
        return "none found".into();
    }
    let mut parts: Vec<String> = s
        .iter()
        .take(3)
        .map(|k| format!("{}: {}", k.name, k.reason))
        .collect();
    if s.len() > 3 {
        parts.push(format!("{} more", s.len() - 3));
    }
    parts.join("; ")
}
