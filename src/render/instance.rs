//! CPU twin of `shaders/instance.wgsl` and `shaders/normals.wgsl`: the face instance (mean + Σ α_k
//! column_k, f32) and its area-weighted vertex normals, gathered per vertex over a compressed
//! vertex → triangle list so neither side needs float atomics and both sum in the same order.

use super::morphable::Basis;
use rayon::prelude::*;

/// Triangles around each vertex, ascending: `triangles[offsets[v]..offsets[v + 1]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Adjacency {
    pub offsets: Vec<u32>,
    pub triangles: Vec<u32>,
}

impl Adjacency {
    pub fn new(triangles: &[[u32; 3]], vertices: usize) -> Self {
        let mut counts = vec![0u32; vertices + 1];
        for t in triangles {
            for &v in t {
                counts[v as usize + 1] += 1;
            }
        }
        for i in 0..vertices {
            counts[i + 1] += counts[i];
        }
        let offsets = counts.clone();
        let mut fill = counts;
        let mut list = vec![0u32; offsets[vertices] as usize];
        for (ti, t) in triangles.iter().enumerate() {
            for &v in t {
                list[fill[v as usize] as usize] = ti as u32;
                fill[v as usize] += 1;
            }
        }
        Adjacency {
            offsets,
            triangles: list,
        }
    }
}

/// Instance of `basis` at `alpha`, split over threads by value (each value's sum runs over the
/// components in order, as on the device).
pub fn instance(basis: &Basis, alpha: &[f32]) -> Vec<f32> {
    let d = basis.dim();
    let k = basis.rank().min(alpha.len());
    let mut x = basis.mean.clone();
    x.par_chunks_mut(4096).enumerate().for_each(|(c, out)| {
        let start = c * 4096;
        for (j, a) in alpha.iter().enumerate().take(k) {
            let col = &basis.columns[j * d + start..j * d + start + out.len()];
            for (o, &u) in out.iter_mut().zip(col) {
                *o += a * u;
            }
        }
    });
    x
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Unit area-weighted normals (zero for a vertex in no triangle or with cancelling normals). Each
/// triangle's (unnormalised) normal is computed once and gathered per vertex in adjacency order:
/// the same f32 sums as the shader, which recomputes it per vertex.
pub fn normals(positions: &[f32], triangles: &[[u32; 3]], adjacency: &Adjacency) -> Vec<[f32; 3]> {
    let p = |v: u32| {
        let i = 3 * v as usize;
        [positions[i], positions[i + 1], positions[i + 2]]
    };
    let faces: Vec<[f32; 3]> = triangles
        .par_iter()
        .with_min_len(1024)
        .map(|t| {
            let [a, b, c] = t.map(p);
            cross(sub(b, a), sub(c, a))
        })
        .collect();
    (0..adjacency.offsets.len() - 1)
        .into_par_iter()
        .with_min_len(1024)
        .map(|v| {
            let mut n = [0f32; 3];
            let (s, e) = (adjacency.offsets[v], adjacency.offsets[v + 1]);
            for &t in &adjacency.triangles[s as usize..e as usize] {
                let f = faces[t as usize];
                n = [n[0] + f[0], n[1] + f[1], n[2] + f[2]];
            }
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            if len > 0.0 {
                n.map(|x| x / len)
            } else {
                [0.0; 3]
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::TriangleMesh;

    #[test]
    fn normals_match_the_mesh_normals_and_instances_the_f64_sum() {
        let n = 10;
        let mesh = TriangleMesh {
            positions: (0..n * n)
                .map(|v| {
                    let (x, y) = ((v % n) as f64 * 2.0, (v / n) as f64 * 2.0);
                    [x, y, 0.02 * x * x - 0.03 * y * x]
                })
                .collect(),
            triangles: crate::mesh::grid_triangles(n),
            colors: None,
        };
        let pos: Vec<f32> = mesh
            .positions
            .iter()
            .flat_map(|p| p.map(|v| v as f32))
            .collect();
        let adj = Adjacency::new(&mesh.triangles, mesh.positions.len());
        for (a, b) in normals(&pos, &mesh.triangles, &adj)
            .iter()
            .zip(mesh.vertex_normals())
        {
            for c in 0..3 {
                assert!((a[c] as f64 - b[c]).abs() < 1e-5, "{a:?} {b:?}");
            }
        }
        let d = pos.len();
        let cols: Vec<f32> = (0..3 * d)
            .map(|i| ((i * 37 % 101) as f32 - 50.0) * 0.01)
            .collect();
        let basis = Basis::new(pos.clone(), cols.clone());
        let alpha = [0.5f32, -1.25, 2.0];
        let x = instance(&basis, &alpha);
        for i in 0..d {
            let want = pos[i] as f64
                + (0..3)
                    .map(|k| alpha[k] as f64 * cols[k * d + i] as f64)
                    .sum::<f64>();
            assert!((x[i] as f64 - want).abs() < 1e-4);
        }
    }
}

/// How an instance goes from the coefficients it was made with to new ones: all over, or by the
/// few columns whose coefficient changed (a proposal that moves the leading 10 of 200 reads a
/// twentieth of the basis). Deltas round a little differently from the full sum, so every
/// `REFRESH`-th update is a full one and the drift stays at f32 rounding.
#[derive(Clone, Debug, PartialEq)]
pub enum Update {
    Full,
    /// (column, new − old coefficient).
    Delta(Vec<(u32, f32)>),
}

pub const REFRESH: u32 = 128;

/// The update from `old` to `new`; `since_full` counts delta updates since the last full one.
pub fn plan(old: Option<&[f32]>, new: &[f32], since_full: &mut u32) -> Update {
    let Some(old) = old.filter(|o| o.len() == new.len()) else {
        *since_full = 0;
        return Update::Full;
    };
    let changes: Vec<(u32, f32)> = (0..new.len())
        .filter(|&k| old[k] != new[k])
        .map(|k| (k as u32, new[k] - old[k]))
        .collect();
    if 4 * changes.len() > new.len() || *since_full >= REFRESH {
        *since_full = 0;
        Update::Full
    } else {
        *since_full += 1;
        Update::Delta(changes)
    }
}

/// `x += Σ delta_k · column_k` over the changes, per value in the order given (as the device).
pub fn apply(basis: &Basis, x: &mut [f32], changes: &[(u32, f32)]) {
    let d = basis.dim();
    x.par_chunks_mut(4096).enumerate().for_each(|(c, out)| {
        let start = c * 4096;
        for &(k, a) in changes {
            let col = &basis.columns[k as usize * d + start..k as usize * d + start + out.len()];
            for (o, &u) in out.iter_mut().zip(col) {
                *o += a * u;
            }
        }
    });
}
