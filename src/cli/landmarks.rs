//! `facemorph landmarks`: MediaPipe's 468 face points (and a model's 68 iBUG landmarks) on
//! photos (the work is `facemorph::landmarker::batch`).

use facemorph::landmarker::batch::{self, Batch, Outcome};
use facemorph::Result;

/// Find the face in a photo (or in each photo of a folder) and write its 468 MediaPipe points
/// (STEM.json), a picture of them (STEM.png) and, with --mapping, the 68 iBUG landmarks
/// (STEM.pts, 1-based pixels as in 300-W) that `facemorph fit` takes.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    batch: Batch,
}

/// A line per finished photo.
struct Report;

impl batch::Progress for Report {
    fn finished(&self, job: &batch::Job, outcome: &Outcome) {
        let name = job.photo.display();
        match outcome {
            Outcome::Kept { faces } => println!("{name}: kept ({faces} face(s), complete)"),
            Outcome::Written {
                stems,
                found,
                seconds,
            } => {
                let more = if *found > stems.len() {
                    format!(" ({found} found, the largest kept; --all-faces keeps all)")
                } else {
                    String::new()
                };
                let files: Vec<String> = stems.iter().map(|s| format!("{s}.*")).collect();
                println!(
                    "{name}: {} face(s){more}, {seconds:.2} s → {}",
                    stems.len(),
                    files.join(", ")
                );
            }
            Outcome::NoFace(e) => eprintln!("skipped: {e}"),
            Outcome::Failed(e) => eprintln!("failed: {e}"),
        }
    }
}

pub fn run(a: Args) -> Result<()> {
    let s = batch::run(&a.batch, &Report)?;
    println!(
        "{} photo(s): {} landmarked, {} kept; in {}",
        s.photos,
        s.written,
        s.kept,
        a.batch.output.display()
    );
    Ok(())
}
