//! `facemorph sample`: random faces from a model, as PLY meshes and a PNG contact sheet.

use facemorph::error::{Error, Result};
use facemorph::gp::file::read_gp;
use facemorph::output::write_atomic;
use facemorph::render::preview::{contact_sheet, View};
use rand::SeedableRng;
use std::path::PathBuf;

/// Draw random faces from a model: PLY meshes and a PNG contact sheet (mean first).
#[derive(clap::Args)]
pub struct Args {
    model: PathBuf,
    #[arg(short, default_value_t = 8)]
    n: usize,
    /// Write more than 1000 samples.
    #[arg(long)]
    force: bool,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder.
    #[arg(short, long)]
    output: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let (gp, _) = read_gp(&a.model)?;
    if a.n > 1000 && !a.force {
        let bytes = gp.reference.to_ply_bytes().len() as f64 * a.n as f64;
        facemorph::bail!(
            "-n {} writes about {:.1} GB of meshes; pass --force to go ahead",
            a.n,
            bytes / 1e9
        );
    }
    let out = &a.output;
    std::fs::create_dir_all(out).map_err(|e| Error::file(out, e))?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(a.seed);
    let mut meshes = vec![gp.warp(&gp.mean)];
    let mut labels = vec!["mean".to_string()];
    for i in 0..a.n {
        let mesh = gp.warp(&gp.sample(&mut rng));
        let path = out.join(format!("sample-{i:03}.ply"));
        write_atomic(&path, |tmp| mesh.write(tmp))?;
        meshes.push(mesh);
        labels.push(format!("sample {i}"));
    }
    let refs: Vec<_> = meshes
        .iter()
        .map(|m| (&m.positions[..], &m.triangles[..]))
        .collect();
    let cols = (refs.len() as f64).sqrt().ceil() as u32;
    let sheet = contact_sheet(&refs, &labels, cols, 320, &View::default());
    let png = out.join("contact-sheet.png");
    write_atomic(&png, |tmp| {
        sheet
            .save_with_format(tmp, image::ImageFormat::Png)
            .map_err(|e| Error::file(&png, e))
    })?;
    println!(
        "sample: wrote {} meshes and {} (mean + samples, seed {})",
        a.n,
        png.display(),
        a.seed
    );
    Ok(())
}
