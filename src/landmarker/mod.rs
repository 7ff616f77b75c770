//! The face detector and 468-point landmarker around MediaPipe's two networks: everything but the
//! networks themselves (those run in our own TFLite interpreter, which this module does not know).
//!
//! # The pipeline, step by step, and the MediaPipe graph each step follows
//! Paths are in github.com/google-ai-edge/mediapipe (read at commit 85c0cdc, August 2026).
//!
//! 1. **Letterbox the photo** into the detector's 128 × 128 input, keeping its aspect ratio, values
//!    in [-1, 1], padding black (-1): [`warp::letterbox`]. Follows the `ImageToTensorCalculator`
//!    node of `modules/face_detection/face_detection.pbtxt` (`keep_aspect_ratio: true`,
//!    `output_tensor_float_range {min: -1 max: 1}`, `border_mode: BORDER_ZERO`) and
//!    `calculators/tensor/image_to_tensor_utils.cc` (`PadRoi`, the sub-rect matrix).
//! 2. **Run the short-range detector** (not here): it gives regressors 1 × 896 × 16 and logits
//!    1 × 896 × 1.
//! 3. **Decode** them against the SSD anchors ([`anchors::short_range_anchors`], from the
//!    `SsdAnchorsCalculator` options of `face_detection.pbtxt` with the sizes and strides of
//!    `face_detection_short_range.pbtxt`; algorithm of `calculators/tflite/ssd_anchors_calculator.cc`)
//!    into boxes with six keypoints ([`detection::decode`], following
//!    `calculators/tensor/tensors_to_detections_calculator.cc` with the options of
//!    `face_detection.pbtxt`).
//! 4. **Weighted non-max suppression** ([`detection::weighted_nms`], following
//!    `calculators/util/non_max_suppression_calculator.cc`, `algorithm: WEIGHTED`,
//!    `INTERSECTION_OVER_UNION`, threshold 0.3).
//! 5. **Map the detections back to photo pixels** through the letterbox's transform
//!    ([`warp::Warp::detection_to_photo`]; MediaPipe's `DetectionProjectionCalculator`, equivalent
//!    to the older `detection_letterbox_removal_calculator.cc` for an unrotated letterbox).
//! 6. **The face rectangle** for the landmark net from a detection: rotated so the eyes (keypoints
//!    0 and 1) are level, 1.5 × the box, square on its long side ([`roi::rect_from_detection`],
//!    `modules/face_landmark/face_detection_front_detection_to_roi.pbtxt`,
//!    `calculators/util/detections_to_rects_calculator.cc`,
//!    `calculators/util/rect_transformation_calculator.cc`).
//! 7. **Crop that rotated rectangle** into the landmark net's 192 × 192 input, bilinear, values in
//!    [0, 1], edges replicated ([`warp::crop`], the `ImageToTensorCalculator` of
//!    `modules/face_landmark/face_landmark_cpu.pbtxt`, whose `border_mode` is unset, which
//!    `image_to_tensor_utils.cc`'s `GetBorderMode` reads as `kReplicate`).
//! 8. **Run the landmark net** (not here): 468 × (x, y, z) in crop pixels and one face-presence
//!    logit ([`face_presence`]: sigmoid, kept when ≥ [`FACE_PRESENCE_THRESHOLD`]).
//! 9. **Map the landmarks back** to photo pixels, z scaled like x ([`warp::Warp::landmarks_to_photo`],
//!    `calculators/tensor/tensors_to_landmarks_calculator.cc` then
//!    `calculators/util/landmark_projection_calculator.cc`).
//! 10. **Track**: the next frame's rectangle comes from these landmarks instead of a new detection
//!     ([`roi::rect_from_landmarks`], `modules/face_landmark/face_landmark_landmarks_to_roi.pbtxt`:
//!     the box around all landmarks, rotation from landmarks 33 and 263, 1.5 ×, square).
//!
//! # Coordinates
//! Photo pixels are continuous: the photo covers `[0, width] × [0, height]`, pixel `(i, j)` has its
//! centre at `(i + 0.5, j + 0.5)`, y points down. A [`Rect`]'s rotation is clockwise as seen on the
//! screen (MediaPipe's `rect.proto`: "Rotation angle is clockwise in radians"): its own x axis
//! points along `(cos r, sin r)` in the photo. The detector's outputs are normalised to its input
//! square (`[0, 1]²`) until [`warp::Warp::detection_to_photo`] maps them to photo pixels.
//!
//! MediaPipe keeps its rectangles normalised by the image size and converts at each step; we keep
//! them in pixels throughout, which gives the same rectangles (every MediaPipe step multiplies
//! the image size back in before it measures angles or squares a side) with fewer conversions.
//!
//! # Constants and where they come from
//! | constant | value | file |
//! | --- | --- | --- |
//! | [`DETECTOR_INPUT`] | 128 | `face_detection_short_range.pbtxt` `tensor_width/height` |
//! | anchors: layers, strides | 4; 8, 16, 16, 16 | `face_detection_short_range.pbtxt` |
//! | anchors: scales, offset, ratios | 0.1484375–0.75, 0.5, 1.0 (+ interpolated 1.0), fixed size | `face_detection.pbtxt` |
//! | [`detection::NUM_BOXES`] | 896 | `face_detection_short_range.pbtxt` `num_boxes` |
//! | [`detection::NUM_COORDS`], keypoints | 16, 6 × (x, y) from offset 4 | `face_detection.pbtxt` |
//! | [`detection::BOX_SCALE`] | 128 (x, y, w, h scales) | `face_detection_short_range.pbtxt` |
//! | [`detection::SCORE_CLIPPING_THRESH`] | 100 | `face_detection.pbtxt` |
//! | [`detection::MIN_SCORE_THRESH`] | 0.5 | `face_detection_short_range.pbtxt` |
//! | [`detection::MIN_SUPPRESSION_THRESHOLD`] | 0.3 (IoU) | `face_detection.pbtxt` |
//! | [`roi::DETECTION_EYES`] | keypoints 0, 1; target angle 0 | `face_detection_front_detection_to_roi.pbtxt` |
//! | [`roi::LANDMARK_EYES`] | landmarks 33, 263; target angle 0 | `face_landmark_landmarks_to_roi.pbtxt` |
//! | [`roi::ROI_SCALE`] | 1.5 (x and y), square long side, no shift | both `*_to_roi.pbtxt` |
//! | [`LANDMARKER_INPUT`] | 192 | `face_landmark_cpu.pbtxt`, `tensors_to_face_landmarks.pbtxt` |
//! | [`NUM_LANDMARKS`] | 468 | `tensors_to_face_landmarks.pbtxt` |
//! | [`FACE_PRESENCE_THRESHOLD`] | 0.5 after a sigmoid | `face_landmark_cpu.pbtxt` |

pub mod anchors;
pub mod batch;
pub mod detection;
pub mod mapping;
mod picture;
pub mod pipeline;
pub mod record;
pub mod roi;
pub mod warp;

/// Side of the short-range detector's square input, in pixels.
pub const DETECTOR_INPUT: u32 = 128;
/// Side of the landmark net's square input, in pixels.
pub const LANDMARKER_INPUT: u32 = 192;
/// Landmarks the face-mesh net gives (the attention variant adds 10 iris points; not used here).
pub const NUM_LANDMARKS: usize = 468;
/// A landmark pass counts as a face when the sigmoid of its face-flag logit reaches this.
pub const FACE_PRESENCE_THRESHOLD: f32 = 0.5;

/// An axis-aligned box: `min` is the top-left corner, `max` the bottom-right one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BBox {
    pub xmin: f32,
    pub ymin: f32,
    pub xmax: f32,
    pub ymax: f32,
}

impl BBox {
    pub fn width(&self) -> f32 {
        self.xmax - self.xmin
    }
    pub fn height(&self) -> f32 {
        self.ymax - self.ymin
    }
    /// Zero for an empty or inverted box, never negative.
    pub fn area(&self) -> f32 {
        self.width().max(0.0) * self.height().max(0.0)
    }
    pub fn is_finite(&self) -> bool {
        [self.xmin, self.ymin, self.xmax, self.ymax]
            .iter()
            .all(|v| v.is_finite())
    }
}

/// One face the detector found.
///
/// Straight from [`detection::decode`] its coordinates are normalised to the detector's input
/// square; after [`warp::Warp::detection_to_photo`] they are photo pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Detection {
    /// The sigmoid of the net's logit, in (0, 1).
    pub score: f32,
    pub bbox: BBox,
    /// (x, y) of the six keypoints, in MediaPipe's order: the person's right eye (on the photo's
    /// left for an unmirrored photo), left eye, nose tip, mouth centre, right ear tragion, left
    /// ear tragion (`mediapipe/python/solutions/face_detection.py`, `FaceKeyPoint`).
    pub keypoints: [[f32; 2]; 6],
}

/// A rotated rectangle of the photo, in photo pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// Centre (x, y).
    pub centre: [f32; 2],
    /// (width, height) along the rectangle's own axes.
    pub size: [f32; 2],
    /// Clockwise on screen, radians (the rectangles of [`roi`] keep it in [-π, π)).
    pub rotation: f32,
}

impl Rect {
    /// The photo point at `(a, b)` in the rectangle's own frame, relative to its centre (so
    /// `(±w/2, ±h/2)` are its corners).
    pub fn to_photo(&self, a: f32, b: f32) -> [f32; 2] {
        let (s, c) = self.rotation.sin_cos();
        [
            self.centre[0] + c * a - s * b,
            self.centre[1] + s * a + c * b,
        ]
    }
    /// The inverse of [`Rect::to_photo`].
    pub fn from_photo(&self, p: [f32; 2]) -> [f32; 2] {
        let (s, c) = self.rotation.sin_cos();
        let (dx, dy) = (p[0] - self.centre[0], p[1] - self.centre[1]);
        [c * dx + s * dy, -s * dx + c * dy]
    }
    pub fn is_finite(&self) -> bool {
        self.centre
            .iter()
            .chain(&self.size)
            .chain([&self.rotation])
            .all(|v| v.is_finite())
    }
}

/// The landmark net's face-presence score: the sigmoid of its face-flag logit
/// (`TensorsToFloatsCalculator`, `activation: SIGMOID` in `face_landmark_cpu.pbtxt`). NaN stays
/// NaN, which is below every threshold.
pub fn face_presence(logit: f32) -> f32 {
    detection::sigmoid(logit)
}

/// Wraps an angle into [-π, π), as MediaPipe's `NormalizeRadians` does.
pub(crate) fn normalize_radians(angle: f32) -> f32 {
    use std::f32::consts::PI;
    angle - 2.0 * PI * ((angle + PI) / (2.0 * PI)).floor()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::PI;

    #[test]
    fn rect_frames_round_trip_and_rotate_clockwise() {
        let r = Rect {
            centre: [10.0, 20.0],
            size: [4.0, 2.0],
            rotation: PI / 2.0,
        };
        // A quarter turn clockwise on screen (y down) takes the rectangle's +x to the photo's +y.
        let p = r.to_photo(1.0, 0.0);
        assert!(
            (p[0] - 10.0).abs() < 1e-5 && (p[1] - 21.0).abs() < 1e-5,
            "{p:?}"
        );
        let q = r.from_photo(r.to_photo(0.3, -0.7));
        assert!(
            (q[0] - 0.3).abs() < 1e-5 && (q[1] + 0.7).abs() < 1e-5,
            "{q:?}"
        );
    }

    #[test]
    fn radians_wrap_into_minus_pi_to_pi() {
        assert!((normalize_radians(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-5);
        assert!((normalize_radians(-PI / 4.0) + PI / 4.0).abs() < 1e-6);
        assert!((normalize_radians(PI) + PI).abs() < 1e-5);
        assert!(normalize_radians(f32::NAN).is_nan());
    }

    #[test]
    fn face_presence_is_a_sigmoid_with_mediapipes_threshold() {
        assert!((face_presence(0.0) - 0.5).abs() < 1e-7);
        assert!(face_presence(0.0) >= FACE_PRESENCE_THRESHOLD);
        assert!(face_presence(-0.1) < FACE_PRESENCE_THRESHOLD);
        assert!(face_presence(f32::NAN).is_nan());
    }
}
