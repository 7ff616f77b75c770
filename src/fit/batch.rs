//! `facemorph fit` over one photo or a folder of photos: the model is read once, each photo's fit
//! folder is written beside the others under a temporary name and renamed into place, so a folder
//! that exists under its real name is complete; `--resume` keeps those and `--shard i/n` takes
//! every n-th photo.

use super::chain::Observer;
use super::face::FitModel;
use super::run::{self, Options};
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Clone, Debug)]
pub struct Batch {
    /// Morphable model: BFM-2017 layout (shape, expression, colour) or a statismo shape model
    /// (then the colour prior is used).
    #[arg(long)]
    pub model: PathBuf,
    /// A photo (.png, .jpg), or a folder of photos each with landmarks of the same stem.
    #[arg(long)]
    pub image: PathBuf,
    /// The photo's 2-D landmarks (.pts iBUG-68, .tlms, .json with names); for a folder, found
    /// by stem (stem.pts, stem.tlms, stem.json).
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// Output: the fit folder (one photo) or the folder of fit folders (one per photo stem).
    #[arg(short, long)]
    pub output: PathBuf,
    /// JSON mapping photo landmark ids to model landmark ids or vertex indices.
    #[arg(long)]
    pub mapping: Option<PathBuf>,
    #[command(flatten)]
    pub settings: super::settings::Settings,
    /// Keep fit folders that are complete.
    #[arg(long)]
    pub resume: bool,
    /// Only every n-th photo, starting at i (i/n).
    #[arg(long)]
    pub shard: Option<String>,
}

pub struct Job {
    pub name: String,
    pub image: PathBuf,
    pub landmarks: PathBuf,
    pub output: PathBuf,
}

const IMAGE_EXT: [&str; 3] = ["png", "jpg", "jpeg"];
const LANDMARK_EXT: [&str; 3] = ["pts", "tlms", "json"];

pub fn jobs(b: &Batch) -> Result<Vec<Job>> {
    if !b.image.is_dir() {
        let landmarks = b
            .landmarks
            .clone()
            .ok_or_else(|| Error::file(&b.image, "no --landmarks given for this photo"))?;
        let name = b
            .image
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        return Ok(vec![Job {
            name,
            image: b.image.clone(),
            landmarks,
            output: b.output.clone(),
        }]);
    }
    let mut entries: Vec<PathBuf> = std::fs::read_dir(&b.image)
        .map_err(|e| Error::file(&b.image, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    let mut out = vec![];
    for p in entries {
        let ext = p
            .extension()
            .map(|e| e.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        if !IMAGE_EXT.contains(&ext.as_str()) {
            continue;
        }
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let Some(landmarks) = LANDMARK_EXT
            .iter()
            .map(|e| b.image.join(format!("{stem}.{e}")))
            .find(|l| l.is_file())
        else {
            eprintln!(
                "warning: {}: no landmarks {stem}.pts/.tlms/.json beside it; skipped",
                p.display()
            );
            continue;
        };
        out.push(Job {
            output: b.output.join(&stem),
            name: stem,
            image: p,
            landmarks,
        });
    }
    if out.is_empty() {
        return Err(Error::file(
            &b.image,
            "no photos (.png, .jpg) with landmarks found",
        ));
    }
    if let Some(s) = &b.shard {
        let (i, n) = crate::register::batch::parse_shard(s)?;
        out = out
            .into_iter()
            .enumerate()
            .filter(|(k, _)| k % n == i)
            .map(|(_, j)| j)
            .collect();
    }
    Ok(out)
}

/// A complete fit folder (its `fit.json` reads back with its images).
pub fn complete(dir: &Path) -> bool {
    super::result::read(dir).is_ok()
}

pub fn load_model(path: &Path, fitting_vertices: usize) -> Result<FitModel> {
    FitModel::new(crate::model::file::read_momo(path)?, path, fitting_vertices)
}

pub fn read_photo(path: &Path) -> Result<image::RgbImage> {
    let img = image::ImageReader::open(path)
        .map_err(|e| Error::file(path, e))?
        .with_guessed_format()
        .map_err(|e| Error::file(path, e))?
        .decode()
        .map_err(|e| Error::file(path, format!("not a readable image: {e}")))?;
    if img.width() < 16 || img.height() < 16 {
        return Err(Error::file(
            path,
            format!(
                "a {} × {} image is too small to fit",
                img.width(),
                img.height()
            ),
        ));
    }
    Ok(img.to_rgb8())
}

/// Fits one job into its folder (written under a temporary name, then renamed).
pub fn fit_one(
    model: &FitModel,
    model_path: &Path,
    job: &Job,
    o: &Options,
    observer: &dyn Observer,
) -> Result<run::Fit> {
    let photo = read_photo(&job.image)?;
    let lms = crate::landmarks::read_2d(&job.landmarks)?;
    let fit = run::fit(model, &photo, &job.image, &lms, &job.landmarks, o, observer)?;
    let parent = job
        .output
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(|e| Error::file(parent, e))?;
    let name = job
        .output
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "fit".into());
    let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let r = super::folder::write(&tmp, &fit, model, model_path, &photo).and_then(|()| {
        if job.output.exists() {
            std::fs::remove_dir_all(&job.output).map_err(|e| Error::file(&job.output, e))?;
        }
        std::fs::rename(&tmp, &job.output).map_err(|e| Error::file(&job.output, e))
    });
    if r.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    r.map(|()| fit)
}

/// How one photo of a batch ended.
pub enum Outcome {
    /// `--resume` found its fit folder complete.
    Kept,
    Fitted {
        fit: Box<run::Fit>,
        seconds: f64,
    },
    Failed(Error),
}

/// What a batch reports as it goes: a chain observer per photo, then its outcome.
pub trait Progress {
    fn observer(&self, job: &Job) -> Box<dyn Observer + '_>;
    fn finished(&self, job: &Job, outcome: &Outcome);
}

/// Fits every photo of the batch (one failure does not stop the others); an error when the
/// photos cannot be found or the model not read, naming how many photos failed, or a lone
/// photo's own error.
pub fn run(b: &Batch, progress: &dyn Progress) -> Result<usize> {
    let jobs = jobs(b)?;
    let model = load_model(&b.model, b.settings.fitting_vertices)?;
    if model.color_prior {
        eprintln!(
            "note: {} has no colour model; fitting with the colour prior",
            b.model.display()
        );
    }
    let o = b.settings.options(b.mapping.clone());
    let mut failed = 0;
    for job in &jobs {
        let outcome = if b.resume && complete(&job.output) {
            Outcome::Kept
        } else {
            let observer = progress.observer(job);
            let t = std::time::Instant::now();
            match fit_one(&model, &b.model, job, &o, observer.as_ref()) {
                Ok(fit) => Outcome::Fitted {
                    fit: Box::new(fit),
                    seconds: t.elapsed().as_secs_f64(),
                },
                Err(e) => {
                    failed += 1;
                    Outcome::Failed(e)
                }
            }
        };
        // One photo: its error is the command's, one line naming the file.
        if let (1, Outcome::Failed(e)) = (jobs.len(), &outcome) {
            return Err(e.clone());
        }
        progress.finished(job, &outcome);
    }
    if failed > 0 {
        crate::bail!("{failed} of {} photos failed (reasons above)", jobs.len());
    }
    Ok(jobs.len())
}
