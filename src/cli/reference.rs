//! `facemorph prepare-reference`: the example reference face, in millimetres with its mirror plane
//! at x = 0, from the menpo3d template (see `crate::reference`).

use super::files::write_atomic;
use crate::error::{Error, Result};
use crate::landmarks;
use crate::mesh::TriangleMesh;
use crate::reference::{asymmetry, james_to_ibug, normalise};
use std::path::Path;

pub fn run(template: &Path, template_landmarks: &Path, size_from: &Path, out: &Path) -> Result<()> {
    let mesh = TriangleMesh::read(template)?;
    let lms = landmarks::read(template_landmarks)?;
    if lms.len() != 68 {
        return Err(Error::file(
            template_landmarks,
            format!("expected the 68 iBUG landmarks, found {}", lms.len()),
        ));
    }
    let james = landmarks::read(size_from)?;
    if james.len() != 68 {
        return Err(Error::file(
            size_from,
            format!("expected 68 landmarks, found {}", james.len()),
        ));
    }
    let order = james_to_ibug();
    let target: Vec<[f64; 3]> = order.iter().map(|&i| james[i].point).collect();
    let (m, l) = normalise(&mesh, &lms, &target)?;
    let pts: Vec<[f64; 3]> = l.iter().map(|x| x.point).collect();
    std::fs::create_dir_all(out).map_err(|e| Error::file(out, e))?;
    let mp = out.join("reference.ply");
    let lp = out.join("reference.json");
    write_atomic(&mp, |t| m.write(t))?;
    write_atomic(&lp, |t| landmarks::write(t, &l))?;
    let (lo, hi) = m.bounding_box();
    println!(
        "reference: {} vertices, size {:.0} × {:.0} × {:.0} mm, landmark asymmetry {:.2} mm; wrote {} and {}",
        m.positions.len(),
        hi[0] - lo[0],
        hi[1] - lo[1],
        hi[2] - lo[2],
        asymmetry(&pts),
        mp.display(),
        lp.display()
    );
    Ok(())
}
