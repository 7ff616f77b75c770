//! Random faces from a morphable model: shape, expression and colour coefficients drawn from
//! their priors, written as coloured PLY meshes and a coloured contact sheet.

use super::Momo;
use crate::error::Result;
use crate::gp::sample::write_sample_meshes;
use rand::Rng;
use rand_distr::StandardNormal;
use std::path::{Path, PathBuf};

/// Samples of the model in the file `model` (a morphable model or a GP) into the output folder
/// `dir` ([`crate::output::check_output_folder`]); returns the contact sheet's path.
pub fn write_file_samples(
    model: &Path,
    n: usize,
    seed: u64,
    dir: &Path,
    force: bool,
) -> Result<PathBuf> {
    crate::output::check_output_folder(dir, &[("MODEL", model)])?;
    if super::file::is_momo_file(model)? {
        write_samples(&super::file::read_momo(model)?, n, seed, dir, force)
    } else {
        let (gp, _) = crate::gp::file::read_gp(model)?;
        crate::gp::sample::write_samples(&gp, n, seed, dir, force)
    }
}

/// Writes `DIR/sample-NNN.ply` for `n` seeded draws (vertex colours where the model has a
/// colour part) and `DIR/contact-sheet.png` with the mean face first; returns the sheet's path.
/// Coefficients are drawn shape first, then expression, then colour, each α ~ N(0, I).
pub fn write_samples(momo: &Momo, n: usize, seed: u64, dir: &Path, force: bool) -> Result<PathBuf> {
    let mean = momo.instance(&[], &[], &[]);
    let rank = |p: Option<&super::Part>| p.map_or(0, |p| p.rank());
    let ranks = [
        momo.shape.rank(),
        rank(momo.expression.as_ref()),
        rank(momo.color.as_ref()),
    ];
    write_sample_meshes(mean, n, seed, dir, force, |rng| {
        let [s, e, c] = ranks.map(|r| {
            (0..r)
                .map(|_| rng.sample(StandardNormal))
                .collect::<Vec<f64>>()
        });
        momo.instance(&s, &e, &c)
    })
}
