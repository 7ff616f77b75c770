//! Area-weighted uniform sampling of a mesh surface.

use super::TriangleMesh;
use crate::vec3::{add, scale, sub};

pub(super) fn sample_surface(
    mesh: &TriangleMesh,
    n: usize,
    rng: &mut impl rand::Rng,
) -> Vec<([f64; 3], u32)> {
    let mut cumulative = Vec::with_capacity(mesh.triangles.len());
    let mut total = 0.0;
    for t in 0..mesh.triangles.len() {
        total += mesh.triangle_area(t);
        cumulative.push(total);
    }
    if !(total > 0.0 && total.is_finite()) {
        return Vec::new();
    }
    (0..n)
        .map(|_| {
            let u = rng.random::<f64>() * total;
            // First triangle whose running total exceeds u; zero-area triangles are never hit.
            let t = cumulative
                .partition_point(|&c| c <= u)
                .min(cumulative.len() - 1);
            let [a, b, c] = mesh.triangles[t].map(|v| mesh.positions[v as usize]);
            // sqrt of one uniform makes the density uniform over the triangle rather than
            // bunched at vertex a.
            let s = rng.random::<f64>().sqrt();
            let r = rng.random::<f64>();
            let p = add(
                a,
                add(scale(sub(b, a), s * (1.0 - r)), scale(sub(c, a), s * r)),
            );
            (p, t as u32)
        })
        .collect()
}
