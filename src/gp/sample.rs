//! Random faces from a GP written for people: PLY meshes and a PNG contact sheet, mean first.

use super::LowRankGp;
use crate::error::{Error, Result};
use crate::mesh::TriangleMesh;
use crate::output::write_in;
use crate::render::preview::{contact_sheet_colored, View};
use rand::rngs::StdRng;
use rand::SeedableRng;
use std::path::{Path, PathBuf};

/// Above this many samples a caller must confirm (`force`): each is a whole mesh on disk.
pub const CONFIRM_ABOVE: usize = 1000;
/// The most samples one call writes, even with `force`.
pub const MAX_SAMPLES: usize = 100_000;
/// Samples drawn on the contact sheet after the mean (the rest are only written).
pub const SHEET_SAMPLES: usize = 15;

/// Writes `DIR/sample-NNN.ply` for `n` draws (seeded) and `DIR/contact-sheet.png` (the mean and
/// the first [`SHEET_SAMPLES`]); returns the sheet's path.
pub fn write_samples(
    gp: &LowRankGp,
    n: usize,
    seed: u64,
    dir: &Path,
    force: bool,
) -> Result<PathBuf> {
    write_sample_meshes(gp.warp(&gp.mean), n, seed, dir, force, |rng| {
        gp.warp(&gp.sample(rng))
    })
}

/// [`write_samples`] for any model: `mean` first on the sheet, then `n` meshes from `draw`
/// (seeded with `seed`). Meshes with vertex colours are written and drawn in colour. Each mesh
/// is written as it is drawn and only the sheet's few are kept, so memory stays flat in `n`.
pub fn write_sample_meshes(
    mean: TriangleMesh,
    n: usize,
    seed: u64,
    dir: &Path,
    force: bool,
    mut draw: impl FnMut(&mut StdRng) -> TriangleMesh,
) -> Result<PathBuf> {
    if n > MAX_SAMPLES {
        return Err(Error::usage(format!(
            "-n {n}: at most {MAX_SAMPLES} samples are written, even with --force"
        )));
    }
    if n > CONFIRM_ABOVE && !force {
        let bytes = mean.to_ply_bytes().len() as f64 * n as f64;
        crate::bail!(
            "-n {n} writes about {:.1} GB of meshes; pass --force to go ahead",
            bytes / 1e9
        );
    }
    crate::output::claim_folder(dir, "samples")?;
    let mut rng = StdRng::seed_from_u64(seed);
    let mut meshes = vec![mean];
    let mut labels = vec!["mean".to_string()];
    for i in 0..n {
        let mesh = draw(&mut rng);
        write_in(dir, &format!("sample-{i:03}.ply"), |tmp| mesh.write(tmp))?;
        if i < SHEET_SAMPLES {
            meshes.push(mesh);
            labels.push(format!("sample {i}"));
        }
    }
    let refs: Vec<_> = meshes
        .iter()
        .map(|m| (&m.positions[..], &m.triangles[..]))
        .collect();
    let rgb: Vec<Option<Vec<[f32; 3]>>> = meshes
        .iter()
        .map(|m| {
            m.colors
                .as_ref()
                .map(|c| c.iter().map(|&[r, g, b, _]| [r, g, b]).collect())
        })
        .collect();
    let colors: Vec<Option<&[[f32; 3]]>> = rgb.iter().map(|c| c.as_deref()).collect();
    let cols = (refs.len() as f64).sqrt().ceil() as u32;
    let sheet = contact_sheet_colored(&refs, &colors, &labels, cols, 320, &View::default());
    let png = dir.join("contact-sheet.png");
    write_in(dir, "contact-sheet.png", |tmp| {
        sheet
            .save_with_format(tmp, image::ImageFormat::Png)
            .map_err(|e| Error::file(&png, e))
    })?;
    Ok(png)
}
