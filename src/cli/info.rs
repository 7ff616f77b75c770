//! `facemorph info`: what is in a file (`facemorph::describe`).

use facemorph::Result;
use std::path::PathBuf;

/// Describe a model (.h5), mesh (.ply/.obj) or landmark file.
#[derive(clap::Args)]
pub struct Args {
    file: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    for l in facemorph::describe::file(&a.file)? {
        println!("{l}");
    }
    Ok(())
}
