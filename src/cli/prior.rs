//! `facemorph prior`: build a low-rank GP prior on a reference mesh and save it as statismo HDF5.

use super::files;
use crate::error::{Error, Result};
use crate::gp::{pivoted_cholesky::Progress, BuildReport, LowRankGp, Stop};
use crate::gpu::Backend;
use crate::kernel::config::PriorConfig;
use crate::kernel::{Kernel, SampleFields};
use crate::landmarks;
use crate::mesh::TriangleMesh;
use crate::statismo::ModelInfo;
use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Greedy pivoted Cholesky (exact up to the rank; the default).
    PivotedCholesky,
    /// Nyström from random inducing vertices (faster for very smooth kernels).
    Nystrom,
}

pub struct Options {
    pub reference: PathBuf,
    pub landmarks: Option<PathBuf>,
    pub config: PathBuf,
    pub rank: usize,
    pub variance: Option<f64>,
    pub method: Method,
    pub inducing: Option<usize>,
    pub backend: Backend,
    pub quiet: bool,
    /// Expression shapes on the reference: adds their sample-covariance kernel (the core expression
    /// prior, paper eq. 19).
    pub expressions: Option<PathBuf>,
}

/// Build the prior (no file written); used by the command and the benchmark.
pub fn build(o: &Options) -> Result<(LowRankGp, BuildReport, String)> {
    let mesh = TriangleMesh::read(&o.reference)?;
    let cfg = PriorConfig::read(&o.config)?;
    let lms = match &o.landmarks {
        Some(p) => {
            let l = landmarks::read(p)?;
            landmarks::check_on_mesh(p, &l, &mesh, 5.0)?;
            Some(l)
        }
        None if cfg.needs_landmarks() => {
            return Err(Error::file(
                &o.config,
                "its regions are placed by landmarks: pass the reference's --landmarks",
            ));
        }
        None => None,
    };
    let kernel = cfg
        .kernel(lms.as_deref())
        .map_err(|e| e.in_file(&o.config))?;
    // The expression part is low rank by construction: it joins the face prior's low-rank
    // approximation exactly (gp::sum) instead of being refactored with it, which would lose the
    // face kernel's diagonal structure (measured: 160 s and 4.9 GB instead of ~40 s at 53k vertices).
    let expressions = match &o.expressions {
        Some(dir) => {
            let fields = super::expressions::read_fields(dir, &mesh)?;
            Some(SampleFields::from_fields(&fields).map_err(|e| e.in_file(dir))?)
        }
        None => None,
    };
    if let Some(v) = o.variance {
        if !(v > 0.0 && v <= 1.0) {
            crate::bail!("--variance must be a fraction in (0, 1], got {v}");
        }
    }
    if o.rank == 0 {
        crate::bail!("--rank must be at least 1");
    }
    let stop = Stop {
        max_rank: o.rank,
        variance: o.variance.unwrap_or(1.0),
    };
    let bar = if o.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(o.rank as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] rank {pos}/{len} {msg}")
            .expect("static template")
            .progress_chars("=> "),
    );
    let progress = |p: &Progress| {
        if p.rank.is_multiple_of(10) {
            bar.set_position(p.rank as u64);
            bar.set_message(format!("captured {:.4}%", 100.0 * p.captured / p.total));
        }
    };
    let (gp, report) = match o.method {
        Method::PivotedCholesky => {
            LowRankGp::pivoted_cholesky(&kernel, &mesh, stop, o.backend, progress)?
        }
        Method::Nystrom => {
            let mut rng = rand::rngs::StdRng::seed_from_u64(0);
            let m = o.inducing.unwrap_or(o.rank.div_ceil(3).max(1) * 2);
            LowRankGp::nystrom(&kernel, &mesh, m, o.rank, o.backend, &mut rng)?
        }
    };
    bar.finish_and_clear();
    let Some(ssm) = expressions else {
        return Ok((gp, report, kernel.describe()));
    };
    let n3 = 3 * mesh.positions.len();
    let cols: Vec<Vec<f64>> = (0..ssm.n_fields)
        .map(|i| {
            ssm.data[i * n3..(i + 1) * n3]
                .iter()
                .map(|&v| v as f64)
                .collect()
        })
        .collect();
    let extra: f64 = cols.iter().flatten().map(|v| v * v).sum();
    let joint = gp.plus_low_rank(&cols, o.rank)?;
    let total = report.total_variance + extra;
    let report = BuildReport {
        rank: joint.rank(),
        total_variance: total,
        captured_fraction: joint.variance.iter().sum::<f64>() / total,
        backend: report.backend,
    };
    let described = (kernel + Kernel::SampleCovariance(std::sync::Arc::new(ssm))).describe();
    Ok((joint, report, described))
}

pub fn run(o: &Options, out: &Path) -> Result<()> {
    let t = Instant::now();
    let (gp, report, kernel) = build(o)?;
    let secs = t.elapsed().as_secs_f64();
    let config_text = std::fs::read_to_string(&o.config).unwrap_or_default();
    let info = ModelInfo {
        build_time: files::now(),
        builder_name: format!(
            "facemorph {} prior ({:?})",
            env!("CARGO_PKG_VERSION"),
            o.method
        ),
        parameters: vec![
            ("kernel".into(), kernel),
            ("config".into(), config_text),
            ("reference".into(), o.reference.display().to_string()),
            (
                "captured_variance".into(),
                format!("{}", report.captured_fraction),
            ),
            (
                "total_variance".into(),
                format!("{}", report.total_variance),
            ),
        ],
    };
    let n_points = gp.n_points();
    files::write_gp(out, gp, info)?;
    println!(
        "prior: {} vertices, rank {}, captured variance {:.4}% of {:.4e} mm², {:.1} s on the {}; wrote {}",
        n_points,
        report.rank,
        100.0 * report.captured_fraction,
        report.total_variance,
        secs,
        report.backend,
        out.display()
    );
    Ok(())
}
