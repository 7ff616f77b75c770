//! From the detector's raw outputs to a few faces: anchor decoding, then weighted non-max
//! suppression.
//!
//! Decoding follows `mediapipe/calculators/tensor/tensors_to_detections_calculator.cc`
//! (`DecodeBoxes`, `ProcessCPU`, `ConvertToDetections`) with the options of
//! `modules/face_detection/face_detection.pbtxt` and `face_detection_short_range.pbtxt`:
//! `num_coords: 16`, `box_coord_offset: 0`, `keypoint_coord_offset: 4`, `num_keypoints: 6`,
//! `reverse_output_order: true` (so boxes are x, y, w, h and keypoints x, y), scales 128,
//! `sigmoid_score: true`, `score_clipping_thresh: 100`, `min_score_thresh: 0.5`. Suppression
//! follows `calculators/util/non_max_suppression_calculator.cc` (`WeightedNonMaxSuppression`)
//! with `min_suppression_threshold: 0.3`, `overlap_type: INTERSECTION_OVER_UNION`.

use super::anchors::Anchor;
use super::{BBox, Detection};
use crate::Result;

/// Anchors (and output rows) of the short-range detector.
pub const NUM_BOXES: usize = 896;
/// Values per output row: box (4) + six keypoints × (x, y).
pub const NUM_COORDS: usize = 16;
/// Keypoints per detection.
pub const NUM_KEYPOINTS: usize = 6;
/// Where the keypoints start in a row.
const KEYPOINT_OFFSET: usize = 4;
/// The net regresses offsets in input pixels; dividing by the input size (x, y, w and h scales
/// alike) makes them fractions of an anchor (whose size is 1 with fixed anchors).
pub const BOX_SCALE: f32 = 128.0;
/// Logits are clipped to ±this before the sigmoid.
pub const SCORE_CLIPPING_THRESH: f32 = 100.0;
/// Detections scoring below this are dropped before suppression.
pub const MIN_SCORE_THRESH: f32 = 0.5;
/// Boxes overlapping the best remaining one by more than this IoU are merged into it.
pub const MIN_SUPPRESSION_THRESHOLD: f32 = 0.3;

/// The logistic function. NaN stays NaN.
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// The detector's score for a raw logit: clipped to ±[`SCORE_CLIPPING_THRESH`], then a sigmoid.
pub fn score(logit: f32) -> f32 {
    // `clamp` keeps NaN as NaN, as MediaPipe's two comparisons do.
    sigmoid(logit.clamp(-SCORE_CLIPPING_THRESH, SCORE_CLIPPING_THRESH))
}

/// Decodes the detector's regressors (1 × 896 × 16, flattened) and logits (1 × 896 × 1) against
/// `anchors` into the detections scoring at least `min_score` (MediaPipe's is
/// [`MIN_SCORE_THRESH`]), in anchor order, with coordinates normalised to the detector's input.
///
/// Like MediaPipe, a box whose decoded width or height is negative or NaN is dropped. Unlike it,
/// a NaN logit is dropped too (MediaPipe's `score < threshold` test lets NaN through), and so is
/// a detection with a non-finite keypoint: nothing downstream can use one.
pub fn decode(
    regressors: &[f32],
    logits: &[f32],
    anchors: &[Anchor],
    min_score: f32,
) -> Result<Vec<Detection>> {
    let n = anchors.len();
    if regressors.len() != n * NUM_COORDS || logits.len() != n {
        crate::bail!(
            "face detector outputs: expected {n}×{NUM_COORDS} regressors and {n} logits for {n} \
             anchors, got {} and {}",
            regressors.len(),
            logits.len()
        );
    }
    let mut out = Vec::new();
    for (i, a) in anchors.iter().enumerate() {
        let s = score(logits[i]);
        if s.is_nan() || s < min_score {
            continue;
        }
        let r = &regressors[i * NUM_COORDS..(i + 1) * NUM_COORDS];
        // Offsets are in input pixels relative to the anchor centre; sizes in input pixels.
        let xc = r[0] / BOX_SCALE * a.w + a.x_center;
        let yc = r[1] / BOX_SCALE * a.h + a.y_center;
        let w = r[2] / BOX_SCALE * a.w;
        let h = r[3] / BOX_SCALE * a.h;
        if !(w >= 0.0 && h >= 0.0) {
            continue;
        }
        let bbox = BBox {
            xmin: xc - w / 2.0,
            ymin: yc - h / 2.0,
            xmax: xc + w / 2.0,
            ymax: yc + h / 2.0,
        };
        let mut keypoints = [[0.0; 2]; NUM_KEYPOINTS];
        for (k, kp) in keypoints.iter_mut().enumerate() {
            let o = KEYPOINT_OFFSET + 2 * k;
            *kp = [
                r[o] / BOX_SCALE * a.w + a.x_center,
                r[o + 1] / BOX_SCALE * a.h + a.y_center,
            ];
        }
        if !bbox.is_finite() || keypoints.iter().flatten().any(|v| !v.is_finite()) {
            continue;
        }
        out.push(Detection {
            score: s,
            bbox,
            keypoints,
        });
    }
    Ok(out)
}

/// Intersection over union of two boxes; 0 when they do not overlap or both are empty
/// (MediaPipe's `OverlapSimilarity` with `INTERSECTION_OVER_UNION`).
pub fn iou(a: &BBox, b: &BBox) -> f32 {
    let w = a.xmax.min(b.xmax) - a.xmin.max(b.xmin);
    let h = a.ymax.min(b.ymax) - a.ymin.max(b.ymin);
    if !(w > 0.0 && h > 0.0) {
        return 0.0;
    }
    let inter = w * h;
    let union = a.area() + b.area() - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// MediaPipe's weighted non-max suppression: take the best-scoring remaining detection, gather
/// every remaining detection overlapping it by more than `threshold` IoU (it included), and
/// output their score-weighted average box and keypoints with the best one's score; repeat on
/// the rest. Output is by decreasing score.
///
/// Averaging rather than keeping only the winner is what makes the short-range detector's
/// boxes steady: neighbouring anchors all fire on a face, each slightly off.
///
/// Two departures, both for inputs MediaPipe never expects: detections with a non-finite score
/// are dropped, and the best detection always joins its own group (MediaPipe tests its IoU with
/// itself, which is 0 for an empty box, and then stops, dropping every detection after it).
pub fn weighted_nms(detections: &[Detection], threshold: f32) -> Vec<Detection> {
    let mut remaining: Vec<&Detection> =
        detections.iter().filter(|d| d.score.is_finite()).collect();
    // Stable, so ties keep their anchor order (MediaPipe's std::sort leaves ties unspecified).
    remaining.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut out = Vec::new();
    while let Some((&best, rest)) = remaining.split_first() {
        let (mut group, others): (Vec<&Detection>, Vec<&Detection>) = rest
            .iter()
            .partition(|d| iou(&d.bbox, &best.bbox) > threshold);
        group.push(best);
        out.push(weighted_average(best, &group));
        remaining = others;
    }
    out
}

/// `best` with its box and keypoints replaced by the score-weighted average over `group`.
fn weighted_average(best: &Detection, group: &[&Detection]) -> Detection {
    let total: f32 = group.iter().map(|d| d.score).sum();
    if group.len() == 1 || total.is_nan() || total <= 0.0 {
        // Alone (kept exactly, not re-rounded through the weights), or only zero scores: no
        // meaningful weights, keep the winner.
        return *best;
    }
    let mut b = [0.0f32; 4];
    let mut kps = [[0.0f32; 2]; NUM_KEYPOINTS];
    for d in group {
        let w = d.score;
        b[0] += d.bbox.xmin * w;
        b[1] += d.bbox.ymin * w;
        b[2] += d.bbox.xmax * w;
        b[3] += d.bbox.ymax * w;
        for (acc, kp) in kps.iter_mut().zip(&d.keypoints) {
            acc[0] += kp[0] * w;
            acc[1] += kp[1] * w;
        }
    }
    for kp in &mut kps {
        kp[0] /= total;
        kp[1] /= total;
    }
    Detection {
        score: best.score,
        bbox: BBox {
            xmin: b[0] / total,
            ymin: b[1] / total,
            xmax: b[2] / total,
            ymax: b[3] / total,
        },
        keypoints: kps,
    }
}

#[cfg(test)]
mod tests {
    use super::super::anchors::short_range_anchors;
    use super::*;

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-5
    }

    /// Raw outputs where every anchor scores far below the threshold.
    fn quiet() -> (Vec<f32>, Vec<f32>) {
        (vec![0.0; NUM_BOXES * NUM_COORDS], vec![-10.0; NUM_BOXES])
    }

    #[test]
    fn a_single_strong_anchor_decodes_to_its_box() {
        let anchors = short_range_anchors();
        let (mut reg, mut logits) = quiet();
        let k = 600; // on the 8 × 8 map: cell 14 → (x 6, y 1), centre (6.5/8, 1.5/8)
        let (ax, ay) = (anchors[k].x_center, anchors[k].y_center);
        assert!(close(ax, 6.5 / 8.0) && close(ay, 1.5 / 8.0));
        let r = &mut reg[k * NUM_COORDS..(k + 1) * NUM_COORDS];
        r[..4].copy_from_slice(&[12.8, -6.4, 32.0, 64.0]); // x, y offsets; w, h in input px
        for j in 0..NUM_KEYPOINTS {
            r[4 + 2 * j] = j as f32; // keypoint j at (j, -j) px from the anchor centre
            r[5 + 2 * j] = -(j as f32);
        }
        logits[k] = 3.0;
        let d = decode(&reg, &logits, &anchors, MIN_SCORE_THRESH).unwrap();
        assert_eq!(d.len(), 1);
        let d = d[0];
        assert!(close(d.score, sigmoid(3.0)));
        let (xc, yc) = (ax + 0.1, ay - 0.05);
        assert!(close(d.bbox.xmin, xc - 0.125) && close(d.bbox.xmax, xc + 0.125));
        assert!(close(d.bbox.ymin, yc - 0.25) && close(d.bbox.ymax, yc + 0.25));
        for (j, kp) in d.keypoints.iter().enumerate() {
            assert!(close(kp[0], ax + j as f32 / 128.0), "{j}: {kp:?}");
            assert!(close(kp[1], ay - j as f32 / 128.0), "{j}: {kp:?}");
        }
    }

    #[test]
    fn scores_are_clipped_and_thresholded_and_bad_rows_dropped() {
        let anchors = short_range_anchors();
        let (mut reg, mut logits) = quiet();
        for k in [0, 1, 2, 3] {
            reg[k * NUM_COORDS + 2] = 10.0;
            reg[k * NUM_COORDS + 3] = 10.0;
        }
        logits[0] = 1e6; // clipped to 100: sigmoid is 1
        logits[1] = -0.01; // just below 0.5
        logits[2] = f32::NAN;
        logits[3] = 5.0;
        reg[3 * NUM_COORDS + 2] = -1.0; // negative width
        logits[4] = 5.0;
        reg[4 * NUM_COORDS + 7] = f32::INFINITY; // a keypoint at infinity
        let d = decode(&reg, &logits, &anchors, MIN_SCORE_THRESH).unwrap();
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!(d[0].score, 1.0);
        assert!(close(score(-1e6), sigmoid(-100.0)));
        // Wrong shapes are errors, not panics.
        assert!(decode(&reg[1..], &logits, &anchors, 0.5).is_err());
        assert!(decode(&reg, &logits[1..], &anchors, 0.5).is_err());
        assert!(decode(&[], &[], &[], 0.5).unwrap().is_empty());
    }

    fn det(score: f32, xmin: f32, ymin: f32, side: f32) -> Detection {
        Detection {
            score,
            bbox: BBox {
                xmin,
                ymin,
                xmax: xmin + side,
                ymax: ymin + side,
            },
            keypoints: [[xmin + side / 2.0, ymin + side / 2.0]; 6],
        }
    }

    #[test]
    fn overlapping_detections_merge_with_score_weights() {
        let a = det(0.9, 0.10, 0.10, 0.4);
        let b = det(0.6, 0.15, 0.12, 0.4); // IoU ≈ 0.69 with a
        let far = det(0.7, 0.70, 0.70, 0.2);
        assert!(iou(&a.bbox, &b.bbox) > MIN_SUPPRESSION_THRESHOLD);
        assert_eq!(iou(&a.bbox, &far.bbox), 0.0);
        let out = weighted_nms(&[b, far, a], MIN_SUPPRESSION_THRESHOLD);
        assert_eq!(out.len(), 2);
        let m = out[0];
        assert_eq!(m.score, 0.9);
        let avg = |x: f32, y: f32| (0.9 * x + 0.6 * y) / 1.5;
        assert!(close(m.bbox.xmin, avg(0.10, 0.15)));
        assert!(close(m.bbox.ymin, avg(0.10, 0.12)));
        assert!(close(m.bbox.xmax, avg(0.50, 0.55)));
        assert!(close(m.bbox.ymax, avg(0.50, 0.52)));
        assert!(close(m.keypoints[3][0], avg(0.30, 0.35)));
        // The distant one stays apart and unchanged.
        assert_eq!(out[1], far);
    }

    #[test]
    fn boxes_just_under_the_threshold_stay_apart() {
        // Unit squares shifted by s overlap with IoU (1 - s) / (1 + s): 0.3 at s = 7/13.
        let a = det(0.9, 0.0, 0.0, 1.0);
        let b = det(0.8, 0.55, 0.0, 1.0);
        assert!(iou(&a.bbox, &b.bbox) < 0.3);
        assert_eq!(weighted_nms(&[a, b], 0.3), vec![a, b]);
        let c = det(0.8, 0.5, 0.0, 1.0);
        assert!(iou(&a.bbox, &c.bbox) > 0.3);
        assert_eq!(weighted_nms(&[a, c], 0.3).len(), 1);
    }

    #[test]
    fn odd_inputs_do_not_break_suppression() {
        assert!(weighted_nms(&[], 0.3).is_empty());
        let empty_box = det(0.9, 0.2, 0.2, 0.0);
        let nan = det(f32::NAN, 0.2, 0.2, 0.3);
        let ok = det(0.8, 0.6, 0.6, 0.3);
        // MediaPipe would stop after the empty box; we keep going.
        assert_eq!(
            weighted_nms(&[empty_box, nan, ok], 0.3),
            vec![empty_box, ok]
        );
        let zero = det(0.0, 0.1, 0.1, 0.3);
        assert_eq!(weighted_nms(&[zero, zero], 0.3), vec![zero]);
    }
}
