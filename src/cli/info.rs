//! `facemorph info`: what is in a file.

use crate::error::Result;
use crate::mesh::TriangleMesh;
use std::path::Path;

pub fn run(path: &Path) -> Result<()> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "ply" | "obj" => {
            let m = TriangleMesh::read(path)?;
            let (lo, hi) = m.bounding_box();
            let boundary = m.boundary_vertices().iter().filter(|b| **b).count();
            println!(
                "{}: mesh, {} vertices, {} triangles, {} boundary vertices, area {:.1}, colours: {}, box {:?} .. {:?}",
                path.display(),
                m.positions.len(),
                m.triangles.len(),
                boundary,
                m.area(),
                if m.colors.is_some() { "yes" } else { "no" },
                lo,
                hi
            );
        }
        "json" | "ljson" | "pts" | "tlms" | "csv" => {
            let l = crate::landmarks::read(path)?;
            println!("{}: {} landmarks", path.display(), l.len());
            for lm in l.iter().take(100) {
                println!(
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
                );
            }
        }
        _ => println!("{}", crate::statismo::describe(path)?),
    }
    Ok(())
}
