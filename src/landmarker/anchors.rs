//! SSD anchors: the fixed grid of reference boxes the detector's 896 outputs are offsets from.
//!
//! Written from `mediapipe/calculators/tflite/ssd_anchors_calculator.cc` (`GenerateAnchors`, the
//! single-scale path; the multi-scale path is for other models and not needed here). The
//! short-range face detector's options are split over two graphs:
//! `modules/face_detection/face_detection.pbtxt` (the `SsdAnchorsCalculator` node) and
//! `modules/face_detection/face_detection_short_range.pbtxt` (sizes, layers, strides).
//!
//! Layers that share a stride share one feature map: their anchors are interleaved per cell (all
//! of one cell's anchors, then the next cell's), which is the order the net's outputs come in.
//! For the short-range model that gives a 16 × 16 map with 2 anchors per cell (stride 8, one
//! layer: its aspect ratio plus the interpolated one) and an 8 × 8 map with 6 per cell (stride 16,
//! three layers × 2): 512 + 384 = 896.

use crate::Result;

/// One reference box, normalised to the input image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Anchor {
    pub x_center: f32,
    pub y_center: f32,
    pub w: f32,
    pub h: f32,
}

/// The single-scale options of MediaPipe's `SsdAnchorsCalculatorOptions`.
#[derive(Clone, Debug, PartialEq)]
pub struct AnchorOptions {
    pub input_width: u32,
    pub input_height: u32,
    pub min_scale: f32,
    pub max_scale: f32,
    pub anchor_offset_x: f32,
    pub anchor_offset_y: f32,
    /// One stride per layer (`num_layers` is its length).
    pub strides: Vec<u32>,
    pub aspect_ratios: Vec<f32>,
    /// Adds one anchor per layer with this aspect ratio and a scale between this layer's and the
    /// next one's; 0 (or less) for none.
    pub interpolated_scale_aspect_ratio: f32,
    /// Every anchor 1 × 1 (the regressors then carry the whole size).
    pub fixed_anchor_size: bool,
    /// The first layer gets MediaPipe's predefined three anchors (ratios 1, 2, 0.5, scales 0.1,
    /// s, s) instead of `aspect_ratios`.
    pub reduce_boxes_in_lowest_layer: bool,
}

impl AnchorOptions {
    /// The short-range face detector's anchors (`face_detection.pbtxt` + `face_detection_short_range.pbtxt`).
    pub fn short_range() -> Self {
        AnchorOptions {
            input_width: super::DETECTOR_INPUT,
            input_height: super::DETECTOR_INPUT,
            min_scale: 0.1484375,
            max_scale: 0.75,
            anchor_offset_x: 0.5,
            anchor_offset_y: 0.5,
            strides: vec![8, 16, 16, 16],
            aspect_ratios: vec![1.0],
            interpolated_scale_aspect_ratio: 1.0,
            fixed_anchor_size: true,
            reduce_boxes_in_lowest_layer: false,
        }
    }
}

/// The anchor scale of layer `index` of `count`: evenly spaced from `min` to `max`
/// (MediaPipe's `CalculateScale`; a single layer takes the midpoint).
fn layer_scale(min: f32, max: f32, index: usize, count: usize) -> f32 {
    if count == 1 {
        (min + max) * 0.5
    } else {
        min + (max - min) * index as f32 / (count as f32 - 1.0)
    }
}

/// The anchors these options describe, in the order the net's outputs use.
pub fn ssd_anchors(o: &AnchorOptions) -> Result<Vec<Anchor>> {
    if o.strides.is_empty() {
        crate::bail!("SSD anchors need at least one layer (stride)");
    }
    if o.strides.contains(&0) || o.input_width == 0 || o.input_height == 0 {
        crate::bail!(
            "SSD anchors need positive strides and input size, got strides {:?} for {}x{}",
            o.strides,
            o.input_width,
            o.input_height
        );
    }
    let n = o.strides.len();
    let mut anchors = Vec::new();
    let mut layer = 0;
    while layer < n {
        // Consecutive layers with the same stride become one feature map; collect their
        // (scale, aspect ratio) pairs in layer order.
        let mut shapes: Vec<(f32, f32)> = Vec::new();
        let mut last = layer;
        while last < n && o.strides[last] == o.strides[layer] {
            let scale = layer_scale(o.min_scale, o.max_scale, last, n);
            if last == 0 && o.reduce_boxes_in_lowest_layer {
                shapes.extend([(0.1, 1.0), (scale, 2.0), (scale, 0.5)]);
            } else {
                shapes.extend(o.aspect_ratios.iter().map(|&r| (scale, r)));
                if o.interpolated_scale_aspect_ratio > 0.0 {
                    // The last layer interpolates towards scale 1.
                    let next = if last == n - 1 {
                        1.0
                    } else {
                        layer_scale(o.min_scale, o.max_scale, last + 1, n)
                    };
                    shapes.push(((scale * next).sqrt(), o.interpolated_scale_aspect_ratio));
                }
            }
            last += 1;
        }
        let stride = o.strides[layer] as f32;
        let rows = (o.input_height as f32 / stride).ceil() as usize;
        let cols = (o.input_width as f32 / stride).ceil() as usize;
        for y in 0..rows {
            for x in 0..cols {
                for &(scale, ratio) in &shapes {
                    let (w, h) = if o.fixed_anchor_size {
                        (1.0, 1.0)
                    } else {
                        let r = ratio.sqrt();
                        (scale * r, scale / r)
                    };
                    anchors.push(Anchor {
                        // Centres are spaced by the map's cell, not by the stride, exactly as
                        // MediaPipe does (the two agree when the stride divides the input).
                        x_center: (x as f32 + o.anchor_offset_x) / cols as f32,
                        y_center: (y as f32 + o.anchor_offset_y) / rows as f32,
                        w,
                        h,
                    });
                }
            }
        }
        layer = last;
    }
    Ok(anchors)
}

/// The 896 anchors of the short-range face detector.
pub fn short_range_anchors() -> Vec<Anchor> {
    // The options are constants this file checks in its tests; they cannot fail.
    ssd_anchors(&AnchorOptions::short_range()).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-6
    }

    #[test]
    fn short_range_has_896_anchors_on_two_grids() {
        let a = short_range_anchors();
        assert_eq!(a.len(), 896);
        assert_eq!(a.len(), super::super::detection::NUM_BOXES);
        // First: cell (0, 0) of the 16 × 16 map, twice (ratio 1 and the interpolated one).
        for k in 0..2 {
            assert!(close(a[k].x_center, 0.5 / 16.0) && close(a[k].y_center, 0.5 / 16.0));
        }
        assert!(close(a[2].x_center, 1.5 / 16.0) && close(a[2].y_center, 0.5 / 16.0));
        // The last of the 16 × 16 map, then the first of the 8 × 8 one (six per cell).
        assert!(close(a[511].x_center, 15.5 / 16.0) && close(a[511].y_center, 15.5 / 16.0));
        for k in 512..518 {
            assert!(close(a[k].x_center, 0.5 / 8.0) && close(a[k].y_center, 0.5 / 8.0));
        }
        assert!(close(a[518].x_center, 1.5 / 8.0));
        let last = a[895];
        assert!(close(last.x_center, 7.5 / 8.0) && close(last.y_center, 7.5 / 8.0));
        assert!(a.iter().all(|x| x.w == 1.0 && x.h == 1.0));
    }

    #[test]
    fn sizes_follow_the_scales_when_not_fixed() {
        let o = AnchorOptions {
            fixed_anchor_size: false,
            ..AnchorOptions::short_range()
        };
        let a = ssd_anchors(&o).unwrap();
        assert_eq!(a.len(), 896);
        // Layer 0 of 4: scale 0.1484375, then sqrt(s0 * s1) with s1 = 0.1484375 + 0.6015625 / 3.
        assert!(close(a[0].w, 0.1484375) && close(a[0].h, 0.1484375));
        let s1 = 0.1484375 + (0.75 - 0.1484375) / 3.0;
        assert!(close(a[1].w, (0.1484375f32 * s1).sqrt()));
        // The last layer interpolates towards 1: sqrt(0.75).
        assert!(close(a[895].w, 0.75f32.sqrt()));
    }

    #[test]
    fn bad_options_are_errors() {
        let mut o = AnchorOptions::short_range();
        o.strides.clear();
        assert!(ssd_anchors(&o).is_err());
        o.strides = vec![0];
        assert!(ssd_anchors(&o).is_err());
    }
}
