//! `facemorph prior`: build a low-rank GP prior on a reference mesh and save it as statismo HDF5.

use facemorph::gp::file::write_gp;
use facemorph::gp::prior::{self, Method, Options};
use facemorph::gpu::Backend;
use facemorph::Result;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;

/// Build a low-rank GP prior of deformations on a reference mesh and save it (statismo HDF5).
#[derive(clap::Args)]
pub struct Args {
    /// Reference mesh (.ply or .obj), in millimetres.
    #[arg(long)]
    reference: PathBuf,
    /// Reference landmarks (.json, .ljson, .pts, .tlms, .csv); needed when the config has regions.
    #[arg(long)]
    landmarks: Option<PathBuf>,
    /// Prior configuration (TOML), e.g. assets/face-prior.toml or assets/gaussian-prior.toml.
    #[arg(long)]
    config: PathBuf,
    /// Number of basis functions to keep (the paper uses 1000 for a face).
    #[arg(long, default_value_t = 1000)]
    rank: usize,
    /// Stop earlier, once this fraction of the total variance is captured (e.g. 0.99).
    #[arg(long, allow_negative_numbers = true)]
    variance: Option<f64>,
    /// Low-rank method.
    #[arg(long, value_enum, default_value = "pivoted-cholesky")]
    method: Method,
    /// Inducing vertices for --method nystrom (default: 2/3 of the rank).
    #[arg(long)]
    inducing: Option<usize>,
    /// Where kernel entries are evaluated.
    #[arg(long, value_enum, default_value = "auto")]
    backend: Backend,
    /// Folder of expression shapes in the reference topology (from `expression-fields`): adds
    /// their sample covariance to the prior, the core expression prior.
    #[arg(long)]
    expressions: Option<PathBuf>,
    #[arg(short, long)]
    output: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let o = Options {
        reference: a.reference,
        landmarks: a.landmarks,
        config: a.config,
        rank: a.rank,
        variance: a.variance,
        method: a.method,
        inducing: a.inducing,
        backend: a.backend,
        expressions: a.expressions,
    };
    let t = Instant::now();
    let bar = ProgressBar::new(o.rank as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] rank {pos}/{len} {msg}")
            .expect("static template")
            .progress_chars("=> "),
    );
    let built = prior::build(&o, |p| {
        if p.rank.is_multiple_of(10) {
            bar.set_position(p.rank as u64);
            bar.set_message(format!("captured {:.4}%", 100.0 * p.captured / p.total));
        }
    });
    bar.finish_and_clear();
    let built = built?;
    let secs = t.elapsed().as_secs_f64();
    let info = built.model_info(&o);
    let report = built.report;
    let n_points = built.gp.n_points();
    write_gp(&a.output, built.gp, info)?;
    println!(
        "prior: {} vertices, rank {}, captured variance {:.4}% of {:.4e} mm², {:.1} s on the {}; wrote {}",
        n_points,
        report.rank,
        100.0 * report.captured_fraction,
        report.total_variance,
        secs,
        report.backend,
        a.output.display()
    );
    Ok(())
}
