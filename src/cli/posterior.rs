//! `facemorph posterior`: condition a model on landmark observations (paper eq. 20).

use super::files::{read_gp, write_gp};
use crate::error::{Error, Result};
use crate::gp::posterior::{isotropic, Observation};
use crate::gp::LowRankGp;
use crate::landmarks::{self, Landmark};
use crate::mesh::point_triangle_closest;
use std::path::Path;

/// Observations pinning each reference landmark to the target landmark of the same id. Reference
/// landmarks are placed at their closest surface point (barycentric in a triangle); the noise is
/// the target's own covariance if its file gives one, else `noise` mm² isotropic.
pub fn observations(
    gp: &LowRankGp,
    reference: &[Landmark],
    targets: &[Landmark],
    noise: f64,
    path: &Path,
) -> Result<Vec<Observation>> {
    let mut obs = Vec::new();
    for t in targets {
        let Some(r) = landmarks::find(reference, &t.id) else {
            return Err(Error::file(
                path,
                format!(
                    "target landmark '{}' has no reference landmark of that id",
                    t.id
                ),
            ));
        };
        let (_, tri, _) = gp.reference.closest_point(r.point);
        let [a, b, c] = gp.reference.triangles[tri as usize];
        let p = &gp.reference.positions;
        let (q, bary) =
            point_triangle_closest(r.point, p[a as usize], p[b as usize], p[c as usize]);
        // The observed deformation moves the reference surface point to the target.
        let value = [t.point[0] - q[0], t.point[1] - q[1], t.point[2] - q[2]];
        obs.push(Observation {
            at: vec![(a, bary[0]), (b, bary[1]), (c, bary[2])],
            value,
            noise: t.noise.unwrap_or(isotropic(noise)),
        });
    }
    if obs.is_empty() {
        return Err(Error::file(path, "no landmarks"));
    }
    Ok(obs)
}

pub fn run(model: &Path, reference: &Path, targets: &Path, noise: f64, out: &Path) -> Result<()> {
    if !(noise.is_finite() && noise > 0.0) {
        crate::bail!("--noise must be a positive variance in mm², got {noise}");
    }
    let (gp, mut info) = read_gp(model)?;
    let r = landmarks::read(reference)?;
    landmarks::check_on_mesh(reference, &r, &gp.reference, 5.0)?;
    let t = landmarks::read(targets)?;
    let obs = observations(&gp, &r, &t, noise, targets)?;
    let post = gp.posterior(&obs)?;
    info.builder_name = format!("facemorph {} posterior", env!("CARGO_PKG_VERSION"));
    info.parameters
        .push(("posterior_targets".into(), targets.display().to_string()));
    let fit: f64 = obs
        .iter()
        .map(|o| {
            let mut d = 0.0;
            for a in 0..3 {
                let m: f64 =
                    o.at.iter()
                        .map(|&(v, w)| w * post.mean[3 * v as usize + a])
                        .sum();
                d += (m - o.value[a]).powi(2);
            }
            d.sqrt()
        })
        .sum::<f64>()
        / obs.len() as f64;
    let post_rank = post.rank();
    write_gp(out, post, info)?;
    println!(
        "posterior: {} landmarks, rank {} -> {}, mean landmark residual {:.3} mm; wrote {}",
        obs.len(),
        gp.rank(),
        post_rank,
        fit,
        out.display()
    );
    Ok(())
}
