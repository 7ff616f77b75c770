//! `facemorph register`: Algorithm 1 over a folder (or manifest) of targets, with a progress bar
//! and a summary table (the runner is `facemorph::register::batch`).

use facemorph::error::Error;
use facemorph::register::batch::{self, parse_shard, Batch};
use facemorph::register::Options;
use facemorph::Result;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// Register the model to every target (Algorithm 1): a folder of meshes with landmark files of
/// the same stem (and optional <stem>.lines.json), or a manifest of `mesh,landmarks[,lines]`.
#[derive(clap::Args)]
pub struct Args {
    /// The prior (or any low-rank model) to fit, statismo .h5.
    #[arg(long)]
    prior: PathBuf,
    /// Landmarks on the model's reference, matched to the targets' by id.
    #[arg(long)]
    reference_landmarks: PathBuf,
    /// Line landmarks on the reference ({"name": [[x, y, z], …]}), matched to targets' by name.
    #[arg(long)]
    reference_lines: Option<PathBuf>,
    /// Folder or manifest of targets.
    #[arg(long)]
    targets: PathBuf,
    #[arg(short, long)]
    output: PathBuf,
    /// Skip targets whose results already exist (after a killed or partial run).
    #[arg(long)]
    resume: bool,
    /// Process only targets i, i+n, i+2n, … (e.g. a SLURM array's task id / count).
    #[arg(long, value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// At most this many model points in the data term (a fixed random subset).
    #[arg(long, default_value_t = 20000)]
    max_points: usize,
    /// L-BFGS iterations per level of the schedule.
    #[arg(long, default_value_t = 20)]
    iterations: usize,
    /// Drop points whose closest target point is within this distance (mm) of a hole or border.
    #[arg(long, default_value_t = 8.0, value_parser = non_negative, allow_negative_numbers = true)]
    hole_distance: f64,
    /// Skip the comparison pictures.
    #[arg(long)]
    no_pictures: bool,
}

/// A finite distance ≥ 0 (NaN or a negative distance would silently change what is rejected).
fn non_negative(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("'{s}' is not a finite distance >= 0 (mm)")),
    }
}

/// The batch's progress as a terminal progress bar.
struct Bar(ProgressBar);

impl batch::Progress for Bar {
    fn start(&self, targets: usize) {
        self.0.set_length(targets as u64);
    }
    fn target(&self, name: &str) {
        self.0.set_message(name.to_string());
    }
    fn level(&self, name: &str, level: usize, levels: usize) {
        self.0
            .set_message(format!("{name}: level {}/{levels}", level + 1));
    }
    fn failed(&self, name: &str, error: &Error) {
        // Not `println`: a hidden bar (stderr not a terminal) would swallow the reason.
        self.0.suspend(|| eprintln!("{name}: failed: {error}"));
    }
    fn finished_one(&self) {
        self.0.inc(1);
    }
    fn finish(&self) {
        self.0.finish_and_clear();
    }
}

pub fn run(a: Args) -> Result<()> {
    let mut options = Options {
        max_points: a.max_points,
        hole_distance: a.hole_distance,
        ..Default::default()
    };
    for l in &mut options.levels {
        l.iterations = a.iterations;
    }
    let b = Batch {
        prior: a.prior,
        reference_landmarks: a.reference_landmarks,
        reference_lines: a.reference_lines,
        targets: a.targets,
        output: a.output,
        resume: a.resume,
        shard: a.shard,
        options,
        pictures: !a.no_pictures,
    };
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} targets, ETA {eta} {msg}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    let rows = batch::run(&b, &Bar(bar))?;
    println!(
        "{:<24} {:>8} {:>10} {:>10} {:>8}",
        "target", "status", "mean (mm)", "p95 (mm)", "time (s)"
    );
    for r in &rows {
        println!(
            "{:<24} {:>8} {:>10.3} {:>10.3} {:>8.1}",
            r.name, r.status, r.mean, r.p95, r.secs
        );
    }
    // Kept results of a resumed run count as what they were.
    let failed = rows.iter().filter(|r| !r.status.starts_with("ok")).count();
    println!(
        "{} registered, {failed} failed; results in {}",
        rows.len() - failed,
        b.output.display()
    );
    if failed > 0 {
        facemorph::bail!(
            "{failed} of {} targets failed (reasons above and in their report.json)",
            rows.len()
        );
    }
    Ok(())
}
