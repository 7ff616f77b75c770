//! The colour part of a morphable model: from scans' colours with missing data (paper eqs. 22–24,
//! [`builder`]), read off the scans along the registrations' normals ([`scans`]), or, without
//! textured scans, a prior of a skin tone and a smooth GP ([`prior`]).
//! Colours are per reference vertex, RGB in [0, 1], interleaved like shape coordinates.
//!
//! Memory stays O(n·N + r·N) for n samples, N vertices and rank r: the observations, the factor
//! and the basis; kernels are evaluated a column at a time.

pub mod builder;
pub mod observations;
pub mod prior;
pub mod scans;

pub use builder::{build, Options, Report};
pub use observations::Observations;
pub use prior::{attach_prior, prior, PriorOptions, SKIN_TONE};
pub use scans::{registration_colors, ColorKind, ColoredScan, ScanColors};

use crate::error::Result;
use crate::model::{ColorSource, Momo};

/// Build the colour part from `obs` on `momo`'s reference and record it as the colours of scans.
pub fn attach_scans(momo: &mut Momo, obs: &Observations, opts: &Options) -> Result<Report> {
    let (part, report) = build(obs, &momo.reference.positions, opts)?;
    momo.color = Some(part);
    momo.set_color_source(ColorSource::Scans(report.samples));
    Ok(report)
}
