//! `facemorph view FILE`: opens FILE in the viewer (the work is `facemorph::view`).

use facemorph::error::Result;
use std::path::PathBuf;

/// Open a prior or model (.h5), a mesh (.ply/.obj), a registration or a fit folder in the
/// viewer (needs `cargo build --release -p facemorph-viewer`).
#[derive(clap::Args)]
pub struct Args {
    file: PathBuf,
    /// Options passed on to facemorph-viewer (e.g. --size 1600x1000).
    #[arg(last = true)]
    viewer_args: Vec<String>,
}

pub fn run(a: Args) -> Result<()> {
    facemorph::view::open(&a.file, &a.viewer_args)
}
