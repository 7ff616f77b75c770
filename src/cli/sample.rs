//! `facemorph sample`: random faces from a model, as PLY meshes and a PNG contact sheet.

use super::files::{read_gp, write_atomic};
use crate::error::{Error, Result};
use crate::render::preview::{contact_sheet, View};
use rand::SeedableRng;
use std::path::Path;

pub fn run(model: &Path, n: usize, seed: u64, out: &Path) -> Result<()> {
    let (gp, _) = read_gp(model)?;
    std::fs::create_dir_all(out).map_err(|e| Error::file(out, e))?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut meshes = vec![gp.warp(&gp.mean)];
    let mut labels = vec!["mean".to_string()];
    for i in 0..n {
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
        "sample: wrote {n} meshes and {} (mean + samples, seed {seed})",
        png.display()
    );
    Ok(())
}
