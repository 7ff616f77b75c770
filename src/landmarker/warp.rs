//! Photo → network input tensors, and the nets' outputs back to photo pixels.
//!
//! Follows MediaPipe's `ImageToTensorCalculator` (`mediapipe/calculators/tensor/`:
//! `image_to_tensor_utils.cc` for `GetRoi`, `PadRoi`, `GetRotatedSubRectToRectTransformMatrix`,
//! `GetValueRangeTransformation`, `GetBorderMode`; `image_to_tensor_converter_opencv.cc` for the
//! sampling: `cv::warpPerspective`, bilinear, onto the rectangle's corners) and, for the way
//! back, `calculators/util/detection_projection_calculator.cc`,
//! `calculators/tensor/tensors_to_landmarks_calculator.cc` and
//! `calculators/util/landmark_projection_calculator.cc`.
//!
//! A tensor always shows one rotated rectangle of the photo (the [`Warp`]'s `region`): its
//! normalised coordinates `(u, v) ∈ [0, 1]²` map to the point `(u − ½)·w, (v − ½)·h` of the
//! rectangle's own frame. Both directions use that one mapping, so a tensor pixel and the photo
//! point it was sampled from agree exactly.
//!
//! Departures from MediaPipe's CPU path, all below a pixel or a grey level:
//! - We sample at pixel centres in both images; OpenCV puts the rectangle's corners on the
//!   tensor's pixel *centres* `0` and `W` (one past the last), which shifts the sampling by
//!   ½ tensor pixel − ½ photo pixel.
//! - OpenCV interpolates the 8-bit photo into an 8-bit image before converting to floats, so its
//!   values are rounded to 1/255 of the range; ours are not.
//! - Like OpenCV's `INTER_LINEAR`, the sampling is plain bilinear: no smoothing when a large photo
//!   is shrunk into 128 × 128.

use image::RgbImage;

use super::{BBox, Detection, Rect, DETECTOR_INPUT, LANDMARKER_INPUT};
use crate::Result;

/// What a sample outside the photo reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Border {
    /// Black (0 before the value range is applied, so the range's minimum after).
    Zero,
    /// The nearest edge pixel.
    Replicate,
}

/// Where a tensor's pixels came from: the photo rectangle its `width` × `height` pixels cover.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Warp {
    pub region: Rect,
    pub width: u32,
    pub height: u32,
}

impl Warp {
    /// A tensor point, normalised to `[0, 1]²`, in photo pixels.
    pub fn normalised_to_photo(&self, uv: [f32; 2]) -> [f32; 2] {
        let [w, h] = self.region.size;
        self.region.to_photo((uv[0] - 0.5) * w, (uv[1] - 0.5) * h)
    }

    /// A photo point in the tensor's normalised coordinates (the inverse of
    /// [`Warp::normalised_to_photo`]; an empty region gives non-finite values).
    pub fn photo_to_normalised(&self, p: [f32; 2]) -> [f32; 2] {
        let [a, b] = self.region.from_photo(p);
        let [w, h] = self.region.size;
        [a / w + 0.5, b / h + 0.5]
    }

    /// A detection in the detector's normalised coordinates, in photo pixels: keypoints mapped,
    /// the box the smallest axis-aligned one around the mapped corners (as MediaPipe's
    /// `DetectionProjectionCalculator`; for the letterbox, which does not rotate, that is just
    /// the mapped box, as in `detection_letterbox_removal_calculator.cc`).
    pub fn detection_to_photo(&self, d: &Detection) -> Detection {
        let b = &d.bbox;
        let corners = [
            [b.xmin, b.ymin],
            [b.xmax, b.ymin],
            [b.xmax, b.ymax],
            [b.xmin, b.ymax],
        ]
        .map(|c| self.normalised_to_photo(c));
        let mut bbox = BBox {
            xmin: f32::INFINITY,
            ymin: f32::INFINITY,
            xmax: f32::NEG_INFINITY,
            ymax: f32::NEG_INFINITY,
        };
        for c in corners {
            bbox.xmin = bbox.xmin.min(c[0]);
            bbox.ymin = bbox.ymin.min(c[1]);
            bbox.xmax = bbox.xmax.max(c[0]);
            bbox.ymax = bbox.ymax.max(c[1]);
        }
        Detection {
            score: d.score,
            bbox,
            keypoints: d.keypoints.map(|k| self.normalised_to_photo(k)),
        }
    }

    /// The landmark net's raw output, `(x, y, z)` per landmark in tensor pixels, as photo pixels.
    ///
    /// x and y go through the tensor's rectangle; z, which the net gives in the same units as x,
    /// is scaled as x is (MediaPipe divides it by the input width in
    /// `TensorsToLandmarksCalculator`, then multiplies by the rectangle's width in
    /// `LandmarkProjectionCalculator`): z in photo pixels, smaller towards the camera (MediaPipe's
    /// convention; its origin is the net's, roughly the face's centre plane).
    pub fn landmarks_to_photo(&self, raw: &[f32]) -> Result<Vec<[f32; 3]>> {
        if raw.is_empty() || !raw.len().is_multiple_of(3) {
            crate::bail!(
                "face landmarks: expected (x, y, z) triples, got {} values",
                raw.len()
            );
        }
        if let Some(i) = raw.iter().position(|v| !v.is_finite()) {
            crate::bail!("face landmark {} has a non-finite coordinate", i / 3);
        }
        let (tw, th) = (self.width as f32, self.height as f32);
        Ok(raw
            .chunks_exact(3)
            .map(|l| {
                let p = self.normalised_to_photo([l[0] / tw, l[1] / th]);
                [p[0], p[1], l[2] / tw * self.region.size[0]]
            })
            .collect())
    }
}

/// `r` grown along one axis to the tensor's aspect ratio, centred (MediaPipe's `PadRoi`): what
/// `keep_aspect_ratio` letterboxes with.
pub fn pad_to_aspect(r: &Rect, width: u32, height: u32) -> Rect {
    let tensor_aspect = height as f32 / width as f32;
    let [w, h] = r.size;
    let size = if tensor_aspect > h / w {
        [w, w * tensor_aspect]
    } else {
        [h / tensor_aspect, h]
    };
    Rect { size, ..*r }
}

/// One channel value of `image` at continuous photo point `p`, bilinear.
fn sample(image: &RgbImage, p: [f32; 2], border: Border) -> [f32; 3] {
    let (w, h) = (image.width() as i64, image.height() as i64);
    // Pixel (i, j) has its centre at (i + ½, j + ½).
    let (qx, qy) = (p[0] - 0.5, p[1] - 0.5);
    let (x0, y0) = (qx.floor(), qy.floor());
    let (fx, fy) = (qx - x0, qy - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    let mut out = [0.0f32; 3];
    for (dy, wy) in [(0, 1.0 - fy), (1, fy)] {
        for (dx, wx) in [(0, 1.0 - fx), (1, fx)] {
            let (mut x, mut y) = (x0 + dx, y0 + dy);
            let inside = (0..w).contains(&x) && (0..h).contains(&y);
            if !inside {
                match border {
                    Border::Zero => continue,
                    Border::Replicate => {
                        x = x.clamp(0, w - 1);
                        y = y.clamp(0, h - 1);
                    }
                }
            }
            let px = image.get_pixel(x as u32, y as u32).0;
            let weight = wx * wy;
            for c in 0..3 {
                out[c] += weight * px[c] as f32;
            }
        }
    }
    out
}

/// The `region` of `image` resampled into a `width` × `height` tensor, NHWC (1 × H × W × 3,
/// RGB), pixel values 0…255 mapped linearly onto `range`.
pub fn warp_to_tensor(
    image: &RgbImage,
    region: &Rect,
    width: u32,
    height: u32,
    range: (f32, f32),
    border: Border,
) -> Result<Vec<f32>> {
    if image.width() == 0 || image.height() == 0 {
        crate::bail!(
            "cannot cut a network input from an empty {}x{} image",
            image.width(),
            image.height()
        );
    }
    if width == 0 || height == 0 {
        crate::bail!("network input size {width}x{height} is empty");
    }
    // MediaPipe's `ValidateRoi`.
    if !(region.is_finite() && region.size[0] > 0.0 && region.size[1] > 0.0) {
        crate::bail!("face region {region:?} is not a finite rectangle of positive size");
    }
    let (lo, hi) = range;
    if !(lo.is_finite() && hi.is_finite()) || lo >= hi {
        crate::bail!("value range [{lo}, {hi}] is empty");
    }
    let scale = (hi - lo) / 255.0;
    let warp = Warp {
        region: *region,
        width,
        height,
    };
    let mut out = Vec::with_capacity((width * height * 3) as usize);
    for j in 0..height {
        for i in 0..width {
            let uv = [
                (i as f32 + 0.5) / width as f32,
                (j as f32 + 0.5) / height as f32,
            ];
            let rgb = sample(image, warp.normalised_to_photo(uv), border);
            out.extend(rgb.iter().map(|v| v * scale + lo));
        }
    }
    Ok(out)
}

/// The whole photo, letterboxed into the detector's 128 × 128 input: aspect ratio kept, padding
/// black, values in [-1, 1] (`face_detection.pbtxt`: `keep_aspect_ratio: true`,
/// `output_tensor_float_range {min: -1 max: 1}`, `border_mode: BORDER_ZERO`, so the padding
/// reads -1). The [`Warp`] maps the detector's outputs back to photo pixels.
pub fn letterbox(image: &RgbImage) -> Result<(Vec<f32>, Warp)> {
    let (w, h) = (image.width() as f32, image.height() as f32);
    if w == 0.0 || h == 0.0 {
        crate::bail!("cannot detect faces in an empty {w}x{h} image");
    }
    let (n, border) = (DETECTOR_INPUT, Border::Zero);
    // No region of interest given: the whole image (MediaPipe's `GetRoi`).
    let whole = Rect {
        centre: [w / 2.0, h / 2.0],
        size: [w, h],
        rotation: 0.0,
    };
    let region = pad_to_aspect(&whole, n, n);
    let tensor = warp_to_tensor(image, &region, n, n, (-1.0, 1.0), border)?;
    Ok((
        tensor,
        Warp {
            region,
            width: n,
            height: n,
        },
    ))
}

/// The rotated face rectangle, cut into the landmark net's 192 × 192 input: stretched to the
/// square (no letterbox; the rectangles of [`super::roi`] are square anyway), bilinear, values
/// in [0, 1], edges replicated (`face_landmark_cpu.pbtxt` leaves `border_mode` unset, which
/// `GetBorderMode` turns into `kReplicate`).
pub fn crop(image: &RgbImage, rect: &Rect) -> Result<(Vec<f32>, Warp)> {
    let n = LANDMARKER_INPUT;
    let tensor = warp_to_tensor(image, rect, n, n, (0.0, 1.0), Border::Replicate)?;
    Ok((
        tensor,
        Warp {
            region: *rect,
            width: n,
            height: n,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    /// A photo whose red and green channels are each pixel's column and row.
    fn coordinates(w: u32, h: u32) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| Rgb([x as u8, y as u8, 7]))
    }

    fn at(t: &[f32], width: u32, i: u32, j: u32) -> [f32; 3] {
        let k = ((j * width + i) * 3) as usize;
        [t[k], t[k + 1], t[k + 2]]
    }

    #[test]
    fn a_non_square_photo_is_letterboxed_with_black_bars() {
        let photo = RgbImage::from_pixel(200, 100, Rgb([255, 0, 51]));
        let (t, warp) = letterbox(&photo).unwrap();
        assert_eq!(t.len(), 128 * 128 * 3);
        assert_eq!(warp.region.size, [200.0, 200.0]);
        // 100 rows of 200 scale to 64 of 128, centred: rows 32..96 show the photo.
        for j in 0..128 {
            let expected = if (32..96).contains(&j) {
                [1.0, -1.0, 51.0 / 255.0 * 2.0 - 1.0]
            } else {
                [-1.0; 3]
            };
            for i in [0, 64, 127] {
                let v = at(&t, 128, i, j);
                for c in 0..3 {
                    assert!((v[c] - expected[c]).abs() < 1e-5, "({i}, {j}): {v:?}");
                }
            }
        }
    }

    #[test]
    fn letterboxed_pixels_come_from_where_the_inverse_map_says() {
        let photo = coordinates(200, 100);
        let (t, warp) = letterbox(&photo).unwrap();
        for j in 32..96 {
            for i in 0..128 {
                let v = at(&t, 128, i, j);
                // Undo the [-1, 1] range: the pixel's (column, row) index, interpolated.
                let (x, y) = ((v[0] + 1.0) / 2.0 * 255.0, (v[1] + 1.0) / 2.0 * 255.0);
                let uv = [(i as f32 + 0.5) / 128.0, (j as f32 + 0.5) / 128.0];
                let p = warp.normalised_to_photo(uv);
                assert!((x + 0.5 - p[0]).abs() < 0.01, "({i}, {j}): {x} vs {p:?}");
                assert!((y + 0.5 - p[1]).abs() < 0.01, "({i}, {j}): {y} vs {p:?}");
            }
        }
        // Detections come back to photo pixels: the tensor centre is the photo centre, and the
        // top of the picture sits a quarter down the tensor.
        let d = Detection {
            score: 0.8,
            bbox: BBox {
                xmin: 0.0,
                ymin: 0.25,
                xmax: 1.0,
                ymax: 0.75,
            },
            keypoints: [[0.5, 0.5]; 6],
        };
        let p = warp.detection_to_photo(&d);
        assert_eq!(p.score, 0.8);
        let b = p.bbox;
        for (got, want) in [
            (b.xmin, 0.0),
            (b.ymin, 0.0),
            (b.xmax, 200.0),
            (b.ymax, 100.0),
        ] {
            assert!((got - want).abs() < 1e-3, "{b:?}");
        }
        assert!(
            (p.keypoints[2][0] - 100.0).abs() < 1e-3 && (p.keypoints[2][1] - 50.0).abs() < 1e-3
        );
    }

    #[test]
    fn a_rotated_crop_samples_the_right_colours() {
        // Quadrants: red top-left, green top-right, blue bottom-left, white bottom-right.
        let photo = RgbImage::from_fn(100, 100, |x, y| match (x < 50, y < 50) {
            (true, true) => Rgb([255, 0, 0]),
            (false, true) => Rgb([0, 255, 0]),
            (true, false) => Rgb([0, 0, 255]),
            (false, false) => Rgb([255, 255, 255]),
        });
        let rect = Rect {
            centre: [50.0, 50.0],
            size: [80.0, 80.0],
            rotation: std::f32::consts::FRAC_PI_2, // a quarter turn clockwise
        };
        let (t, _) = crop(&photo, &rect).unwrap();
        assert_eq!(t.len(), 192 * 192 * 3);
        // The crop's top runs down the photo's right side, its left side along the photo's top.
        for ((i, j), want) in [
            ((10, 10), [0.0, 1.0, 0.0]),   // top-left: the photo's top-right, green
            ((181, 10), [1.0, 1.0, 1.0]),  // top-right: bottom-right, white
            ((10, 181), [1.0, 0.0, 0.0]),  // bottom-left: top-left, red
            ((181, 181), [0.0, 0.0, 1.0]), // bottom-right: bottom-left, blue
        ] {
            let v = at(&t, 192, i, j);
            for c in 0..3 {
                assert!(
                    (v[c] - want[c]).abs() < 1e-5,
                    "({i}, {j}): {v:?} vs {want:?}"
                );
            }
        }
    }

    #[test]
    fn a_bright_dot_maps_back_through_the_landmark_projection() {
        let mut photo = RgbImage::new(256, 192);
        photo.put_pixel(120, 80, Rgb([255, 255, 255]));
        let rect = Rect {
            centre: [128.0, 96.0],
            size: [64.0, 64.0],
            rotation: 30f32.to_radians(),
        };
        let (t, warp) = crop(&photo, &rect).unwrap();
        let (mut best, mut at_best) = (-1.0, (0, 0));
        for j in 0..192 {
            for i in 0..192 {
                let v = at(&t, 192, i, j)[0];
                if v > best {
                    (best, at_best) = (v, (i, j));
                }
            }
        }
        assert!(best > 0.5, "the dot shows: {best}");
        // The brightest tensor pixel, read as a landmark at its centre, lands on the dot.
        let (i, j) = at_best;
        let lm = warp
            .landmarks_to_photo(&[i as f32 + 0.5, j as f32 + 0.5, 0.0])
            .unwrap();
        let (dx, dy) = (lm[0][0] - 120.5, lm[0][1] - 80.5);
        assert!((dx * dx + dy * dy).sqrt() < 0.5, "{lm:?}");
        // And a coordinate-coded photo agrees everywhere inside it.
        let (t, warp) = crop(&coordinates(256, 192), &rect).unwrap();
        for (i, j) in [(0, 0), (191, 0), (0, 191), (191, 191), (96, 96), (40, 150)] {
            let v = at(&t, 192, i, j);
            let p = warp.normalised_to_photo([(i as f32 + 0.5) / 192.0, (j as f32 + 0.5) / 192.0]);
            assert!(
                (v[0] * 255.0 + 0.5 - p[0]).abs() < 0.01,
                "({i}, {j}) {v:?} {p:?}"
            );
            assert!(
                (v[1] * 255.0 + 0.5 - p[1]).abs() < 0.01,
                "({i}, {j}) {v:?} {p:?}"
            );
        }
    }

    #[test]
    fn landmarks_map_through_the_rectangle_with_z_scaled_like_x() {
        let rect = Rect {
            centre: [300.0, 200.0],
            size: [96.0, 96.0],
            rotation: std::f32::consts::FRAC_PI_2,
        };
        let warp = Warp {
            region: rect,
            width: 192,
            height: 192,
        };
        let lm = warp
            .landmarks_to_photo(&[96.0, 96.0, 0.0, 192.0, 96.0, -192.0, 96.0, 0.0, 19.2])
            .unwrap();
        let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-3);
        assert!(close(lm[0], [300.0, 200.0, 0.0]), "{lm:?}");
        // The crop's right edge is the photo's downward direction after a quarter turn.
        assert!(close(lm[1], [300.0, 248.0, -96.0]), "{lm:?}");
        // The crop's top edge is towards the photo's right.
        assert!(close(lm[2], [348.0, 200.0, 9.6]), "{lm:?}");
        let q = warp.photo_to_normalised(warp.normalised_to_photo([0.2, 0.9]));
        assert!((q[0] - 0.2).abs() < 1e-5 && (q[1] - 0.9).abs() < 1e-5);
    }

    #[test]
    fn the_landmark_crop_replicates_edges() {
        let photo = RgbImage::from_pixel(50, 50, Rgb([204, 102, 51]));
        let rect = Rect {
            centre: [0.0, 0.0],
            size: [100.0, 100.0],
            rotation: 0.3,
        };
        let (t, _) = crop(&photo, &rect).unwrap();
        for px in t.chunks_exact(3) {
            assert!(
                (px[0] - 0.8).abs() < 1e-5 && (px[1] - 0.4).abs() < 1e-5,
                "{px:?}"
            );
        }
    }

    #[test]
    fn odd_inputs_are_errors_not_panics() {
        let rect = Rect {
            centre: [5.0, 5.0],
            size: [10.0, 10.0],
            rotation: 0.0,
        };
        assert!(letterbox(&RgbImage::new(0, 0)).is_err());
        assert!(letterbox(&RgbImage::new(0, 10)).is_err());
        assert!(crop(&RgbImage::new(0, 0), &rect).is_err());
        let photo = RgbImage::new(10, 10);
        for bad in [
            Rect {
                size: [0.0, 10.0],
                ..rect
            },
            Rect {
                centre: [f32::NAN, 0.0],
                ..rect
            },
            Rect {
                rotation: f32::INFINITY,
                ..rect
            },
        ] {
            assert!(crop(&photo, &bad).is_err(), "{bad:?}");
        }
        assert!(warp_to_tensor(&photo, &rect, 4, 4, (1.0, 1.0), Border::Zero).is_err());
        assert!(warp_to_tensor(&photo, &rect, 0, 4, (0.0, 1.0), Border::Zero).is_err());
        let (_, warp) = crop(&photo, &rect).unwrap();
        assert!(warp.landmarks_to_photo(&[]).is_err());
        assert!(warp.landmarks_to_photo(&[1.0, 2.0]).is_err());
        assert!(warp.landmarks_to_photo(&[1.0, f32::NAN, 0.0]).is_err());
        // A one-pixel photo still letterboxes.
        let (t, _) = letterbox(&RgbImage::from_pixel(1, 1, Rgb([255, 255, 255]))).unwrap();
        assert!(t.iter().all(|v| v.is_finite()));
    }
}
