//! `facemorph fit`: analysis by synthesis of photos (the work is `facemorph::fit`).

use facemorph::fit::batch::{self, Batch};
use facemorph::fit::chain::{Observer, Stage};
use facemorph::Result;
use indicatif::{ProgressBar, ProgressStyle};
use std::time::Instant;

/// Fit a morphable model to a photo (or a folder of photos) with its 2-D landmarks, given or
/// detected: pose, shape, expression, colour and light by Metropolis–Hastings on the rendered
/// likelihood.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    batch: Batch,
}

struct Bar {
    bar: ProgressBar,
    start: std::cell::Cell<Option<(Stage, Instant)>>,
}

impl Observer for Bar {
    fn step(&self, stage: Stage, step: usize, total: usize, acceptance: f64, log_posterior: f64) {
        let t0 = match self.start.get() {
            Some((s, t)) if s == stage => t,
            _ => {
                let t = Instant::now();
                self.start.set(Some((stage, t)));
                self.bar.set_length(total as u64);
                t
            }
        };
        self.bar.set_position(step as u64);
        let rate = step as f64 / t0.elapsed().as_secs_f64().max(1e-9);
        self.bar.set_message(format!(
            "{} chain, {rate:.0} steps/s, acceptance {:.1}%, ln p {log_posterior:.1}",
            match stage {
                Stage::Landmarks => "landmark",
                Stage::Image => "image",
            },
            100.0 * acceptance
        ));
    }
}

/// One progress bar per photo; a line per finished photo.
struct Report;

impl batch::Progress for Report {
    fn observer(&self, job: &batch::Job) -> Box<dyn Observer + '_> {
        let bar = ProgressBar::new(0);
        bar.set_style(
            ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg}")
                .expect("static template")
                .progress_chars("=> "),
        );
        bar.set_prefix(job.name.clone());
        Box::new(Bar {
            bar,
            start: Default::default(),
        })
    }

    fn finished(&self, job: &batch::Job, outcome: &batch::Outcome) {
        match outcome {
            batch::Outcome::Kept => println!("{}: kept (complete)", job.name),
            batch::Outcome::Fitted { fit, seconds } => {
                let d = &fit.details;
                let from = d
                    .landmarks_from
                    .as_ref()
                    .and_then(|s| s.summary(fit.landmarks.len()))
                    .map_or(String::new(), |s| s + ", ");
                println!(
                    "{}: {from}landmark error {:.2} px (after the landmark chain {:.2} px), ln p = {:.1}, {} image evaluations on {}, {seconds:.1} s → {}",
                    job.name,
                    d.landmark_error_px,
                    d.landmark_error_after_landmark_chain_px,
                    d.log_prior + d.log_landmarks + d.log_image,
                    fit.image_evaluations,
                    fit.backend,
                    job.output.display()
                );
            }
            batch::Outcome::Failed(e) => eprintln!("{}: failed: {e}", job.name),
        }
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}

pub fn run(a: Args) -> Result<()> {
    let n = batch::run(&a.batch, &Report)?;
    if n > 1 {
        println!(
            "{n} photos fitted or kept; results in {}",
            a.batch.output.display()
        );
    }
    Ok(())
}
