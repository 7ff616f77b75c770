//! `facemorph expression-fields`: expression shapes on the reference from a blendshape rig in
//! another topology (see `facemorph::register::expressions`).

use facemorph::register::expressions::{from_files, Files};
use facemorph::Result;

pub fn run(a: Files) -> Result<()> {
    let f = from_files(&a)?;
    println!(
        "expression-fields: registered the reference to {} (mean distance {:.3}, p95 {:.3})",
        a.neutral.display(),
        f.registration.mean_distance,
        f.registration.p95_distance
    );
    for s in &f.skipped {
        eprintln!("expression-fields: skipping {s}");
    }
    println!(
        "expression-fields: wrote {} expression shapes on the reference to {}",
        f.written.len(),
        a.output.display()
    );
    Ok(())
}
