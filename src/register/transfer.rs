//! Transferring deformations through a registration: a mesh in another topology (an expression of
//! the registered neutral, say) moves the registered reference vertices by the displacement of the
//! surface point each one landed on, brought back into the reference frame.

use super::Registration;
use crate::closest_point::SurfaceIndex;
use crate::error::{Error, Result};
use crate::mesh::TriangleMesh;

/// The deformation field on the reference (3N, reference frame) that `displaced` — the target in
/// the same topology, moved — applies at the registration's correspondences.
pub fn transfer(
    reg: &Registration,
    target: &SurfaceIndex,
    displaced: &TriangleMesh,
) -> Result<Vec<f64>> {
    let t = target.mesh();
    if displaced.positions.len() != t.positions.len() {
        return Err(Error::msg(format!(
            "the displaced mesh has {} vertices, the registered target {}: they must share a topology",
            displaced.positions.len(),
            t.positions.len()
        )));
    }
    let (r, s, _) = reg.to_target;
    let closest = target.closest_all(&reg.mesh.positions);
    let mut field = Vec::with_capacity(3 * closest.len());
    for c in &closest {
        let tri = t.triangles[c.triangle as usize];
        let mut d = [0.0; 3];
        for (k, &v) in tri.iter().enumerate() {
            for a in 0..3 {
                d[a] +=
                    c.bary[k] * (displaced.positions[v as usize][a] - t.positions[v as usize][a]);
            }
        }
        // Target frame → reference frame: the inverse of x ↦ sRx + t acts on vectors as Rᵀd / s.
        for a in 0..3 {
            field.push((0..3).map(|b| r[b][a] * d[b]).sum::<f64>() / s);
        }
    }
    Ok(field)
}
