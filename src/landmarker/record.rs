//! What `facemorph landmarks` writes per face (`STEM.json`) and how it names the files it read and
//! wrote: by size and SHA-256, so that `--resume` knows its own outputs from a user's.

use crate::error::Result;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::Path;

/// A file by its size and SHA-256.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Sum {
    pub bytes: u64,
    pub sha256: String,
}

pub(super) fn sum_bytes(data: &[u8]) -> Sum {
    Sum {
        bytes: data.len() as u64,
        sha256: Sha256::digest(data)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect(),
    }
}

pub(super) fn sum_file(path: &Path) -> Result<Sum> {
    let (bytes, sha256) = crate::output::result::sha256_file(path)?;
    Ok(Sum { bytes, sha256 })
}

/// Bytes' SHA-256 in hex.
pub fn sha256(data: &[u8]) -> String {
    sum_bytes(data).sha256
}

/// An input file by name and SHA-256.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Input {
    pub file: String,
    pub sha256: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectionRecord {
    /// The detector's score (a sigmoid, in (0, 1)).
    pub score: f32,
    /// [xmin, ymin, xmax, ymax].
    #[serde(rename = "box")]
    pub bbox: [f32; 4],
    /// Right eye, left eye, nose tip, mouth centre, right ear tragion, left ear tragion.
    pub keypoints: [[f32; 2]; 6],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RectRecord {
    pub centre: [f32; 2],
    pub size: [f32; 2],
    /// Clockwise on screen, radians.
    pub rotation: f32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IbugPoint {
    pub id: String,
    /// Continuous photo pixels, like `points` (the `.pts` file adds 0.5).
    pub point: [f64; 2],
}

/// `STEM.json`: one face of one photo.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Record {
    pub kind: String,
    pub facemorph: String,
    /// False while a run writes this face's files (a record left so was cut short).
    pub complete: bool,
    /// The stem the outputs are named by.
    pub name: String,
    /// The photo as given.
    pub photo: String,
    /// Width and height after the EXIF orientation.
    pub photo_size: [u32; 2],
    /// The EXIF orientation that was applied.
    pub exif_orientation: String,
    pub coordinates: String,
    /// This face's rank (1 = largest box), and how many faces this photo's outputs hold.
    pub face: usize,
    pub faces: usize,
    /// How many faces the landmarker found in the photo.
    pub faces_found: usize,
    pub detection: DetectionRecord,
    /// The face-mesh net's face presence (sigmoid) on its last pass.
    pub presence: f32,
    /// The crop the points came from.
    pub rect: RectRecord,
    /// 468 × [x, y, z]: z is relative depth, scaled like x.
    pub points: Vec<[f32; 3]>,
    /// The 68 iBUG landmarks, with `--mapping`.
    pub ibug: Option<Vec<IbugPoint>>,
    pub nets: Vec<Input>,
    pub mapping: Option<Input>,
    /// What shapes this output, for `--resume`: inputs by SHA-256 and the settings.
    pub recipe: BTreeMap<String, String>,
    /// The other files of this face, by size and SHA-256.
    pub files: BTreeMap<String, Sum>,
}

pub(super) const COORDINATES: &str =
    "photo pixels, continuous: pixel (i, j) covers [i, i+1] x [j, j+1], \
     so the first pixel's centre is (0.5, 0.5); y down. The .pts file is 1-based (300-W): \
     x + 0.5, y + 0.5";
