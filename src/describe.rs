//! What is in a file, as the lines `facemorph info` prints: a model (.h5), a mesh (.ply/.obj) or a
//! landmark file, chosen by its extension.

use crate::error::{Error, Result};
use crate::mesh::TriangleMesh;
use std::path::Path;

/// The description of `path`, line by line (at most 100 landmarks listed).
pub fn file(path: &Path) -> Result<Vec<String>> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "ply" | "obj" => Ok(vec![format!(
            "{}: mesh, {}",
            path.display(),
            TriangleMesh::read(path)?.summary()
        )]),
        "json" | "ljson" | "pts" | "tlms" | "csv" => {
            let l = crate::landmarks::read(path)?;
            let mut out = vec![format!("{}: {} landmarks", path.display(), l.len())];
            out.extend(l.iter().take(100).map(|lm| {
                format!(
                    "  {:>8}  {:10.3} {:10.3} {:10.3}{}",
                    lm.id,
                    lm.point[0],
                    lm.point[1],
                    lm.point[2],
                    if lm.noise.is_some() {
                        "  (with noise)"
                    } else {
                        ""
                    }
                )
            }));
            Ok(out)
        }
        "h5" | "hdf5" => Ok(vec![crate::model::file::describe(path)?]),
        _ => Err(Error::file(
            path,
            "unknown file type (a model is .h5, a mesh .ply or .obj, landmarks .json, .ljson, \
             .pts, .tlms or .csv)",
        )),
    }
}
