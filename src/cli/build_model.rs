//! `facemorph build-model`: a morphable model from registrations (`facemorph::model::build`).

use facemorph::model::build::{self, build, Options};
use facemorph::Result;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// Build a shape (and, from ID_neutral / ID_EXPR pairs, expression) model from registrations.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    build: Options,
    /// The model file to write (.h5, the BFM-2017 layout).
    #[arg(short, long, value_parser = facemorph::output::guard::h5_output)]
    output: PathBuf,
}

struct Bar(ProgressBar);

impl build::Progress for Bar {
    fn loading(&self, total: usize) {
        self.0.set_length(total as u64);
        self.0.set_message("reading registrations");
    }
    fn loaded_one(&self) {
        self.0.inc(1);
    }
    fn step(&self, what: &str) {
        self.0.set_message(what.to_string());
    }
    fn scans(&self, total: usize) {
        self.0.set_position(0);
        self.0.set_length(total as u64);
        self.0.set_message("reading the scans' colours");
    }
}

pub fn run(a: Args) -> Result<()> {
    a.build.check_output("-o", &a.output)?;
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}")
            .expect("static template")
            .progress_chars("=> "),
    );
    let (model, report) = build(&a.build, &Bar(bar.clone()))?;
    bar.set_message("writing");
    facemorph::model::file::write_momo(&a.output, &model)?;
    bar.finish_and_clear();
    for w in report.warnings(a.build.color_distance) {
        eprintln!("warning: {w}");
    }
    for l in report.lines(&model, &a.output) {
        println!("{l}");
    }
    Ok(())
}
