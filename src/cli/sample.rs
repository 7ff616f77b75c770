//! `facemorph sample`: random faces from a model, as PLY meshes and a PNG contact sheet.

use facemorph::error::Result;
use facemorph::model::sample::write_file_samples;
use std::path::PathBuf;

/// Draw random faces from a model: PLY meshes and a PNG contact sheet (mean first). A BFM-2017
/// morphable model gives faces with expression and colour where it has those parts.
#[derive(clap::Args)]
pub struct Args {
    model: PathBuf,
    /// Samples to draw (at most 100000; more than 1000 need --force).
    #[arg(short, default_value_t = 8, allow_negative_numbers = true)]
    n: usize,
    /// Write more than 1000 samples.
    #[arg(long)]
    force: bool,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder.
    #[arg(short, long, value_parser = facemorph::flags::output_folder)]
    output: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let png = write_file_samples(&a.model, a.n, a.seed, &a.output, a.force)?;
    println!(
        "sample: wrote {} meshes and {} (mean + samples, seed {})",
        a.n,
        png.display(),
        a.seed
    );
    Ok(())
}
