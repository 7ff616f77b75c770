//! The face prior to a fixed rank at a given vertex count (decimated from the reference).

use crate::error::Result;
use crate::gp::prior::{self, Method, Options};
use crate::gpu::Backend;
use crate::mesh::{decimate, TriangleMesh};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// What the prior and registration benchmarks build (also the options of `facemorph bench`).
#[derive(Clone, Debug, clap::Args)]
pub struct Setup {
    #[arg(long, default_value = "data/example/reference.ply")]
    pub reference: PathBuf,
    #[arg(long, default_value = "data/example/reference.json")]
    pub landmarks: PathBuf,
    #[arg(long, default_value = "assets/face-prior.toml")]
    pub config: PathBuf,
    #[arg(long, default_value_t = 1000, value_parser = crate::flags::count(1, crate::gp::prior::MAX_RANK), allow_negative_numbers = true)]
    pub rank: usize,
    /// Vertex counts to run (decimated from the reference; larger than it = full).
    #[arg(long, value_delimiter = ',', default_value = "10000,1000000", value_parser = crate::flags::count(100, 100_000_000))]
    pub sizes: Vec<usize>,
}

impl Setup {
    /// Pivoted Cholesky to the rank on `reference`.
    pub fn options(&self, reference: PathBuf, backend: Backend) -> Options {
        Options {
            reference,
            landmarks: Some(self.landmarks.clone()),
            config: self.config.clone(),
            rank: self.rank,
            variance: None,
            method: Method::PivotedCholesky,
            inducing: None,
            backend,
            expressions: None,
        }
    }
}

pub struct Run {
    pub vertices: usize,
    pub rank: usize,
    pub seconds: f64,
    pub peak_mib: f64,
    pub captured: f64,
    pub backend: String,
}

/// Builds the prior on the reference decimated to `size` vertices.
pub fn measure(s: &Setup, size: usize, backend: Backend) -> Result<Run> {
    let full = TriangleMesh::read(&s.reference)?;
    let mesh = decimate::to_vertex_count(&full, size);
    let tmp = tempfile::Builder::new()
        .prefix("facemorph-bench-")
        .suffix(".ply")
        .tempfile()
        .map_err(|e| crate::Error::msg(format!("temporary file: {e}")))?;
    mesh.write(tmp.path())?;
    let o = s.options(tmp.path().to_path_buf(), backend);
    let t = Instant::now();
    let built = prior::build(&o, |_| {})?;
    Ok(Run {
        vertices: built.gp.n_points(),
        rank: built.report.rank,
        seconds: t.elapsed().as_secs_f64(),
        peak_mib: super::peak_rss_mib(),
        captured: built.report.captured_fraction,
        backend: built.report.backend,
    })
}

impl Run {
    /// The `BENCH` line a child process prints for its parent.
    pub fn line(&self) -> String {
        format!(
            "BENCH {} {} {:.3} {:.1} {:.6} {}",
            self.vertices,
            self.rank,
            self.seconds,
            self.peak_mib,
            self.captured,
            self.backend.replace(' ', "_")
        )
    }

    fn parse(f: &[String]) -> Result<Run> {
        Ok(Run {
            vertices: super::number(f, 0)?,
            rank: super::number(f, 1)?,
            seconds: super::number(f, 2)?,
            peak_mib: super::number(f, 3)?,
            captured: super::number(f, 4)?,
            backend: f.get(5).map_or(String::new(), |b| b.replace('_', " ")),
        })
    }
}

/// Every size of `s` on the GPU and on the CPU twin, each measurement in a child process of `exe`
/// (the `facemorph` binary, which answers `bench prior --one SIZE --backend B` with [`Run::line`]).
pub fn compare(exe: &Path, s: &Setup) -> Vec<super::Pair<Run>> {
    let one = |size: usize, backend: &str| {
        let mut cmd = Command::new(exe);
        cmd.args([
            "bench",
            "prior",
            "--one",
            &size.to_string(),
            "--backend",
            backend,
        ])
        .arg("--rank")
        .arg(s.rank.to_string())
        .arg("--reference")
        .arg(&s.reference)
        .arg("--config")
        .arg(&s.config)
        .arg("--landmarks")
        .arg(&s.landmarks);
        super::child(cmd).and_then(|f| Run::parse(&f))
    };
    s.sizes
        .iter()
        .map(|&size| super::Pair {
            size,
            gpu: one(size, "gpu"),
            cpu: one(size, "cpu"),
        })
        .collect()
}

/// The setup's files read as a child would read them, so a bad one is the command's error (one
/// line naming it) instead of a table of failed runs.
pub fn check(s: &Setup) -> Result<()> {
    let mesh = TriangleMesh::read(&s.reference)?;
    let lms = crate::landmarks::read(&s.landmarks)?;
    crate::landmarks::check_on_mesh(&s.landmarks, &lms, &mesh, 5.0)?;
    let text = std::fs::read_to_string(&s.config).map_err(|e| crate::Error::file(&s.config, e))?;
    let cfg = crate::kernel::config::PriorConfig::parse(&text).map_err(|e| e.in_file(&s.config))?;
    cfg.kernel(Some(&lms[..]))
        .map_err(|e| e.in_file(&s.config))?;
    Ok(())
}

/// The benchmark's table: the face prior at each size on both backends, each in a child process
/// of `exe`; an error when the setup's files are bad or no run succeeded.
pub fn report(exe: &Path, s: &Setup, out: &mut dyn FnMut(String)) -> Result<()> {
    check(s)?;
    out(format!("machine: {}", super::machine()));
    out(format!(
        "face prior ({}), rank {}, pivoted Cholesky",
        s.config.display(),
        s.rank
    ));
    out(format!(
        "{:>9} {:>8} {:>6} {:>10} {:>10} {:>9}  backend",
        "vertices", "rank", "", "time (s)", "peak MiB", "captured"
    ));
    let row = |r: &Run, backend: &str| {
        format!(
            "{:>9} {:>8} {:>6} {:>10.2} {:>10.0} {:>8.4}%  {}",
            r.vertices,
            r.rank,
            backend,
            r.seconds,
            r.peak_mib,
            100.0 * r.captured,
            r.backend
        )
    };
    let pairs = compare(exe, s);
    super::pair_rows(&pairs, row, |r| r.seconds, out);
    super::any_succeeded(&pairs)
}
