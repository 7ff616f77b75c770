//! `facemorph ict-targets`: synthetic registration targets with known truth from the ICT FaceKit
//! model (see `facemorph::datasets::ict`).

use facemorph::datasets::ict::{self, GenOptions, FACE_VERTICES};
use facemorph::Result;
use std::path::PathBuf;
use std::time::Instant;

/// Synthetic targets with known truth from the ICT FaceKit model: meshes (mm), 68 iBUG landmarks
/// and <name>.truth.json (identity coefficients, expression weights, holes).
#[derive(clap::Args)]
pub struct Args {
    /// The extracted ICT FaceKit folder (ict_facekit/ from ict-facekit.tar.xz).
    #[arg(long)]
    facekit: PathBuf,
    #[command(flatten)]
    options: GenOptions,
    /// Crop to FaceKit vertices 0..N (9409: the full face area; 6706: the narrow one).
    #[arg(long, default_value_t = FACE_VERTICES, value_parser = facemorph::flags::count(100, 1_000_000))]
    face_vertices: usize,
    #[arg(short, long, value_parser = facemorph::flags::output_folder)]
    output: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let t0 = Instant::now();
    let (kit, targets) = ict::write_targets(&a.facekit, a.face_vertices, &a.options, &a.output)?;
    println!(
        "ict-targets: read {} identity modes and {} expressions ({} face vertices, {} triangles)",
        kit.identity.len(),
        kit.expressions.len(),
        kit.neutral.positions.len(),
        kit.neutral.triangles.len(),
    );
    for t in &targets {
        println!("{}", t.describe());
    }
    println!(
        "ict-targets: wrote {} targets (seed {}) to {} in {:.2} s",
        targets.len(),
        a.options.seed,
        a.output.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
