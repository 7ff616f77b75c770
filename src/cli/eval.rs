//! `facemorph eval`: tables of how good a folder of registrations is (see `facemorph::eval`).

use facemorph::eval::correspondence::correspondence;
use facemorph::eval::landmarks::{landmarks, LandmarkArgs};
use facemorph::eval::Skipped;
use facemorph::Result;
use std::path::PathBuf;

/// Evaluate a folder of registrations (the output of `register`).
#[derive(clap::Subcommand)]
pub enum Args {
    /// Landmark distances per face region (the paper's Table I): reference landmarks carried to
    /// each registration vs. the target's landmarks of the same id. Writes OUT/eval-landmarks.json.
    Landmarks(LandmarkArgs),
    /// Per-vertex error against known correspondence: TRUTH/<name>.ply in the reference topology.
    /// Writes OUT/eval-correspondence.json.
    Correspondence {
        #[arg(long)]
        registrations: PathBuf,
        #[arg(long)]
        truth: PathBuf,
    },
    /// Compactness, generalization (leave-one-out) and specificity of the shape model that
    /// `build-model` builds from these registrations, over the number of components. Writes
    /// OUT/metrics.{csv,json,png}.
    Model {
        #[command(flatten)]
        build: facemorph::model::build::Options,
        #[command(flatten)]
        metrics: facemorph::model::metrics::Options,
        /// Output folder.
        #[arg(short, long, value_parser = facemorph::flags::output_folder)]
        output: PathBuf,
    },
}

fn print(lines: Vec<String>) {
    for l in lines {
        println!("{l}");
    }
}

fn notes(skipped: &[Skipped]) {
    for s in skipped {
        eprintln!("note: skipping {}: {}", s.name, s.reason);
    }
}

pub fn run(a: Args) -> Result<()> {
    match a {
        Args::Landmarks(a) => {
            let out = a.registrations.join("eval-landmarks.json");
            let eval = landmarks(&a)?;
            notes(&eval.skipped);
            print(eval.lines());
            println!(
                "eval landmarks: {} targets, {} skipped; wrote {}",
                eval.targets.len(),
                eval.skipped.len(),
                out.display()
            );
        }
        Args::Correspondence {
            registrations,
            truth,
        } => {
            let eval = correspondence(&registrations, &truth)?;
            notes(&eval.skipped);
            print(eval.lines());
            println!(
                "eval correspondence: {} targets, {} skipped; wrote {}",
                eval.targets.len(),
                eval.skipped.len(),
                registrations.join("eval-correspondence.json").display()
            );
        }
        Args::Model {
            build,
            metrics,
            output,
        } => {
            let c = facemorph::model::metrics::write_folder(
                &build,
                &metrics,
                &output,
                &facemorph::model::build::Quiet,
            )?;
            print(c.lines());
            println!(
                "eval model: {} shapes, distances on {} vertices (mm); wrote {}/metrics.{{csv,json,png}}",
                c.shapes,
                c.vertices_measured,
                output.display()
            );
        }
    }
    Ok(())
}
