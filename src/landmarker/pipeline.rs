//! Photo → faces with 468 points: MediaPipe's face detector, then its face-mesh net on each face's
//! rotated crop, run twice (the second crop from the first pass's points, as MediaPipe's tracking
//! does from frame to frame: the detector's box is coarse and its eye keypoints set the roll, and a
//! crop centred and levelled by 468 points puts the face where the net was trained to see it).

use super::detection::{self, MIN_SCORE_THRESH, MIN_SUPPRESSION_THRESHOLD};
use super::{anchors, roi, warp, Detection, Rect, FACE_PRESENCE_THRESHOLD, NUM_LANDMARKS};
use crate::error::Error;
use crate::tflite::{Model, Tensor};
use crate::Result;
use image::RgbImage;
use std::path::{Path, PathBuf};

/// The two networks' file names in the folder `scripts/fetch-landmarker` fills.
pub const DETECTOR_FILE: &str = "face_detection_short_range.tflite";
pub const MESH_FILE: &str = "face_landmark.tflite";

/// The folder the networks are read from unless told otherwise: `$FACEMORPH_NETS`, else the
/// checkout's `data/mediapipe` (where `scripts/fetch-landmarker` puts them).
pub fn default_dir() -> PathBuf {
    std::env::var_os("FACEMORPH_NETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("data/mediapipe"))
}

/// MediaPipe's face detector and face-mesh net, read once.
pub struct Nets {
    detector: Model,
    mesh: Model,
    anchors: Vec<anchors::Anchor>,
    /// Output indices: the detector's boxes and logits, the mesh net's points and presence.
    boxes: usize,
    logits: usize,
    points: usize,
    presence: usize,
    /// The files' SHA-256, from the bytes read.
    pub detector_sha256: String,
    pub mesh_sha256: String,
}

/// One face: the detector's box and keypoints, the crop the points came from, and the points.
#[derive(Clone, Debug, PartialEq)]
pub struct Face {
    /// Photo pixels.
    pub detection: Detection,
    /// The last pass's crop.
    pub rect: Rect,
    /// 468 × (x, y, z), photo pixels (z relative, scaled as x).
    pub points: Vec<[f32; 3]>,
    /// The face-mesh net's face presence (sigmoid) on its last pass.
    pub presence: f32,
}

impl Nets {
    /// Reads both networks from `dir`; a missing file names itself and the script that fetches it.
    pub fn load(dir: &Path) -> Result<Nets> {
        let read = |name: &str| {
            let path = dir.join(name);
            if !path.is_file() {
                return Err(Error::file(
                    &path,
                    "MediaPipe's face network is not there: run scripts/fetch-landmarker (or give \
                     the folder that holds it)",
                ));
            }
            let bytes = std::fs::read(&path).map_err(|e| Error::file(&path, e))?;
            Ok((
                Model::from_bytes(&bytes, &path)?,
                super::record::sha256(&bytes),
            ))
        };
        let ((detector, detector_sha256), (mesh, mesh_sha256)) =
            (read(DETECTOR_FILE)?, read(MESH_FILE)?);
        Ok(Nets {
            detector_sha256,
            mesh_sha256,
            boxes: output(&detector, detection::NUM_BOXES * detection::NUM_COORDS)?,
            logits: output(&detector, detection::NUM_BOXES)?,
            points: output(&mesh, 3 * NUM_LANDMARKS)?,
            presence: output(&mesh, 1)?,
            detector,
            mesh,
            anchors: anchors::short_range_anchors(),
        })
    }

    fn run(&self, m: &Model, data: Vec<f32>) -> Result<Vec<Tensor>> {
        let shape = m.inputs()[0].shape.clone();
        m.run(&[Tensor::new(shape, data)?])
    }

    /// The detector's faces in photo pixels, best first, after weighted suppression.
    pub fn detections(&self, photo: &RgbImage) -> Result<Vec<Detection>> {
        let (input, back) = warp::letterbox(photo)?;
        let out = self.run(&self.detector, input)?;
        let (boxes, logits) = (&out[self.boxes], &out[self.logits]);
        let found = detection::decode(&boxes.data, &logits.data, &self.anchors, MIN_SCORE_THRESH)?;
        Ok(detection::weighted_nms(&found, MIN_SUPPRESSION_THRESHOLD)
            .iter()
            .map(|d| back.detection_to_photo(d))
            .collect())
    }

    /// One pass of the face-mesh net on `rect`: the points in photo pixels and the presence.
    pub fn mesh_pass(&self, photo: &RgbImage, rect: &Rect) -> Result<(Vec<[f32; 3]>, f32)> {
        let (input, back) = warp::crop(photo, rect)?;
        let out = self.run(&self.mesh, input)?;
        let points = back.landmarks_to_photo(&out[self.points].data)?;
        let presence = super::face_presence(out[self.presence].data[0]);
        Ok((points, presence))
    }

    /// Every face in `photo` the detector finds and the mesh net confirms, largest box first.
    pub fn faces(&self, photo: &RgbImage) -> Result<Vec<Face>> {
        let mut faces = vec![];
        for detection in self.detections(photo)? {
            let rect = roi::rect_from_detection(&detection)?;
            let (first, presence) = self.mesh_pass(photo, &rect)?;
            if presence < FACE_PRESENCE_THRESHOLD {
                continue;
            }
            let refined = roi::rect_from_landmarks(&first)?;
            let (points, again) = self.mesh_pass(photo, &refined)?;
            // The refined crop can lose a face the first crop held (a box far off the
            // detector's): keep the pass the net is surer of.
            faces.push(if again >= presence {
                Face {
                    detection,
                    rect: refined,
                    points,
                    presence: again,
                }
            } else {
                Face {
                    detection,
                    rect,
                    points: first,
                    presence,
                }
            });
        }
        faces.sort_by(|a, b| b.detection.bbox.area().total_cmp(&a.detection.bbox.area()));
        Ok(faces)
    }
}

/// The index of `m`'s output with `len` values (the files name them differently across
/// MediaPipe's releases; their sizes are what the pipeline relies on).
fn output(m: &Model, len: usize) -> Result<usize> {
    m.outputs()
        .iter()
        .position(|p| p.shape.iter().product::<usize>() == len)
        .ok_or_else(|| {
            Error::file(
                m.path(),
                format!("has no output of {len} values: not the MediaPipe network expected"),
            )
        })
}
