//! Closest-point timings on registration-like queries: the host twin on all threads against the
//! GPU stage, for `facemorph bench closest-point`.

use super::gpu::{closest_all_auto, ClosestPointGpu};
use super::SurfaceIndex;
use crate::error::{Error, Result};
use crate::mesh::TriangleMesh;
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::path::Path;
use std::time::{Duration, Instant};

/// Timings of one mesh.
#[derive(Clone, Debug)]
pub struct Figures {
    pub mesh: String,
    pub triangles: usize,
    pub bvh_nodes: usize,
    pub bvh_depth: usize,
    pub queries: usize,
    /// `SurfaceIndex::new`: BVH, relayout and boundary data.
    pub build: Duration,
    /// One thread, mean over the first (up to) 10 000 queries.
    pub host_per_query: Duration,
    pub host_threads: usize,
    /// `SurfaceIndex::closest_all` on all threads.
    pub host: Duration,
    /// None without a GPU device (or with FACEMORPH_BACKEND=cpu).
    pub gpu: Option<GpuFigures>,
}

#[derive(Clone, Debug)]
pub struct GpuFigures {
    pub device: String,
    /// `ClosestPointGpu::new`: buffers and pipeline.
    pub upload: Duration,
    /// The shader alone (`ClosestPointGpu::query`), after one warm-up dispatch.
    pub shader: Duration,
    pub mean_visits: f64,
    /// What registration pays: the shader plus the host's f64 refinement (`closest_all_auto`).
    pub total: Duration,
    /// Largest |distance difference| of `total`'s answers from the host's.
    pub worst_difference: f64,
}

impl Figures {
    /// Host time over GPU time (`host / gpu.total`): above 1 the GPU path is faster.
    pub fn ratio(&self) -> Option<f64> {
        self.gpu
            .as_ref()
            .map(|g| self.host.as_secs_f64() / g.total.as_secs_f64())
    }
}

impl std::fmt::Display for Figures {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        write!(
            f,
            "{}: {} triangles, BVH depth {}, {} nodes; build {:.0} ms; host 1 thread {:.2} µs/query; \
             {} queries on {} threads {:.1} ms",
            self.mesh,
            self.triangles,
            self.bvh_depth,
            self.bvh_nodes,
            ms(self.build),
            self.host_per_query.as_secs_f64() * 1e6,
            self.queries,
            self.host_threads,
            ms(self.host)
        )?;
        match (&self.gpu, self.ratio()) {
            (Some(g), Some(ratio)) => write!(
                f,
                "\n{}: {}: upload+pipeline {:.0} ms; shader {:.1} ms (mean {:.1} visits), \
                 with host refinement {:.1} ms (worst |Δd| vs host {:.1e}); host/GPU {ratio:.2}",
                self.mesh,
                g.device,
                ms(g.upload),
                ms(g.shader),
                g.mean_visits,
                ms(g.total),
                g.worst_difference
            ),
            _ => write!(f, "\n{}: no GPU device", self.mesh),
        }
    }
}

/// Times `n` registration-like queries (surface samples moved by N(0, 2 mm) noise, seed 1) on the
/// meshes of `meshes(shared_data)`: building the index, the host traversal on one thread and on
/// all threads, and, when a GPU device exists, the upload, the shader alone and the shader with
/// the host refinement that registration uses. Wall-clock times of single runs (after a warm-up
/// dispatch on the GPU), so they vary a few percent from run to run.
pub fn queries(n: usize, shared_data: Option<&Path>) -> Result<Vec<Figures>> {
    meshes(shared_data)?
        .iter()
        .map(|(name, mesh)| queries_on(name, mesh, n))
        .collect()
}

/// The average face template scaled to a face-sized box (its file is in units of ~1e5) and the
/// real scan, from the shared data folder (`menpo3d/`); a synthetic 160 × 160 curved grid when no
/// folder is given. A folder that is missing or holds neither is an error, not the grid.
pub fn meshes(shared_data: Option<&Path>) -> Result<Vec<(String, TriangleMesh)>> {
    let mut out = Vec::new();
    if let Some(dir) = shared_data {
        if !dir.is_dir() {
            return Err(Error::file(dir, "--data: not a folder"));
        }
        let template = dir.join("menpo3d/template.ply");
        if template.is_file() {
            let m = TriangleMesh::read(&template)?;
            let (lo, hi) = m.bounding_box();
            let s = 160.0 / (hi[0] - lo[0]);
            out.push((
                "menpo3d template".into(),
                m.transformed(|p| p.map(|v| v * s)),
            ));
        }
        let james = dir.join("menpo3d/james.obj");
        if james.is_file() {
            out.push(("menpo3d james scan".into(), TriangleMesh::read(&james)?));
        }
        if out.is_empty() {
            return Err(Error::file(
                dir,
                "--data: holds neither menpo3d/template.ply nor menpo3d/james.obj",
            ));
        }
    }
    if out.is_empty() {
        out.push(("synthetic grid 160x160".into(), curved_grid(160, 80.0)?));
    }
    Ok(out)
}

/// The timings of `queries` on one mesh.
pub fn queries_on(name: &str, mesh: &TriangleMesh, n: usize) -> Result<Figures> {
    let t = Instant::now();
    let index = SurfaceIndex::new(mesh)?;
    let build = t.elapsed();
    let mut rng = StdRng::seed_from_u64(1);
    let noise = Normal::new(0.0, 2.0).expect("a valid normal distribution");
    let qs: Vec<[f64; 3]> = mesh
        .sample_surface(n, &mut rng)
        .into_iter()
        .map(|(p, _)| p.map(|v| v + noise.sample(&mut rng)))
        .collect();

    let single = &qs[..qs.len().min(10_000)];
    let t = Instant::now();
    let mut s = 0.0;
    for &p in single {
        s += index.closest(p).distance;
    }
    let host_per_query = t.elapsed() / single.len().max(1) as u32;
    std::hint::black_box(s);
    let t = Instant::now();
    let host_answers = index.closest_all(&qs);
    let host = t.elapsed();

    let gpu = match crate::gpu::context() {
        None => None,
        Some(_) => {
            let t = Instant::now();
            let gpu = ClosestPointGpu::new(&index)?;
            let upload = t.elapsed();
            gpu.query(&qs[..qs.len().min(64)])?; // compiles and caches the dispatch path
            let t = Instant::now();
            let raw = gpu.query(&qs)?;
            let shader = t.elapsed();
            let t = Instant::now();
            let answers = closest_all_auto(&index, Some(&gpu), &qs)?;
            let total = t.elapsed();
            Some(GpuFigures {
                device: gpu.describe(),
                upload,
                shader,
                mean_visits: raw.iter().map(|g| g.visits as f64).sum::<f64>()
                    / raw.len().max(1) as f64,
                total,
                worst_difference: answers
                    .iter()
                    .zip(&host_answers)
                    .map(|(a, c)| (a.distance - c.distance).abs())
                    .fold(0.0, f64::max),
            })
        }
    };
    Ok(Figures {
        mesh: name.to_string(),
        triangles: mesh.triangles.len(),
        bvh_nodes: index.flat().nodes.len(),
        bvh_depth: index.flat().max_depth,
        queries: qs.len(),
        build,
        host_per_query,
        host_threads: rayon::current_num_threads(),
        host,
        gpu,
    })
}

/// A face-sized curved grid, `n × n` vertices over ±`half_width` mm (the tests' `symmetric_grid`).
fn curved_grid(n: usize, half_width: f64) -> Result<TriangleMesh> {
    let mut positions = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            let x = -half_width + 2.0 * half_width * i as f64 / (n - 1) as f64;
            let y = -half_width + 2.0 * half_width * j as f64 / (n - 1) as f64;
            positions.push([x, y, 60.0 - (x * x + 0.5 * y * y) / 200.0]);
        }
    }
    let mut triangles = Vec::with_capacity(2 * (n - 1) * (n - 1));
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = (j * n + i) as u32;
            let (b, c) = (a + 1, a + n as u32);
            triangles.push([a, b, c + 1]);
            triangles.push([a, c + 1, c]);
        }
    }
    TriangleMesh::new(positions, triangles)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_of_a_small_grid() {
        let f = queries_on("grid", &curved_grid(20, 80.0).unwrap(), 300).unwrap();
        assert_eq!((f.triangles, f.queries), (2 * 19 * 19, 300));
        assert!(f.host_per_query > Duration::ZERO && f.host > Duration::ZERO);
        if let Some(g) = &f.gpu {
            assert!(g.worst_difference < 1e-3, "{f}");
            assert!(f.ratio().unwrap() > 0.0);
        }
        assert!(f.to_string().starts_with("grid: 722 triangles"), "{f}");
    }
}
