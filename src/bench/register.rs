//! Algorithm 1's whole schedule on a random face of the prior itself, moved by a similarity.

use crate::error::{Error, Result};
use crate::gp::file::{read_gp, write_gp};
use crate::gp::prior;
use crate::gpu::Backend;
use crate::landmarks::Landmark;
use crate::mesh::{decimate, TriangleMesh};
use rand::SeedableRng;
use std::path::{Path, PathBuf};
use std::process::Command;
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

impl Run {
    /// The `BENCH` line a child process prints for its parent.
    pub fn line(&self) -> String {
        format!(
            "BENCH {} {:.3} {} {:.1} {:.4}",
            self.vertices, self.seconds, self.iterations, self.peak_mib, self.mean_distance
        )
    }

    fn parse(f: &[String]) -> Result<Run> {
        Ok(Run {
            vertices: super::number(f, 0)?,
            seconds: super::number(f, 1)?,
            iterations: super::number(f, 2)?,
            peak_mib: super::number(f, 3)?,
            mean_distance: super::number(f, 4)?,
        })
    }
}

/// Every size of `s`: a prior built at that size, then one registration with closest points on
/// the GPU and one on the CPU twin, each in a child process of `exe` (the `facemorph` binary,
/// which answers `bench register --one-prior P` with [`Run::line`]).
pub fn compare(exe: &Path, s: &super::prior::Setup) -> Result<Vec<super::Pair<Run>>> {
    let mut out = Vec::new();
    for &size in &s.sizes {
        let dir = tempfile::Builder::new()
            .prefix("facemorph-bench-register-")
            .tempdir()
            .map_err(|e| Error::msg(format!("temporary folder: {e}")))?;
        let prior_path = prepare(s, size, dir.path())?;
        let one = |cpu: bool| {
            let mut cmd = Command::new(exe);
            cmd.args(["bench", "register", "--one-prior"])
                .arg(&prior_path)
                .arg("--landmarks")
                .arg(&s.landmarks);
            if cpu {
                cmd.env("FACEMORPH_BACKEND", "cpu");
            }
            super::child(cmd).and_then(|f| Run::parse(&f))
        };
        out.push(super::Pair {
            size,
            gpu: one(false),
            cpu: one(true),
        });
    }
    Ok(out)
}

/// Algorithm 1's whole schedule and its time per L-BFGS iteration at each size, closest points on
/// the GPU stage and on the CPU twin (children of `exe`). The target is a random face of the prior
/// itself, moved by a similarity.
pub fn report(exe: &Path, s: &super::prior::Setup, out: &mut dyn FnMut(String)) -> Result<()> {
    out(format!("machine: {}", super::machine()));
    out(format!(
        "registration, face prior rank {}, default schedule (6 levels × 20 iterations)",
        s.rank
    ));
    out(format!(
        "{:>9} {:>6} {:>10} {:>8} {:>12} {:>10} {:>10}",
        "vertices", "", "schedule s", "iters", "s/iteration", "peak MiB", "mean mm"
    ));
    let row = |r: &Run, backend: &str| {
        format!(
            "{:>9} {:>6} {:>10.2} {:>8} {:>12.3} {:>10.0} {:>10.3}",
            r.vertices,
            backend,
            r.seconds,
            r.iterations,
            r.seconds / r.iterations as f64,
            r.peak_mib,
            r.mean_distance
        )
    };
    let pairs = compare(exe, s)?;
    super::pair_rows(&pairs, row, |r| r.seconds, out);
    super::any_succeeded(&pairs)
}
