//! The rotated face rectangle the landmark net looks at, from a detection or from the previous
//! pass's landmarks.
//!
//! Both follow the same two MediaPipe steps:
//! `mediapipe/calculators/util/detections_to_rects_calculator.cc` (the box's centre and size; a
//! rotation that turns the line between two points to a target angle) and
//! `mediapipe/calculators/util/rect_transformation_calculator.cc` (shift, square, scale). The
//! options come from `modules/face_landmark/face_detection_front_detection_to_roi.pbtxt` (from a
//! detection: keypoints 0 → 1, the eyes) and `face_landmark_landmarks_to_roi.pbtxt` (from
//! landmarks: 33 → 263, the outer eye corners, around the box of all landmarks); both use target
//! angle 0, `scale_x: 1.5`, `scale_y: 1.5`, `square_long: true`, no shift.
//!
//! Note that the box is the axis-aligned one around the detection or the landmarks, measured in
//! the photo's axes, and the rectangle then takes that size in its own rotated axes: MediaPipe
//! does so, and the 1.5 margin was tuned with it.

use super::{normalize_radians, BBox, Detection, Rect};
use crate::Result;

/// Keypoints of a detection whose connecting line the rectangle levels: the person's right eye
/// (pbtxt comment: "Left eye", i.e. on the photo's left) and left eye.
pub const DETECTION_EYES: (usize, usize) = (0, 1);
/// Landmarks whose connecting line the rectangle levels when tracking: the outer corners of the
/// two eyes ("Left side of left eye", "Right side of right eye").
pub const LANDMARK_EYES: (usize, usize) = (33, 263);
/// The eye line's angle in the rectangle: level.
pub const TARGET_ANGLE: f32 = 0.0;
/// Growth of the face box so it covers the whole face (both `*_to_roi.pbtxt`).
pub const ROI_SCALE: f32 = 1.5;

/// MediaPipe's `RectTransformationCalculatorOptions` (the options the face graphs use).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RectTransform {
    pub scale_x: f32,
    pub scale_y: f32,
    /// Shifts in units of the rectangle's width / height, along its own axes.
    pub shift_x: f32,
    pub shift_y: f32,
    /// Make the rectangle square on its longer side before scaling.
    pub square_long: bool,
}

impl RectTransform {
    /// The face graphs' transform: 1.5 × 1.5, square on the long side, no shift.
    pub const FACE: RectTransform = RectTransform {
        scale_x: ROI_SCALE,
        scale_y: ROI_SCALE,
        shift_x: 0.0,
        shift_y: 0.0,
        square_long: true,
    };

    /// `r` shifted, squared and scaled (MediaPipe's `TransformRect`, in pixels).
    pub fn apply(&self, r: &Rect) -> Rect {
        let [w, h] = r.size;
        // The shift is along the rectangle's own axes.
        let centre = r.to_photo(w * self.shift_x, h * self.shift_y);
        let [w, h] = if self.square_long {
            [w.max(h); 2]
        } else {
            [w, h]
        };
        Rect {
            centre,
            size: [w * self.scale_x, h * self.scale_y],
            rotation: r.rotation,
        }
    }
}

/// The rotation that brings the line from `start` to `end` (photo pixels, y down) to
/// `target` (MediaPipe's `ComputeRotation`): the line's clockwise angle on screen, minus the
/// target, wrapped into [-π, π). Coinciding points give `-target` (atan2(0, 0) = 0).
pub fn rotation_from_line(start: [f32; 2], end: [f32; 2], target: f32) -> f32 {
    // MediaPipe writes `target - atan2(-(y1 - y0), x1 - x0)`: the minus turns the image's
    // downward y into the usual counter-clockwise angle, and subtracting that from the target
    // is the clockwise rotation that undoes it.
    normalize_radians(target - (-(end[1] - start[1])).atan2(end[0] - start[0]))
}

/// The unscaled rectangle: the box's centre and size, rotated so `start → end` is at `target`.
fn rect_from_box(b: &BBox, start: [f32; 2], end: [f32; 2], target: f32) -> Rect {
    Rect {
        centre: [(b.xmin + b.xmax) / 2.0, (b.ymin + b.ymax) / 2.0],
        size: [b.width(), b.height()],
        rotation: rotation_from_line(start, end, target),
    }
}

/// The landmark net's rectangle for a detection in photo pixels
/// (`face_detection_front_detection_to_roi.pbtxt`).
pub fn rect_from_detection(d: &Detection) -> Result<Rect> {
    if !d.bbox.is_finite() || d.keypoints.iter().flatten().any(|v| !v.is_finite()) {
        crate::bail!("face detection has a non-finite box or keypoint: {d:?}");
    }
    let (s, e) = DETECTION_EYES;
    let r = rect_from_box(&d.bbox, d.keypoints[s], d.keypoints[e], TARGET_ANGLE);
    Ok(RectTransform::FACE.apply(&r))
}

/// The next pass's rectangle from landmarks in photo pixels (x, y, z; z unused): the box around
/// all of them, levelled on landmarks 33 and 263 (`face_landmark_landmarks_to_roi.pbtxt`).
/// Any list long enough to hold landmark 263 works (468 points, or 478 with irises).
pub fn rect_from_landmarks(landmarks: &[[f32; 3]]) -> Result<Rect> {
    let (s, e) = LANDMARK_EYES;
    if landmarks.len() <= e {
        crate::bail!(
            "face landmarks: need at least {} points to find the eye corners {s} and {e}, got {}",
            e + 1,
            landmarks.len()
        );
    }
    if landmarks
        .iter()
        .any(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        crate::bail!("face landmarks hold a non-finite position");
    }
    let mut b = BBox {
        xmin: f32::INFINITY,
        ymin: f32::INFINITY,
        xmax: f32::NEG_INFINITY,
        ymax: f32::NEG_INFINITY,
    };
    for p in landmarks {
        b.xmin = b.xmin.min(p[0]);
        b.ymin = b.ymin.min(p[1]);
        b.xmax = b.xmax.max(p[0]);
        b.ymax = b.ymax.max(p[1]);
    }
    let xy = |i: usize| [landmarks[i][0], landmarks[i][1]];
    let r = rect_from_box(&b, xy(s), xy(e), TARGET_ANGLE);
    Ok(RectTransform::FACE.apply(&r))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::PI;

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-4
    }

    /// A face detection centred at `c` whose eye line is turned `angle` clockwise on screen.
    fn face(c: [f32; 2], angle: f32) -> Detection {
        let turned = Rect {
            centre: c,
            size: [0.0; 2],
            rotation: angle,
        };
        let mut keypoints = [[0.0; 2]; 6];
        keypoints[0] = turned.to_photo(-20.0, -10.0); // the eye on the photo's left
        keypoints[1] = turned.to_photo(20.0, -10.0);
        for (k, p) in [(0.0, 10.0), (0.0, 25.0), (-45.0, 0.0), (45.0, 0.0)]
            .iter()
            .enumerate()
        {
            keypoints[2 + k] = turned.to_photo(p.0, p.1);
        }
        Detection {
            score: 0.9,
            bbox: BBox {
                xmin: c[0] - 50.0,
                ymin: c[1] - 40.0,
                xmax: c[0] + 50.0,
                ymax: c[1] + 40.0,
            },
            keypoints,
        }
    }

    #[test]
    fn an_upright_face_gets_a_square_one_and_a_half_times_its_box() {
        let r = rect_from_detection(&face([150.0, 140.0], 0.0)).unwrap();
        assert!(
            close(r.centre[0], 150.0) && close(r.centre[1], 140.0),
            "{r:?}"
        );
        assert!(close(r.size[0], 150.0) && close(r.size[1], 150.0), "{r:?}");
        assert!(close(r.rotation, 0.0));
    }

    #[test]
    fn a_rotated_face_gets_its_rotation_back() {
        for deg in [25.0f32, -40.0, 90.0, 170.0, -135.0] {
            let a = deg.to_radians();
            let r = rect_from_detection(&face([300.0, 200.0], a)).unwrap();
            assert!(close(r.rotation, a), "{deg}°: {}", r.rotation.to_degrees());
            // The eyes sit level in the rectangle's frame.
            let d = face([300.0, 200.0], a);
            let (e0, e1) = (r.from_photo(d.keypoints[0]), r.from_photo(d.keypoints[1]));
            assert!(
                close(e0[1], e1[1]) && e1[0] > e0[0],
                "{deg}°: {e0:?} {e1:?}"
            );
        }
        // Upside down wraps to -π.
        let r = rect_from_detection(&face([0.0, 0.0], PI)).unwrap();
        assert!(close(r.rotation, -PI), "{}", r.rotation);
    }

    #[test]
    fn the_transform_squares_scales_and_shifts_along_the_rect() {
        let r = Rect {
            centre: [10.0, 10.0],
            size: [4.0, 2.0],
            rotation: PI / 2.0,
        };
        let t = RectTransform {
            shift_x: 0.5,
            shift_y: 0.0,
            ..RectTransform::FACE
        };
        let o = t.apply(&r);
        // Shift of half the width along the rectangle's x, which points down the photo.
        assert!(
            close(o.centre[0], 10.0) && close(o.centre[1], 12.0),
            "{o:?}"
        );
        assert!(close(o.size[0], 6.0) && close(o.size[1], 6.0));
        assert_eq!(o.rotation, r.rotation);
    }

    #[test]
    fn landmarks_give_their_box_levelled_on_the_eye_corners() {
        let a = 30f32.to_radians();
        let turned = Rect {
            centre: [400.0, 300.0],
            size: [0.0; 2],
            rotation: a,
        };
        // 468 points on an ellipse in the face's frame, eye corners on its horizontal axis.
        let mut lm: Vec<[f32; 3]> = (0..468)
            .map(|i| {
                let t = i as f32 / 468.0 * 2.0 * PI;
                let p = turned.to_photo(60.0 * t.cos(), 80.0 * t.sin());
                [p[0], p[1], 0.0]
            })
            .collect();
        let p = turned.to_photo(-50.0, -5.0);
        lm[33] = [p[0], p[1], 1.0];
        let p = turned.to_photo(50.0, -5.0);
        lm[263] = [p[0], p[1], 1.0];
        let r = rect_from_landmarks(&lm).unwrap();
        assert!(close(r.rotation, a), "{}", r.rotation.to_degrees());
        let (xmin, xmax) = lm.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| {
            (lo.min(p[0]), hi.max(p[0]))
        });
        let (ymin, ymax) = lm.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| {
            (lo.min(p[1]), hi.max(p[1]))
        });
        let side = 1.5 * (xmax - xmin).max(ymax - ymin);
        assert!(close(r.size[0], side) && close(r.size[1], side), "{r:?}");
        assert!(close(r.centre[0], (xmin + xmax) / 2.0));
        assert!(close(r.centre[1], (ymin + ymax) / 2.0));
    }

    #[test]
    fn odd_inputs_are_errors() {
        let mut d = face([0.0, 0.0], 0.0);
        d.keypoints[1][0] = f32::NAN;
        assert!(rect_from_detection(&d).is_err());
        assert!(rect_from_landmarks(&[[0.0; 3]; 100]).is_err());
        assert!(rect_from_landmarks(&[]).is_err());
        let mut lm = vec![[1.0f32; 3]; 468];
        lm[7][1] = f32::INFINITY;
        assert!(rect_from_landmarks(&lm).is_err());
        // Coinciding eye corners are odd but defined: rotation 0, a degenerate (zero) box.
        let r = rect_from_landmarks(&[[5.0, 5.0, 0.0]; 468]).unwrap();
        assert_eq!((r.rotation, r.size), (0.0, [0.0, 0.0]));
    }
}
