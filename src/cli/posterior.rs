//! `facemorph posterior`: condition a model on landmark observations (paper eq. 20).

use facemorph::gp::posterior::condition_files;
use facemorph::Result;
use std::path::PathBuf;

/// Condition a model on landmarks: reference landmarks move to the target landmarks of the same id.
#[derive(clap::Args)]
pub struct Args {
    model: PathBuf,
    /// Landmarks on the model's reference.
    #[arg(long)]
    landmarks: PathBuf,
    /// Where those landmarks are observed (same ids).
    #[arg(long)]
    targets: PathBuf,
    /// Landmark noise variance in mm² where the target file gives none (above 0, at most 10000).
    #[arg(long, default_value_t = 1.0, value_parser = facemorph::flags::positive(1e4), allow_negative_numbers = true)]
    noise: f64,
    #[arg(short, long, value_parser = facemorph::output::guard::h5_output)]
    output: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let o = condition_files(&a.model, &a.landmarks, &a.targets, a.noise, &a.output)?;
    for w in &o.warnings {
        eprintln!("warning: {w}");
    }
    println!(
        "posterior: {} landmarks, rank {} -> {}, mean landmark residual {:.3} mm; wrote {}",
        o.landmarks,
        o.rank_before,
        o.rank_after,
        o.mean_residual,
        a.output.display()
    );
    Ok(())
}
