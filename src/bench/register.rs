//! Algorithm 1's whole schedule on a random face of the prior itself, moved by a similarity.

use crate::error::{Error, Result};
use crate::gp::file::{read_gp, write_gp};
use crate::gp::prior;
use crate::gpu::Backend;
use crate::landmarks::Landmark;
use crate::mesh::{decimate, TriangleMesh};
use rand::SeedableRng;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub struct Run {
    pub vertices: usize,
    pub seconds: f64,
    pub iterations: usize,
    pub peak_mib: f64,
    pub mean_distance: f64,
}

/// Builds the benchmark prior at `size` vertices into `dir` and returns the model file.
pub fn prepare(s: &super::prior::Setup, size: usize, dir: &Path) -> Result<PathBuf> {
    let full = TriangleMesh::read(&s.reference)?;
    let mesh = decimate::to_vertex_count(&full, size);
    std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, e))?;
    let ref_path = dir.join("reference.ply");
    mesh.write(&ref_path)?;
    let built = prior::build(&s.options(ref_path, Backend::Auto), |_| {})?;
    let prior_path = dir.join("prior.h5");
    write_gp(&prior_path, built.gp, Default::default())?;
    Ok(prior_path)
}

/// One registration in this process.
pub fn measure(prior_path: &Path, landmarks: &Path) -> Result<Run> {
    let (gp, _) = read_gp(prior_path)?;
    let ref_lms = crate::landmarks::read(landmarks)?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let u = gp.sample(&mut rng);
    let (c, s) = (0.2f64.cos(), 0.2f64.sin());
    let move_ = |p: [f64; 3]| {
        [
            c * p[0] + s * p[2] + 5.0,
            p[1] - 3.0,
            -s * p[0] + c * p[2] + 2.0,
        ]
    };
    let target = gp.warp(&u).transformed(move_);
    let tl: Vec<Landmark> = ref_lms
        .iter()
        .map(|l| {
            let v = crate::register::lines::nearest_vertex(&gp.reference, l.point) as usize;
            let p = [
                l.point[0] + u[3 * v],
                l.point[1] + u[3 * v + 1],
                l.point[2] + u[3 * v + 2],
            ];
            Landmark {
                id: l.id.clone(),
                point: move_(p),
                noise: None,
            }
        })
        .collect();
    let input = crate::register::Input {
        model: &gp,
        reference_landmarks: &ref_lms,
        target: &target,
        target_landmarks: &tl,
        lines: None,
    };
    let t = Instant::now();
    let r = crate::register::register(&input, &Default::default())?;
    Ok(Run {
        vertices: gp.n_points(),
        seconds: t.elapsed().as_secs_f64(),
        iterations: r.report.levels.iter().map(|l| l.iterations).sum(),
        peak_mib: super::peak_rss_mib(),
        mean_distance: r.report.mean_distance,
    })
}
