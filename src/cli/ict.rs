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
    #[arg(short, default_value_t = 20)]
    n: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// How many targets get a hole (10–15 mm radius) and vertex noise.
    #[arg(long, default_value_t = 4)]
    holes: usize,
    /// σ (mm) of the Gaussian vertex noise on the holed targets.
    #[arg(long, default_value_t = 0.1)]
    noise: f64,
    /// Crop to FaceKit vertices 0..N (9409: the full face area; 6706: the narrow one).
    #[arg(long, default_value_t = FACE_VERTICES)]
    face_vertices: usize,
    #[arg(short, long)]
    output: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let t0 = Instant::now();
    let kit = ict::load(&a.facekit, a.face_vertices)?;
    println!(
        "ict-targets: read {} identity modes and {} expressions ({} face vertices, {} triangles) in {:.2} s",
        kit.identity.len(),
        kit.expressions.len(),
        kit.neutral.positions.len(),
        kit.neutral.triangles.len(),
        t0.elapsed().as_secs_f64()
    );
    let o = GenOptions {
        n: a.n,
        seed: a.seed,
        holes: a.holes,
        noise: a.noise,
    };
    let targets = ict::generate(&kit, &o)?;
    ict::write(&targets, &a.output)?;
    for t in &targets {
        println!("{}", t.describe());
    }
    println!(
        "ict-targets: wrote {} targets (seed {}) to {} in {:.2} s",
        targets.len(),
        a.seed,
        a.output.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
