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
    #[arg(short, long)]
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
    for s in &report.skipped {
        eprintln!("warning: {s}: its registration failed; left out");
    }
    println!(
        "build-model: {} registrations ({} neutral, {} expression pairs), aligned by {:?} in {} rounds",
        report.registrations,
        report.neutral,
        report.expressions,
        report.alignment.alignment,
        report.alignment.rounds
    );
    let s = &report.shape;
    println!(
        "  shape: rank {} of {}, {:.2}% of the variance, noise variance {:.3e} mm²",
        s.kept,
        s.eigenvalues.len(),
        100.0 * s.captured,
        s.noise_variance
    );
    if let Some(e) = &report.expression {
        println!(
            "  expression: rank {} of {}, {:.2}% of the variance",
            e.kept,
            e.eigenvalues.len(),
            100.0 * e.captured
        );
    }
    if let Some(c) = &report.color {
        for s in &report.color_scans {
            if let Some(note) = s.note(a.build.color_distance) {
                eprintln!("warning: {note}");
            }
        }
        println!(
            "  colour from scans: {} of {} neutral faces' scans, {:.1}% of their vertices' colours \
             missing, {} vertices seen by no scan",
            c.samples,
            report.color_scans.len(),
            100.0 * c.missing,
            c.unobserved
        );
    }
    match &model.color {
        Some(c) => println!(
            "  colour: rank {} ({}{})",
            c.rank(),
            model.color_source().map_or("?".into(), |s| s.to_string()),
            report
                .color_fallback
                .as_ref()
                .map_or(String::new(), |why| format!(": {why}"))
        ),
        None => println!("  colour: none"),
    }
    println!(
        "build-model: wrote {} in {:.1} s",
        a.output.display(),
        report.seconds
    );
    Ok(())
}
