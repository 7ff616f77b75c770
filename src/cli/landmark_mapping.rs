//! `facemorph landmark-mapping`: where MediaPipe's 468 face-mesh points lie on a model (the work
//! is `facemorph::fit::dense_mapping`).

use facemorph::fit::dense_mapping::{write_file, Options};
use facemorph::Result;
use std::path::PathBuf;

/// Measure which model vertex each of the landmarker's 468 points is, and the model's iBUG-68
/// landmarks as weighted sums of them, from renderings of the model's faces.
#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    model: PathBuf,
    /// The folder with MediaPipe's networks (default: `$FACEMORPH_NETS`, else the checkout's
    /// data/mediapipe, which scripts/fetch-landmarker fills).
    #[arg(long)]
    nets: Option<PathBuf>,
    /// Renderings of random faces (1–100000).
    #[arg(long, default_value_t = 200, value_parser = facemorph::flags::count(1, 100_000))]
    renderings: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(short, value_parser = facemorph::output::guard::json_output)]
    o: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let nets = a
        .nets
        .unwrap_or_else(facemorph::landmarker::pipeline::default_dir);
    let o = Options {
        renderings: a.renderings,
        seed: a.seed,
        ..Default::default()
    };
    let r = write_file(&a.model, &nets, &a.o, &o)?;
    println!(
        "landmark-mapping: the landmarker found the face in {} of {} renderings; median spread of \
         a point's landings {:.2} mm → {}",
        r.detected,
        a.renderings,
        r.median_spread_mm,
        a.o.display()
    );
    Ok(())
}
