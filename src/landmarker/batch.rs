//! `facemorph landmarks`: the landmarker over one photo or a folder of photos.
//!
//! Each photo gives, in the output folder, per face:
//!
//! | file | what |
//! |---|---|
//! | `STEM.json` | the 468 points, the detector's box, score and keypoints, the face presence, the crop rectangle, the networks' and mapping's SHA-256, the 68 iBUG points when mapped, and the size and SHA-256 of the two files below (written before them marked `complete: false` and again after them, complete: a photo whose JSON is missing, cut short or disagrees with its files is unfinished) |
//! | `STEM.pts` | the 68 iBUG points (only with `--mapping`), in 300-W / menpo's 1-based convention |
//! | `STEM.png` | the photo with the 468 points (green), the 68 (red crosses) and the box (yellow) |
//!
//! With `--all-faces` every face is kept, largest box first, as `STEM-1.*`, `STEM-2.*`, …;
//! without it the largest face only, as `STEM.*`.
//!
//! # Coordinates
//! The JSON keeps the landmarker's continuous photo pixels: the photo covers
//! `[0, width] × [0, height]`, pixel `(i, j)` covers `[i, i + 1] × [j, j + 1]`, y down. The `.pts`
//! file follows 300-W / menpo, whose first pixel's centre is `(1, 1)`: a point at our `(x, y)` is
//! written `(x + 0.5, y + 0.5)`.
//!
//! # Safety of outputs
//! The output folder is facemorph's own ([`crate::output::claim_folder`]: new, empty, or marked
//! by an earlier run; a folder holding anything else is refused before any work) and must lie
//! apart from the inputs. Every file is written under a temporary name and renamed into place.
//! A file is replaced only when it is facemorph's: a `.json` that is a landmarks record of the
//! same photo stem, a `.pts` or `.png` that such a record lists with the size and SHA-256 it
//! still has (a `.pts` corrected by hand, or any file of the user's, is refused, naming it).
//! Files of an earlier run that the new one no longer makes (a `.pts` without `--mapping` now,
//! a third face that is no longer found, every file of a photo that now shows no face) are
//! removed, on the same terms. `--resume` keeps a photo whose JSON files all read back complete,
//! were made from the same photo, networks, mapping and `--all-faces`, and whose listed files
//! have the sizes and SHA-256 recorded. A photo that cannot be read keeps its earlier files.

use super::mapping::Mapping;
use super::picture::picture;
use super::pipeline::{self, Face, Nets};
use super::record::{sum_bytes, sum_file, COORDINATES};
pub use super::record::{DetectionRecord, IbugPoint, Input, Record, RectRecord, Sum};
use crate::error::{Error, Result};
use crate::landmarks::PTS_OFFSET;
use crate::output::{self, name};
use image::RgbImage;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Clone, Debug)]
pub struct Batch {
    /// A photo (.png, .jpg, .jpeg), or a folder of them.
    #[arg(value_name = "PHOTO|FOLDER")]
    pub input: PathBuf,
    /// The output folder: STEM.json, STEM.png (and STEM.pts with --mapping) per photo.
    #[arg(short, long, value_parser = crate::flags::output_folder)]
    pub output: PathBuf,
    /// A model's landmark mapping (JSON): gives the 68 iBUG landmarks, written as STEM.pts.
    #[arg(long)]
    pub mapping: Option<PathBuf>,
    /// The folder with MediaPipe's face_detection_short_range.tflite and face_landmark.tflite
    /// (default: $FACEMORPH_NETS, else the checkout's data/mediapipe, which
    /// scripts/fetch-landmarker fills).
    #[arg(long)]
    pub nets: Option<PathBuf>,
    /// Every face a photo shows, largest first, as STEM-1.*, STEM-2.*, … (default: the largest
    /// face, as STEM.*).
    #[arg(long)]
    pub all_faces: bool,
    /// Keep photos whose outputs are complete and were made from the same photo, networks,
    /// mapping and --all-faces (the rest are done again, saying why).
    #[arg(long)]
    pub resume: bool,
    /// Only every n-th photo of a folder, starting at i (i/n).
    #[arg(long, value_parser = crate::flags::shard_text)]
    pub shard: Option<String>,
}

/// One photo of the batch.
#[derive(Clone, Debug)]
pub struct Job {
    /// The stem its outputs are named by.
    pub name: String,
    pub photo: PathBuf,
}

/// Extensions of the photos a folder is searched for (any case).
pub const PHOTO_EXT: [&str; 3] = ["png", "jpg", "jpeg"];

/// What the JSON says of itself.
pub const KIND: &str = "facemorph-landmarks";

/// The photos to do: the one given, or those of the folder (by extension, sorted by name),
/// every n-th with `--shard`. A stem that is no plain file name, or that would collide with the
/// output folder's marker or with another photo's outputs, is mapped or refused, saying so.
pub fn jobs(b: &Batch) -> Result<Vec<Job>> {
    let dir = std::fs::metadata(&b.input).is_ok_and(|m| m.is_dir());
    if !dir {
        if b.shard.is_some() {
            return Err(Error::usage(format!(
                "--shard splits a folder of photos; {} is one photo",
                b.input.display()
            )));
        }
        let photo = b.input.clone();
        return Ok(vec![Job {
            name: job_name(&photo, &b.output),
            photo,
        }]);
    }
    let mut entries: Vec<PathBuf> = std::fs::read_dir(&b.input)
        .map_err(|e| Error::file(&b.input, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let ext = p
                .extension()
                .map(|e| e.to_string_lossy().to_lowercase())
                .unwrap_or_default();
            PHOTO_EXT.contains(&ext.as_str()) && p.is_file()
        })
        .collect();
    entries.sort();
    let out: Vec<Job> = entries
        .into_iter()
        .map(|photo| Job {
            name: job_name(&photo, &b.output),
            photo,
        })
        .collect();
    if out.is_empty() {
        return Err(Error::file(
            &b.input,
            "no photos (.png, .jpg, .jpeg) in this folder",
        ));
    }
    name::check_unique(out.iter().map(|j| (j.name.as_str(), j.photo.as_path())))?;
    if b.all_faces {
        // `a.png`'s second face is `a-2.*`, which is also where `a-2.png`'s outputs go.
        let names: BTreeMap<&str, &Path> = out
            .iter()
            .map(|j| (j.name.as_str(), j.photo.as_path()))
            .collect();
        for j in &out {
            if let Some((base, k)) = j.name.rsplit_once('-') {
                if k.parse::<usize>().is_ok_and(|k| k >= 1) {
                    if let Some(other) = names.get(base) {
                        return Err(Error::file(
                            &j.photo,
                            format!(
                                "with --all-faces its outputs {}.* are also those of face {k} of {}: rename one of them",
                                j.name,
                                other.display()
                            ),
                        ));
                    }
                }
            }
        }
    }
    crate::flags::take_shard(out, b.shard.as_deref())
}

/// The stem `photo`'s outputs are named by (mapped when it is no plain name, or when its JSON
/// would be the output folder's marker).
fn job_name(photo: &Path, output: &Path) -> String {
    let raw = photo.file_stem().unwrap_or_default();
    let (mut name, mut mapped) = name::result_name(raw);
    if format!("{name}.json") == output::FOLDER_MARKER {
        name = format!("_{name}");
        mapped = true;
    }
    if mapped {
        eprintln!(
            "warning: {}: its stem '{}' cannot name outputs; they are named {name}.* in {}",
            photo.display(),
            raw.to_string_lossy(),
            output.display()
        );
    }
    name
}

/// Everything a batch reads once: the networks, the mapping, and what they contribute to every
/// photo's recipe.
pub struct Setup {
    pub nets: Nets,
    pub nets_dir: PathBuf,
    pub mapping: Option<(Mapping, PathBuf)>,
    inputs: Vec<Input>,
    mapping_input: Option<Input>,
    recipe: BTreeMap<String, String>,
}

impl Setup {
    /// Reads the networks (from `--nets`, else [`pipeline::default_dir`]) and the mapping.
    pub fn load(b: &Batch) -> Result<Setup> {
        let nets_dir = b.nets.clone().unwrap_or_else(pipeline::default_dir);
        if b.nets.is_some() && !nets_dir.is_dir() {
            return Err(Error::file(
                &nets_dir,
                format!(
                    "--nets must name a folder holding {} and {}: {}",
                    pipeline::DETECTOR_FILE,
                    pipeline::MESH_FILE,
                    if nets_dir.exists() {
                        "this is not a folder"
                    } else {
                        "there is no such folder"
                    }
                ),
            ));
        }
        let nets = Nets::load(&nets_dir)?;
        let mut recipe = BTreeMap::new();
        let mut inputs = vec![];
        for (key, file, sha256) in [
            ("detector", pipeline::DETECTOR_FILE, &nets.detector_sha256),
            ("mesh", pipeline::MESH_FILE, &nets.mesh_sha256),
        ] {
            recipe.insert(key.to_string(), format!("sha256:{sha256}"));
            inputs.push(Input {
                file: file.into(),
                sha256: sha256.clone(),
            });
        }
        let mapping = match &b.mapping {
            Some(p) => {
                let m = Mapping::read(p)?;
                check_ibug_ids(&m).map_err(|e| Error::file(p, e))?;
                Some((m, p.clone()))
            }
            None => None,
        };
        let mapping_input = match &mapping {
            Some((_, p)) => {
                let s = sum_file(p)?;
                recipe.insert("mapping".into(), format!("sha256:{}", s.sha256));
                Some(Input {
                    file: p.display().to_string(),
                    sha256: s.sha256,
                })
            }
            None => None,
        };
        recipe.insert("all-faces".into(), b.all_faces.to_string());
        Ok(Setup {
            nets,
            nets_dir,
            mapping,
            inputs,
            mapping_input,
            recipe,
        })
    }

    fn recipe(&self, photo: &Path) -> Result<BTreeMap<String, String>> {
        let mut r = self.recipe.clone();
        r.insert(
            "photo".into(),
            format!("sha256:{}", sum_file(photo)?.sha256),
        );
        Ok(r)
    }
}

/// A `.pts` has no ids: its landmarks are "0".."67" in order, so the mapping must give exactly
/// those (in any order; they are sorted).
fn check_ibug_ids(m: &Mapping) -> std::result::Result<(), String> {
    let mut ids: Vec<usize> = vec![];
    for c in &m.ibug {
        match c.id.parse::<usize>() {
            Ok(i) if i.to_string() == c.id => ids.push(i),
            _ => {
                return Err(format!(
                    "iBUG landmark id '{}' is not a number 0..67: a .pts file cannot hold it",
                    c.id
                ))
            }
        }
    }
    ids.sort();
    if ids != (0..68).collect::<Vec<_>>() {
        return Err(format!(
            "its iBUG landmarks must be the 68 ids 0..67, once each (it has {}): a .pts file is numbered by position",
            m.ibug.len()
        ));
    }
    Ok(())
}

/// One face's outputs before they are written.
struct FaceOutput {
    name: String,
    record: Record,
    pts: Option<String>,
    png: Vec<u8>,
}

/// The outputs of a photo's faces (all, or the largest), named `name.*` or `name-k.*`.
fn outputs(
    setup: &Setup,
    job: &Job,
    photo: &RgbImage,
    orientation: image::metadata::Orientation,
    faces: &[Face],
    all_faces: bool,
    recipe: &BTreeMap<String, String>,
) -> Result<Vec<FaceOutput>> {
    let keep = if all_faces { faces.len() } else { 1 };
    let mut out = vec![];
    for (k, face) in faces.iter().take(keep).enumerate() {
        let name = if all_faces {
            format!("{}-{}", job.name, k + 1)
        } else {
            job.name.clone()
        };
        let ibug = setup.mapping.as_ref().map(|(m, _)| {
            let mut v = m.ibug(&face.points);
            v.sort_by_key(|(id, _)| id.parse::<usize>().unwrap_or(usize::MAX));
            v
        });
        let pts = match &ibug {
            Some(v) => Some(pts_text(v).map_err(|e| Error::file(&job.photo, e))?),
            None => None,
        };
        let png = picture(photo, face, ibug.as_deref())
            .map_err(|e| Error::file(&job.photo, format!("drawing its landmarks: {e}")))?;
        let mut files = BTreeMap::new();
        if let Some(t) = &pts {
            files.insert(format!("{name}.pts"), sum_bytes(t.as_bytes()));
        }
        files.insert(format!("{name}.png"), sum_bytes(&png));
        let d = &face.detection;
        let record = Record {
            kind: KIND.into(),
            facemorph: env!("CARGO_PKG_VERSION").into(),
            complete: true,
            name: job.name.clone(),
            photo: job.photo.display().to_string(),
            photo_size: [photo.width(), photo.height()],
            exif_orientation: format!("{orientation:?}"),
            coordinates: COORDINATES.into(),
            face: k + 1,
            faces: keep,
            faces_found: faces.len(),
            detection: DetectionRecord {
                score: d.score,
                bbox: [d.bbox.xmin, d.bbox.ymin, d.bbox.xmax, d.bbox.ymax],
                keypoints: d.keypoints,
            },
            presence: face.presence,
            rect: RectRecord {
                centre: face.rect.centre,
                size: face.rect.size,
                rotation: face.rect.rotation,
            },
            points: face.points.clone(),
            ibug: ibug.map(|v| {
                v.into_iter()
                    .map(|(id, point)| IbugPoint { id, point })
                    .collect()
            }),
            nets: setup.inputs.clone(),
            mapping: setup.mapping_input.clone(),
            recipe: recipe.clone(),
            files,
        };
        out.push(FaceOutput {
            name,
            record,
            pts,
            png,
        });
    }
    Ok(out)
}

/// The iBUG points as an iBUG `.pts` file (as [`crate::landmarks`] writes them), shifted to the
/// 1-based convention.
fn pts_text(ibug: &[(String, [f64; 2])]) -> std::result::Result<String, String> {
    let mut s = format!("version: 1\nn_points: {}\n{{\n", ibug.len());
    for (k, (id, p)) in ibug.iter().enumerate() {
        if *id != k.to_string() {
            return Err(format!("iBUG landmark '{id}' is not number {k}"));
        }
        let (x, y) = (p[0] + PTS_OFFSET, p[1] + PTS_OFFSET);
        if !x.is_finite() || !y.is_finite() {
            return Err(format!("iBUG landmark {id} is not a finite point"));
        }
        s.push_str(&format!("{x:?} {y:?}\n"));
    }
    s.push_str("}\n");
    Ok(s)
}

/// The JSON file of face `k` (1-based) of a photo's outputs.
fn json_name(name: &str, all_faces: bool, k: usize) -> String {
    if all_faces {
        format!("{name}-{k}.json")
    } else {
        format!("{name}.json")
    }
}

fn read_record(path: &Path) -> std::result::Result<Record, String> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_file() => {}
        Ok(_) => return Err(format!("{}: not a regular file", path.display())),
        Err(_) => return Err(format!("{}: missing", path.display())),
    }
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let r: Record = serde_json::from_str(&text)
        .map_err(|e| format!("{}: not a facemorph landmarks file ({e})", path.display()))?;
    if r.kind != KIND {
        return Err(format!(
            "{}: not a facemorph landmarks file",
            path.display()
        ));
    }
    Ok(r)
}

/// Whether the file `f` (a `.pts` or `.png` that `r`, read from `dir`, lists) is as `r` wrote it.
fn as_written(dir: &Path, r: &Record, f: &str) -> std::result::Result<(), String> {
    let p = dir.join(f);
    let want = r
        .files
        .get(f)
        .ok_or_else(|| format!("{}: not listed in its JSON", p.display()))?;
    match std::fs::symlink_metadata(&p) {
        Ok(m) if m.is_file() => {}
        Ok(_) => return Err(format!("{}: not a regular file", p.display())),
        Err(_) => return Err(format!("{}: missing", p.display())),
    }
    let got = sum_file(&p).map_err(|e| e.to_string())?;
    if got.bytes != want.bytes {
        return Err(format!(
            "{}: {} bytes, it was written with {}",
            p.display(),
            got.bytes,
            want.bytes
        ));
    }
    if got.sha256 != want.sha256 {
        return Err(format!("{}: changed since it was written", p.display()));
    }
    Ok(())
}

/// Whether the outputs of `job` in `dir` are complete and of `recipe` (Ok: how many faces they
/// hold); Err says why not.
pub fn current(
    dir: &Path,
    job: &Job,
    recipe: &BTreeMap<String, String>,
    all_faces: bool,
) -> std::result::Result<usize, String> {
    let faces = read_record(&dir.join(json_name(&job.name, all_faces, 1)))?.faces;
    for k in 1..=faces {
        let path = dir.join(json_name(&job.name, all_faces, k));
        let r = read_record(&path)?;
        if r.name != job.name || r.face != k || r.faces != faces {
            return Err(format!("{}: written for another photo", path.display()));
        }
        if !r.complete {
            return Err(format!("{}: its run was cut short", path.display()));
        }
        let mut diffs = vec![];
        let keys: std::collections::BTreeSet<&String> =
            r.recipe.keys().chain(recipe.keys()).collect();
        for key in keys {
            match (r.recipe.get(key), recipe.get(key)) {
                (Some(a), Some(b)) if a == b => {}
                (Some(a), Some(_)) if a.starts_with("sha256:") => {
                    diffs.push(format!("the {key} is not the file it was made from"))
                }
                (Some(a), Some(b)) => diffs.push(format!("made with {key} {a}, now {b}")),
                (Some(_), None) => diffs.push(format!("made with a {key}, none given now")),
                (None, _) => diffs.push(format!("made without a {key}")),
            }
        }
        if !diffs.is_empty() {
            return Err(diffs.join("; "));
        }
        for f in r.files.keys() {
            as_written(dir, &r, f)?;
        }
    }
    Ok(faces)
}

/// The records of `job`'s earlier outputs in `dir` (`STEM.json`, `STEM-1.json`, … as far as
/// they go on), by JSON file name; others' and unreadable files are left out.
fn earlier(dir: &Path, job: &Job) -> Vec<(String, Record)> {
    let mut out = vec![];
    let mut names = vec![format!("{}.json", job.name)];
    let mut k = 1;
    loop {
        let n = format!("{}-{k}.json", job.name);
        if std::fs::symlink_metadata(dir.join(&n)).is_err() {
            break;
        }
        names.push(n);
        k += 1;
    }
    for n in names {
        if let Ok(r) = read_record(&dir.join(&n)) {
            if r.name == job.name {
                out.push((n, r));
            }
        }
    }
    out
}

/// Refuses, before anything is written, to put `job`'s files over anything facemorph did not
/// write: a `.json` that is no landmarks record of this photo, a `.pts` or `.png` that no such
/// record lists, or one changed since (edited by hand, say).
fn check_ours(dir: &Path, job: &Job, faces: &[FaceOutput]) -> Result<()> {
    for f in faces {
        let json = format!("{}.json", f.name);
        let jp = dir.join(&json);
        let record = match std::fs::symlink_metadata(&jp) {
            Err(_) => None,
            Ok(_) => Some(read_record(&jp).map_err(|why| {
                Error::file(
                    &jp,
                    format!(
                        "exists and is not a landmarks file facemorph wrote ({}): not replaced; move it away",
                        why.rsplit_once(": ").map_or(why.as_str(), |w| w.1)
                    ),
                )
            })?),
        };
        if let Some(r) = &record {
            if r.name != job.name {
                return Err(Error::file(
                    &jp,
                    format!(
                        "holds the landmarks of {}, not of {}: not replaced; rename one of the photos",
                        r.photo,
                        job.photo.display()
                    ),
                ));
            }
        }
        for ext in ["pts", "png"] {
            let file = format!("{}.{ext}", f.name);
            let p = dir.join(&file);
            if std::fs::symlink_metadata(&p).is_err() {
                continue;
            }
            output::not_a_link(&p)?;
            let ok = match &record {
                // A cut-short run's files are its own, whatever state it left them in.
                Some(r) if !r.complete && r.files.contains_key(&file) => Ok(()),
                Some(r) => as_written(dir, r, &file),
                None => Err("no JSON of facemorph's lists it".into()),
            };
            ok.map_err(|why| {
                Error::file(
                    &p,
                    format!(
                        "exists and is not as facemorph wrote it ({}): not replaced; move it away to landmark {} again",
                        why.rsplit_once(": ").map_or(why.as_str(), |w| w.1),
                        job.photo.display()
                    ),
                )
            })?;
        }
    }
    Ok(())
}

/// Removes the files of earlier records (read before this run wrote anything) that `keep` does
/// not name, where they are still as facemorph wrote them; a changed one is left, with a warning.
fn remove_unkept(dir: &Path, olds: &[(String, Record)], keep: &[String]) -> Result<usize> {
    let mut removed = 0;
    for (json, r) in olds {
        let base = json.strip_suffix(".json").unwrap_or(json);
        for f in r.files.keys() {
            let named = [".pts", ".png"]
                .iter()
                .any(|ext| *f == format!("{base}{ext}"));
            if !named || keep.contains(f) || std::fs::symlink_metadata(dir.join(f)).is_err() {
                continue;
            }
            match as_written(dir, r, f) {
                Ok(()) => {
                    remove_file(&dir.join(f))?;
                    removed += 1;
                }
                Err(why) => eprintln!("warning: {why}; left as it is"),
            }
        }
        if !keep.contains(json) {
            remove_file(&dir.join(json))?;
            removed += 1;
        }
    }
    Ok(removed)
}

fn remove_file(p: &Path) -> Result<()> {
    match std::fs::symlink_metadata(p) {
        Ok(m) if m.is_file() => std::fs::remove_file(p).map_err(|e| Error::file(p, e)),
        _ => Ok(()),
    }
}

fn write_text(dir: &Path, name: &str, data: &[u8]) -> Result<()> {
    output::write_in(dir, name, |tmp| {
        std::fs::write(tmp, data).map_err(|e| Error::file(tmp, e))
    })
}

/// Writes the faces' files and removes what an earlier run of this photo left that this one
/// does not make (a `.pts` without `--mapping` now, a face no longer found). Each face's JSON is
/// written first marked cut short, then its `.pts` and `.png`, then the JSON again, complete: a
/// run killed in between leaves a JSON that owns the files and that `--resume` redoes.
fn write_outputs(dir: &Path, job: &Job, faces: &[FaceOutput]) -> Result<()> {
    check_ours(dir, job, faces)?;
    let olds = earlier(dir, job);
    let mut keep: Vec<String> = vec![];
    for f in faces {
        keep.extend(f.record.files.keys().cloned());
        keep.push(format!("{}.json", f.name));
    }
    let json = |r: &Record| serde_json::to_string_pretty(r).expect("plain data serialises") + "\n";
    for f in faces {
        let jname = format!("{}.json", f.name);
        let mut pending = f.record.clone();
        pending.complete = false;
        write_text(dir, &jname, json(&pending).as_bytes())?;
        if let Some(t) = &f.pts {
            write_text(dir, &format!("{}.pts", f.name), t.as_bytes())?;
        }
        write_text(dir, &format!("{}.png", f.name), &f.png)?;
        write_text(dir, &jname, json(&f.record).as_bytes())?;
    }
    remove_unkept(dir, &olds, &keep)?;
    Ok(())
}

/// How one photo of a batch ended.
pub enum Outcome {
    /// `--resume` found its outputs complete (holding this many faces).
    Kept {
        faces: usize,
    },
    Written {
        /// The stems of the faces' files (`STEM` or `STEM-1`, `STEM-2`, …), and how many faces
        /// the photo showed.
        stems: Vec<String>,
        found: usize,
        seconds: f64,
    },
    /// The landmarker found no face: nothing is written for it, and its earlier outputs (if
    /// any, and unchanged) are removed.
    NoFace(Error),
    Failed(Error),
}

/// What a batch reports as it goes.
pub trait Progress {
    fn finished(&self, job: &Job, outcome: &Outcome);
}

/// How a batch went.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Summary {
    pub photos: usize,
    pub written: usize,
    pub kept: usize,
    pub no_face: usize,
    pub failed: usize,
}

/// The one-line error for a photo in which no face is found.
pub fn no_face(photo: &Path) -> Error {
    Error::file(
        photo,
        "no face found (MediaPipe's short-range detector looks for faces near the camera that \
         fill a good part of the photo)",
    )
}

/// The faces of one photo, largest first (none is an empty list, not an error); errors name
/// the photo.
pub fn detect(nets: &Nets, photo: &RgbImage, path: &Path) -> Result<Vec<Face>> {
    nets.faces(photo).map_err(|e| match e.path() {
        Some(_) => e,
        None => e.in_file(path),
    })
}

/// What became of one photo that was landmarked.
enum Done {
    Written { stems: Vec<String>, found: usize },
    NoFace,
}

fn one(
    setup: &Setup,
    b: &Batch,
    job: &Job,
    recipe: &BTreeMap<String, String>,
    claimed: &mut bool,
) -> Result<Done> {
    let (photo, orientation) = crate::photo::read_oriented(&job.photo)?;
    let faces = detect(&setup.nets, &photo, &job.photo)?;
    if faces.is_empty() {
        // Earlier outputs of this photo (it changed since, say) would pass for its landmarks.
        if b.output.is_dir() {
            let olds = earlier(&b.output, job);
            if remove_unkept(&b.output, &olds, &[])? > 0 {
                eprintln!(
                    "note: {}: its earlier landmarks in {} were removed",
                    job.photo.display(),
                    b.output.display()
                );
            }
        }
        return Ok(Done::NoFace);
    }
    let outs = outputs(setup, job, &photo, orientation, &faces, b.all_faces, recipe)?;
    if !*claimed {
        output::claim_folder(&b.output, FOLDER_KIND)?;
        *claimed = true;
    }
    write_outputs(&b.output, job, &outs)?;
    Ok(Done::Written {
        stems: outs.into_iter().map(|f| f.name).collect(),
        found: faces.len(),
    })
}

/// The kind in the output folder's marker.
const FOLDER_KIND: &str = "landmarks";

/// Refuses an output folder that facemorph marked for something else (samples, a reference):
/// photos named like its files would replace them.
fn check_kind(dir: &Path) -> Result<()> {
    let marker = dir.join(output::FOLDER_MARKER);
    let Ok(text) = std::fs::read_to_string(&marker) else {
        return Ok(());
    };
    let kind = serde_json::from_str::<serde_json::Value>(&text)
        .ok()
        .and_then(|v| v.get("kind").and_then(|k| k.as_str()).map(String::from));
    match kind.as_deref() {
        Some(FOLDER_KIND) => Ok(()),
        other => Err(Error::file(
            dir,
            format!(
                "is a facemorph folder of {}, not of landmarks: not written into; pick a new or empty folder",
                other.unwrap_or("another kind")
            ),
        )),
    }
}

/// Landmarks every photo of the batch (one failure does not stop the others). Err before any
/// work for a bad command line, networks, mapping or output folder; after the work, for a lone
/// photo its own error (no face, unreadable), and for a folder a summary naming how many photos
/// have no outputs (each reason was reported through `progress`).
pub fn run(b: &Batch, progress: &dyn Progress) -> Result<Summary> {
    let jobs = jobs(b)?;
    let nets_dir = b.nets.clone().unwrap_or_else(pipeline::default_dir);
    let mut inputs: Vec<(&str, &Path)> = vec![("PHOTO|FOLDER", &b.input)];
    if let Some(m) = &b.mapping {
        inputs.push(("--mapping", m));
    }
    if nets_dir.exists() {
        inputs.push(("--nets", &nets_dir));
    }
    output::check_output_folder(&b.output, &inputs)?;
    check_kind(&b.output)?;
    let setup = Setup::load(b)?;
    if b.output.is_dir() {
        output::result::remove_stale_partials(&b.output, None);
    }
    let mut claimed = false;
    let mut s = Summary {
        photos: jobs.len(),
        ..Default::default()
    };
    let lone = !b.input.is_dir();
    for job in &jobs {
        let t = std::time::Instant::now();
        let outcome = match setup.recipe(&job.photo) {
            Err(e) => Outcome::Failed(e),
            Ok(recipe) => {
                // Only a photo with earlier outputs has something to keep.
                let earlier = b.output.join(json_name(&job.name, b.all_faces, 1));
                let kept = (b.resume && std::fs::symlink_metadata(&earlier).is_ok())
                    .then(|| current(&b.output, job, &recipe, b.all_faces));
                if let Some(Ok(faces)) = kept {
                    Outcome::Kept { faces }
                } else {
                    if let Some(Err(why)) = kept {
                        eprintln!(
                            "warning: {}: its landmarks are not kept ({why}); landmarking it again",
                            job.photo.display()
                        );
                    }
                    match one(&setup, b, job, &recipe, &mut claimed) {
                        Ok(Done::Written { stems, found }) => Outcome::Written {
                            stems,
                            found,
                            seconds: t.elapsed().as_secs_f64(),
                        },
                        Ok(Done::NoFace) => Outcome::NoFace(no_face(&job.photo)),
                        Err(e) => Outcome::Failed(e),
                    }
                }
            }
        };
        match &outcome {
            Outcome::NoFace(e) | Outcome::Failed(e) if lone => return Err(e.clone()),
            Outcome::Kept { .. } => s.kept += 1,
            Outcome::Written { .. } => s.written += 1,
            Outcome::NoFace(_) => s.no_face += 1,
            Outcome::Failed(_) => s.failed += 1,
        }
        progress.finished(job, &outcome);
    }
    if s.no_face + s.failed > 0 {
        let mut why = vec![];
        if s.no_face > 0 {
            why.push(format!("{} without a face", s.no_face));
        }
        if s.failed > 0 {
            why.push(format!("{} failed", s.failed));
        }
        crate::bail!(
            "{} of {} photos have no landmarks: {} (reasons above); {} written, {} kept in {}",
            s.no_face + s.failed,
            s.photos,
            why.join(", "),
            s.written,
            s.kept,
            b.output.display()
        );
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::landmarker::mapping::Combination;

    fn mapping(n: usize) -> Mapping {
        Mapping {
            model: "m.h5".into(),
            model_sha256: None,
            renderings: 1,
            points: vec![None; crate::landmarker::NUM_LANDMARKS],
            ibug: (0..n)
                .rev()
                .map(|i| Combination {
                    id: i.to_string(),
                    terms: vec![(i, 1.0)],
                })
                .collect(),
        }
    }

    #[test]
    fn a_pts_mapping_needs_the_68_ids() {
        assert!(check_ibug_ids(&mapping(68)).is_ok());
        assert!(check_ibug_ids(&mapping(67)).unwrap_err().contains("0..67"));
        let mut m = mapping(68);
        m.ibug[3].id = "nose".into();
        assert!(check_ibug_ids(&m).unwrap_err().contains("'nose'"));
    }

    #[test]
    fn pts_points_are_one_based() {
        let t = pts_text(&[("0".into(), [0.5, 0.5]), ("1".into(), [10.0, 20.25])]).unwrap();
        assert_eq!(t, "version: 1\nn_points: 2\n{\n1.0 1.0\n10.5 20.75\n}\n");
        // What facemorph's own reader (and so `fit`) makes of it: the points given.
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.pts");
        std::fs::write(&p, &t).unwrap();
        let back = crate::landmarks::read_2d(&p).unwrap();
        assert_eq!(
            back,
            vec![("0".into(), [0.5, 0.5]), ("1".into(), [10.0, 20.25])]
        );
        assert!(pts_text(&[("1".into(), [0.0, 0.0])]).is_err());
        assert!(pts_text(&[("0".into(), [f64::NAN, 0.0])]).is_err());
    }
}
