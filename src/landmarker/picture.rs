//! `STEM.png` of `facemorph landmarks`: the photo with what the landmarker found drawn on it.

use super::pipeline::Face;
use image::{Rgb, RgbImage};

fn put(img: &mut RgbImage, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && x < img.width() as i64 && y < img.height() as i64 {
        img.put_pixel(x as u32, y as u32, Rgb(c));
    }
}

/// The pixel under a continuous photo point.
fn pixel(p: [f64; 2]) -> (i64, i64) {
    let clamp = |v: f64| v.floor().clamp(-1e9, 1e9) as i64;
    (clamp(p[0]), clamp(p[1]))
}

/// The photo with the face's box (yellow), its 468 points (green dots) and the 68 (red crosses),
/// as PNG bytes. Marks scale with the photo.
pub(super) fn picture(
    photo: &RgbImage,
    face: &Face,
    ibug: Option<&[(String, [f64; 2])]>,
) -> image::ImageResult<Vec<u8>> {
    let mut img = photo.clone();
    let (w, h) = (img.width() as i64, img.height() as i64);
    let s = (w.max(h) / 400).max(1);
    let b = &face.detection.bbox;
    let (x0, y0) = pixel([b.xmin as f64, b.ymin as f64]);
    let (x1, y1) = pixel([b.xmax as f64, b.ymax as f64]);
    let yellow = [255, 220, 0];
    for t in 0..s {
        for x in x0.max(-1)..=x1.min(w) {
            put(&mut img, x, y0 + t, yellow);
            put(&mut img, x, y1 - t, yellow);
        }
        for y in y0.max(-1)..=y1.min(h) {
            put(&mut img, x0 + t, y, yellow);
            put(&mut img, x1 - t, y, yellow);
        }
    }
    let dot = s / 2;
    for p in &face.points {
        let (cx, cy) = pixel([p[0] as f64, p[1] as f64]);
        for dy in -dot..=dot {
            for dx in -dot..=dot {
                put(&mut img, cx + dx, cy + dy, [0, 230, 0]);
            }
        }
    }
    let r = 2 * s + 1;
    for (_, p) in ibug.unwrap_or_default() {
        let (cx, cy) = pixel(*p);
        for d in -r..=r {
            for t in 0..s {
                put(&mut img, cx + d, cy + t, [230, 0, 0]);
                put(&mut img, cx + t, cy + d, [230, 0, 0]);
            }
        }
    }
    let mut bytes = vec![];
    image::DynamicImage::ImageRgb8(img).write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )?;
    Ok(bytes)
}
