//! A fit's landmarks when the photo has no landmark file: the built-in landmarker's faces
//! (`landmarker::pipeline`), each face's 468 points turned into the model's iBUG-68 landmarks by
//! the model's landmark mapping (`landmarker::mapping`).
//!
//! The mapping is the model's own measurement (`facemorph landmark-mapping`): given, found beside
//! the model as `STEM.landmark-mapping.json`, or measured here when there is neither (about 15 s,
//! once per batch). A mapping beside the model that was measured on another model file is not
//! used: its points would be another model's vertices.

use super::face::FitModel;
use crate::error::{Error, Result};
use crate::landmarker::mapping::Mapping;
use crate::landmarker::pipeline::{self, Nets};
use crate::landmarker::record::sha256;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Renderings the on-the-fly mapping is measured from (as `facemorph landmark-mapping`'s default).
pub const RENDERINGS: usize = 200;

/// Where a fit's landmarks came from (`fit.json`'s `details.landmarks_from`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LandmarkSource {
    /// A landmark file, as given.
    File { path: String },
    /// The built-in landmarker.
    Detector {
        /// 1-based, largest box first, of `faces` the photo shows.
        face: usize,
        faces: usize,
        /// The detector's score and the face-mesh net's face presence, both in (0, 1).
        score: f32,
        presence: f32,
        /// The detector's box in photo pixels: x min, y min, x max, y max.
        #[serde(rename = "box")]
        bbox: [f32; 4],
        detector_sha256: String,
        mesh_sha256: String,
        /// The mapping file, or "measured" when it was measured for this run.
        mapping: String,
        /// The mapping's SHA-256 (of its JSON as written).
        mapping_sha256: String,
    },
}

impl LandmarkSource {
    /// What a fit's report says of detected landmarks (`n` of them); None for a file.
    pub fn summary(&self, n: usize) -> Option<String> {
        match self {
            LandmarkSource::Detector {
                face, faces, score, ..
            } => Some(format!(
                "{n} landmarks detected (face {face} of {faces}, score {score:.2})"
            )),
            LandmarkSource::File { .. } => None,
        }
    }
}

/// One detected face's landmarks in photo pixels: iBUG ids "0"–"67" and the dense points
/// `mp:i` ([`fit_landmarks`]).
pub struct Face {
    pub landmarks: Vec<(String, [f64; 2])>,
    pub source: LandmarkSource,
}

/// The networks and the model's mapping, read (or measured) once for a batch.
pub struct Detector {
    nets: Nets,
    pub mapping: Arc<Mapping>,
    mapping_name: String,
    mapping_sha256: String,
}

/// Where a model's mapping is looked for when none is given: `DIR/STEM.landmark-mapping.json`.
pub fn beside(model: &Path) -> PathBuf {
    let stem = model.file_stem().unwrap_or_default().to_string_lossy();
    model.with_file_name(format!("{stem}.landmark-mapping.json"))
}

impl Detector {
    /// The networks from `nets` (else [`pipeline::default_dir`]) and the mapping from `mapping`,
    /// else beside the model, else measured on `model` (saying so on stderr).
    pub fn load(
        nets: Option<&Path>,
        mapping: Option<&Path>,
        model: &FitModel,
        model_path: &Path,
        model_sha256: &str,
    ) -> Result<Detector> {
        let dir = nets
            .map(Path::to_path_buf)
            .unwrap_or_else(pipeline::default_dir);
        let loaded = Nets::load(&dir)?;
        let (mapping, name) = match mapping {
            Some(p) => {
                let m = Mapping::read(p)?;
                if let Some(why) = m.other_model(model_sha256) {
                    return Err(Error::file(
                        p,
                        format!("{why}: not {}'s mapping", model_path.display()),
                    ));
                }
                (m, p.display().to_string())
            }
            None => {
                let p = beside(model_path);
                let found = p.is_file().then(|| Mapping::read(&p));
                match found {
                    Some(Ok(m)) if m.other_model(model_sha256).is_none() => {
                        (m, p.display().to_string())
                    }
                    other => {
                        if let Some(why) = match other {
                            Some(Ok(m)) => m.other_model(model_sha256),
                            Some(Err(e)) => Some(e.to_string()),
                            None => None,
                        } {
                            eprintln!("warning: {}: not used ({why})", p.display());
                        }
                        eprintln!(
                            "note: measuring {}'s landmark mapping ({RENDERINGS} renderings, ~15 s); \
                             `facemorph landmark-mapping --model {0} -o {}` saves it for next time",
                            model_path.display(),
                            p.display()
                        );
                        let o = super::dense_mapping::Options {
                            renderings: RENDERINGS,
                            ..Default::default()
                        };
                        let (mut m, _) = super::dense_mapping::measure(
                            model,
                            &model_path.display().to_string(),
                            &loaded,
                            &o,
                        )?;
                        m.model_sha256 = Some(model_sha256.to_string());
                        (m, "measured".to_string())
                    }
                }
            }
        };
        if mapping.ibug.len() < 5 {
            return Err(Error::file(
                model_path,
                format!(
                    "has {} iBUG-68 landmarks (ids 0–67) in its mapping: detected landmarks need \
                     them; give the photo's landmarks with --landmarks",
                    mapping.ibug.len()
                ),
            ));
        }
        let mapping_sha256 = sha256(mapping.to_json().as_bytes());
        Ok(Detector {
            nets: loaded,
            mapping: Arc::new(mapping),
            mapping_name: name,
            mapping_sha256,
        })
    }

    /// What every detected fit's recipe shares: the networks and the mapping by contents.
    pub fn recipe(&self) -> String {
        format!(
            "detector sha256:{}, mesh sha256:{}, mapping sha256:{}",
            self.nets.detector_sha256, self.nets.mesh_sha256, self.mapping_sha256
        )
    }

    /// The faces of `photo` (read from `path`), largest first; none is an empty list.
    pub fn faces(&self, photo: &image::RgbImage, path: &Path) -> Result<Vec<Face>> {
        let faces = crate::landmarker::batch::detect(&self.nets, photo, path)?;
        let n = faces.len();
        Ok(faces
            .into_iter()
            .enumerate()
            .map(|(k, f)| {
                let b = f.detection.bbox;
                Face {
                    landmarks: fit_landmarks(&self.mapping, &f.points, photo.dimensions()),
                    source: LandmarkSource::Detector {
                        face: k + 1,
                        faces: n,
                        score: f.detection.score,
                        presence: f.presence,
                        bbox: [b.xmin, b.ymin, b.xmax, b.ymax],
                        detector_sha256: self.nets.detector_sha256.clone(),
                        mesh_sha256: self.nets.mesh_sha256.clone(),
                        mapping: self.mapping_name.clone(),
                        mapping_sha256: self.mapping_sha256.clone(),
                    },
                }
            })
            .collect())
    }
}

/// What a fit takes from one face's 468 points: the 68 iBUG landmarks the mapping makes of them,
/// and the points themselves (`mp:i`, each as uncertain as its spread says; fitted with
/// `Options::dense` set to the mapping). Those outside the `(width, height)` photo are left out:
/// the net places points beyond its crop, and so beyond the photo's edge.
pub fn fit_landmarks(
    mapping: &Mapping,
    points: &[[f32; 3]],
    (w, h): (u32, u32),
) -> Vec<(String, [f64; 2])> {
    let mut out = mapping.ibug(points);
    out.extend(super::dense_landmarks::landmarks(points, mapping));
    out.retain(|(_, p)| p[0] >= 0.0 && p[1] >= 0.0 && p[0] <= w as f64 && p[1] <= h as f64);
    out
}
