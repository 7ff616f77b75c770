//! `facemorph prepare-reference`: the example reference face, in millimetres with its mirror plane
//! at x = 0, from the menpo3d template (see `facemorph::datasets::reference`).

use facemorph::datasets::reference::{prepare, write};
use facemorph::Result;
use std::path::PathBuf;

/// Normalise the example reference face: millimetres, mirror plane at x = 0, y up, z out.
#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    template: PathBuf,
    #[arg(long)]
    landmarks: PathBuf,
    /// 68 landmarks of a real face in mm (james.ljson) that set the size.
    #[arg(long)]
    size_from: PathBuf,
    #[arg(short, long, value_parser = facemorph::flags::output_folder)]
    output: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    facemorph::output::check_output_folder(
        &a.output,
        &[
            ("--template", &a.template),
            ("--landmarks", &a.landmarks),
            ("--size-from", &a.size_from),
        ],
    )?;
    let p = prepare(&a.template, &a.landmarks, &a.size_from)?;
    let (mp, lp) = write(&p, &a.output)?;
    let (lo, hi) = p.mesh.bounding_box();
    println!(
        "reference: {} vertices, size {:.0} × {:.0} × {:.0} mm, landmark asymmetry {:.2} mm; wrote {} and {}",
        p.mesh.positions.len(),
        hi[0] - lo[0],
        hi[1] - lo[1],
        hi[2] - lo[2],
        p.asymmetry,
        mp.display(),
        lp.display()
    );
    Ok(())
}
