//! `facemorph prior`: build a low-rank GP prior on a reference mesh and save it as statismo HDF5.

use facemorph::gp::file::write_gp;
use facemorph::gp::prior::{self, Options};
use facemorph::Result;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;

/// Build a low-rank GP prior of deformations on a reference mesh and save it (statismo HDF5).
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    prior: Options,
    #[arg(short, long, value_parser = facemorph::output::guard::h5_output)]
    output: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let o = a.prior;
    o.check_output("-o", &a.output)?;
    let t = Instant::now();
    let bar = ProgressBar::new(o.rank as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] rank {pos}/{len} {msg}")
            .expect("static template")
            .progress_chars("=> "),
    );
    let built = prior::build(&o, |p| {
        if p.rank.is_multiple_of(10) {
            bar.set_position(p.rank as u64);
            bar.set_message(format!("captured {:.4}%", 100.0 * p.captured / p.total));
        }
    });
    bar.finish_and_clear();
    let built = built?;
    for w in &built.warnings {
        eprintln!("warning: {w}");
    }
    let secs = t.elapsed().as_secs_f64();
    let info = built.model_info(&o);
    let report = built.report;
    let n_points = built.gp.n_points();
    write_gp(&a.output, built.gp, info)?;
    println!(
        "prior: {} vertices, rank {}, captured variance {:.4}% of {:.4e} mm², {:.1} s on the {}; wrote {}",
        n_points,
        report.rank,
        100.0 * report.captured_fraction,
        report.total_variance,
        secs,
        report.backend,
        a.output.display()
    );
    Ok(())
}
