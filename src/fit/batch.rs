//! `facemorph fit` over one photo or a folder of photos: the model is read once, each photo's fit
//! folder is a result folder ([`crate::output::result`]: written under a temporary name, marked
//! with its recipe, renamed into place, and never put over a folder facemorph did not write);
//! `--resume` keeps those that are complete and of the same recipe, and `--shard i/n` takes every
//! n-th photo. A photo without landmarks (no `--landmarks`, no landmark file beside it in a
//! folder) has them detected (`super::detected`), and `fit.json` says where they came from.

use super::chain::Observer;
use super::detected::{Detector, LandmarkSource};
use super::face::FitModel;
use super::run::{self, Options};
use crate::error::{Error, Result};
use crate::output::guard;
use crate::output::result::{self, Recipe};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Clone, Debug)]
pub struct Batch {
    /// Morphable model: BFM-2017 layout (shape, expression, colour) or a statismo shape model
    /// (then the colour prior is used).
    #[arg(long)]
    pub model: PathBuf,
    /// A photo (.png, .jpg), or a folder of photos.
    #[arg(long)]
    pub image: PathBuf,
    /// The photo's 2-D landmarks (.pts iBUG-68, .tlms, .json with names); for a folder, found
    /// by stem (stem.pts, stem.tlms, stem.json). Without them the built-in landmarker finds them.
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// For detected landmarks: the model's landmark mapping (`facemorph landmark-mapping`;
    /// default: STEM.landmark-mapping.json beside the model, else measured, about 15 s).
    #[arg(long)]
    pub landmark_mapping: Option<PathBuf>,
    /// For detected landmarks: the folder with MediaPipe's networks (default: $FACEMORPH_NETS,
    /// else the checkout's data/mediapipe, which scripts/fetch-landmarker fills).
    #[arg(long)]
    pub nets: Option<PathBuf>,
    /// For detected landmarks: fit every face a photo shows, largest first, each into its own
    /// fit folder STEM-1, STEM-2, … inside -o (default: the largest face).
    #[arg(long)]
    pub all_faces: bool,
    /// Output: the fit folder (one photo) or the folder of fit folders (one per photo stem).
    #[arg(short, long, value_parser = crate::flags::output_folder)]
    pub output: PathBuf,
    /// JSON mapping photo landmark ids to model landmark ids or vertex indices.
    #[arg(long)]
    pub mapping: Option<PathBuf>,
    #[command(flatten)]
    pub settings: super::settings::Settings,
    /// Keep fit folders that are complete and were made from the same files and settings (the
    /// rest are fitted again, saying why).
    #[arg(long)]
    pub resume: bool,
    /// Only every n-th photo of a folder, starting at i (i/n).
    #[arg(long, value_parser = crate::flags::shard_text)]
    pub shard: Option<String>,
}

#[derive(Clone, Debug)]
pub struct Job {
    pub name: String,
    pub image: PathBuf,
    /// None: detected.
    pub landmarks: Option<PathBuf>,
    pub output: PathBuf,
}

const IMAGE_EXT: [&str; 3] = ["png", "jpg", "jpeg"];
const LANDMARK_EXT: [&str; 3] = ["pts", "tlms", "json"];

pub fn jobs(b: &Batch) -> Result<Vec<Job>> {
    if !b.image.is_dir() {
        if b.all_faces && b.landmarks.is_some() {
            return Err(Error::usage(
                "--all-faces fits every face the landmarker finds; with --landmarks there is one",
            ));
        }
        if b.shard.is_some() {
            return Err(Error::usage(format!(
                "--shard splits a folder of photos; {} is one photo",
                b.image.display()
            )));
        }
        let name = b
            .image
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        return Ok(vec![Job {
            name,
            image: b.image.clone(),
            landmarks: b.landmarks.clone(),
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
        let raw = p.file_stem().unwrap_or_default();
        let stem = raw.to_string_lossy().to_string();
        let landmarks = LANDMARK_EXT
            .iter()
            .map(|e| b.image.join(format!("{stem}.{e}")))
            .find(|l| l.is_file() && !is_landmarker_record(l));
        let (name, mapped) = crate::output::name::result_name(raw);
        if mapped {
            eprintln!(
                "warning: {}: its stem '{stem}' is not a plain folder name; its fit goes to {}",
                p.display(),
                b.output.join(&name).display()
            );
        }
        out.push(Job {
            output: b.output.join(&name),
            name,
            image: p,
            landmarks,
        });
    }
    crate::output::name::check_unique(out.iter().map(|j| (j.name.as_str(), j.image.as_path())))?;
    if out.is_empty() {
        return Err(Error::file(&b.image, "no photos (.png, .jpg) found"));
    }
    crate::flags::take_shard(out, b.shard.as_deref())
}

/// Whether `path` is what `facemorph landmarks` writes as STEM.json (468 points, not a fit's
/// landmark file): such a photo has its landmarks detected again, which is as cheap as reading them.
fn is_landmarker_record(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "json")
        && std::fs::read(path).ok().is_some_and(|b| {
            serde_json::from_slice::<serde_json::Value>(&b)
                .ok()
                .is_some_and(|v| v["kind"] == crate::landmarker::batch::KIND)
        })
}

/// Whether `dir` holds a complete fit made by `recipe`: its marker's recipe and file sums match
/// and its `fit.json` reads back with its images. Err says why not.
pub fn current(dir: &Path, recipe: &Recipe) -> std::result::Result<(), String> {
    result::check_current(dir, recipe)?;
    super::result::read(dir)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

/// What shapes a fit: the model, photo, landmarks (a file, or the detector and the face) and
/// mapping by contents, and every setting.
pub fn recipe(model: &Recipe, task: &Task) -> Result<Recipe> {
    let mut r = model.clone();
    r.file("--image", &task.job.image)?;
    match &task.source {
        LandmarkSource::File { .. } => r.file("--landmarks", &task.errors)?,
        LandmarkSource::Detector { face, .. } => r.set("detected", face),
    }
    Ok(r)
}

/// The recipe's part that all photos of a batch share (the model by its SHA-256).
fn batch_recipe(b: &Batch, model_sha256: &str) -> Result<Recipe> {
    let mut r = Recipe::new("fit");
    r.set("--model", format!("sha256:{model_sha256}"));
    if let Some(m) = &b.mapping {
        r.file("--mapping", m)?;
    }
    r.options(&b.settings, &[]);
    Ok(r)
}

/// Refuses, before any work, fit folders that are, contain or lie inside an input, and (for
/// one photo) an output that is not facemorph's to replace.
fn check_outputs(b: &Batch, jobs: &[Job]) -> Result<()> {
    let mut inputs: Vec<(&str, &Path)> = vec![("--model", &b.model), ("--image", &b.image)];
    if let Some(m) = &b.mapping {
        inputs.push(("--mapping", m));
    }
    for j in jobs {
        if let Some(l) = &j.landmarks {
            inputs.push(("--landmarks", l));
        }
    }
    if let Some(m) = &b.landmark_mapping {
        inputs.push(("--landmark-mapping", m));
    }
    guard::apart(&[("-o", &b.output)], &inputs)?;
    if !b.image.is_dir() && !b.all_faces {
        result::check_replaceable(&b.output)?;
    } else if b.output.exists() && !b.output.is_dir() {
        return Err(Error::file(
            &b.output,
            "exists and is a file, not a folder: the output of a folder of photos (or of \
             --all-faces) is a folder",
        ));
    }
    Ok(())
}

pub fn load_model(path: &Path, fitting_vertices: usize) -> Result<FitModel> {
    FitModel::new(crate::model::file::read_momo(path)?, path, fitting_vertices)
}

/// The photo upright (EXIF orientation applied) as RGB ([`crate::photo::read`]), refused when
/// too small to fit.
pub fn read_photo(path: &Path) -> Result<image::RgbImage> {
    let img = crate::photo::read(path)?;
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
    Ok(img)
}

/// One fit to do: a face of a photo with its landmarks, and where it goes.
pub struct Task {
    /// The job, named and placed for this face.
    pub job: Job,
    pub photo: image::RgbImage,
    pub landmarks: Vec<(String, [f64; 2])>,
    pub source: LandmarkSource,
    /// The file the landmarks' errors name: the landmark file, or the photo they were found in.
    pub errors: PathBuf,
    /// The model's landmark mapping, for detected landmarks (their dense points).
    pub dense: Option<std::sync::Arc<crate::landmarker::mapping::Mapping>>,
}

/// A job's fits: its landmark file's one, or one per detected face (the largest only, unless
/// `all_faces`, when each is named STEM-k inside `output`). No face is an error naming the photo.
pub fn tasks(
    job: &Job,
    detector: Option<&Detector>,
    all_faces: bool,
    output: &Path,
) -> Result<Vec<Task>> {
    let photo = read_photo(&job.image)?;
    let Some(detector) = job.landmarks.is_none().then_some(detector).flatten() else {
        let path = job
            .landmarks
            .clone()
            .ok_or_else(|| Error::file(&job.image, "no landmarks and no detector"))?;
        return Ok(vec![Task {
            landmarks: crate::landmarks::read_2d(&path)?,
            source: LandmarkSource::File {
                path: path.display().to_string(),
            },
            errors: path,
            job: job.clone(),
            photo,
            dense: None,
        }]);
    };
    let faces = detector.faces(&photo, &job.image)?;
    if faces.is_empty() {
        return Err(crate::landmarker::batch::no_face(&job.image));
    }
    let keep = if all_faces { faces.len() } else { 1 };
    Ok(faces
        .into_iter()
        .take(keep)
        .enumerate()
        .map(|(k, f)| {
            let mut job = job.clone();
            if all_faces {
                job.name = format!("{}-{}", job.name, k + 1);
                job.output = output.join(&job.name);
            }
            Task {
                landmarks: f.landmarks,
                source: f.source,
                errors: job.image.clone(),
                photo: photo.clone(),
                dense: Some(detector.mapping.clone()),
                job,
            }
        })
        .collect())
}

/// Fits one task into its folder (written under a temporary name, then renamed into place).
pub fn fit_one(
    model: &FitModel,
    model_path: &Path,
    task: &Task,
    recipe: &Recipe,
    o: &Options,
    observer: &dyn Observer,
) -> Result<run::Fit> {
    let job = &task.job;
    // A folder that is not facemorph's is never replaced: say so before the work.
    result::check_replaceable(&job.output)?;
    let mut o = o.clone();
    if task.dense.is_some() {
        // The detector names its landmarks as the model does (iBUG ids and the mapping's dense
        // points); a photo-id mapping is for files.
        o.mapping = None;
        o.dense = task.dense.clone();
    }
    let (photo, lms) = (&task.photo, &task.landmarks);
    let mut fit = run::fit(model, photo, &job.image, lms, &task.errors, &o, observer)?;
    fit.details.landmarks_from = Some(task.source.clone());
    result::publish(&job.output, recipe, |tmp| {
        super::folder::write(tmp, &fit, model, model_path, photo)
    })?;
    Ok(fit)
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
    b.settings.check()?;
    let jobs = jobs(b)?;
    check_outputs(b, &jobs)?;
    let model = load_model(&b.model, b.settings.fitting_vertices)?;
    let model_sha256 = crate::output::result::sha256_file(&b.model)?.1;
    let mut shared = batch_recipe(b, &model_sha256)?;
    let detector = if jobs.iter().any(|j| j.landmarks.is_none()) {
        let d = Detector::load(
            b.nets.as_deref(),
            b.landmark_mapping.as_deref(),
            &model,
            &b.model,
            &model_sha256,
        )?;
        shared.set("landmarker", d.recipe());
        Some(d)
    } else {
        None
    };
    if b.image.is_dir() || b.all_faces {
        result::remove_stale_partials(&b.output, None);
    }
    if model.color_prior {
        eprintln!(
            "note: {} has no colour model; fitting with the colour prior",
            b.model.display()
        );
    }
    let o = b.settings.options(b.mapping.clone());
    let lone = jobs.len() == 1 && !b.all_faces;
    let (mut failed, mut fits) = (0, 0);
    for job in &jobs {
        let tasks = match tasks(job, detector.as_ref(), b.all_faces, &b.output) {
            Ok(t) => t,
            Err(e) => {
                failed += 1;
                if lone {
                    return Err(e);
                }
                progress.finished(job, &Outcome::Failed(e));
                continue;
            }
        };
        for task in &tasks {
            fits += 1;
            let outcome = fit_task(b, &model, &shared, task, &o, progress);
            if let Outcome::Failed(e) = &outcome {
                failed += 1;
                // One photo: its error is the command's, one line naming the file.
                if lone {
                    return Err(e.clone());
                }
            }
            progress.finished(&task.job, &outcome);
        }
    }
    if failed > 0 {
        crate::bail!(
            "{failed} of {} fits failed or found no face (reasons above)",
            fits.max(jobs.len())
        );
    }
    Ok(fits)
}

/// One task of the batch: kept (`--resume`, complete and of the same recipe) or fitted.
fn fit_task(
    b: &Batch,
    model: &FitModel,
    shared: &Recipe,
    task: &Task,
    o: &Options,
    progress: &dyn Progress,
) -> Outcome {
    let job = &task.job;
    let recipe = match recipe(shared, task) {
        Ok(r) => r,
        Err(e) => return Outcome::Failed(e),
    };
    // None: nothing to keep; Some(Err(why)): a kept fit that is redone.
    let kept = (b.resume && job.output.exists()).then(|| current(&job.output, &recipe));
    if let Some(Ok(())) = kept {
        return Outcome::Kept;
    }
    if let Some(Err(why)) = &kept {
        eprintln!(
            "warning: {}: the kept fit is not usable ({why}); fitting it again",
            job.output.display()
        );
    }
    let observer = progress.observer(job);
    let t = std::time::Instant::now();
    match fit_one(model, &b.model, task, &recipe, o, observer.as_ref()) {
        Ok(fit) => Outcome::Fitted {
            fit: Box::new(fit),
            seconds: t.elapsed().as_secs_f64(),
        },
        Err(e) => Outcome::Failed(e),
    }
}
