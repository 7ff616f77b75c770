//! `facemorph sample`: random faces from a model, as PLY meshes and a PNG contact sheet.

use facemorph::error::Result;
use facemorph::gp::file::read_gp;
use facemorph::gp::sample::write_samples;
use facemorph::model;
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
    facemorph::output::guard::apart(&[("-o", &a.output)], &[("MODEL", &a.model)])?;
    facemorph::output::check_folder(&a.output)?;
    let png = if model::file::is_momo_file(&a.model)? {
        let momo = model::file::read_momo(&a.model)?;
        model::sample::write_samples(&momo, a.n, a.seed, &a.output, a.force)?
    } else {
        let (gp, _) = read_gp(&a.model)?;
        write_samples(&gp, a.n, a.seed, &a.output, a.force)?
    };
    println!(
        "sample: wrote {} meshes and {} (mean + samples, seed {})",
        a.n,
        png.display(),
        a.seed
    );
    Ok(())
}
