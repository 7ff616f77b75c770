//! Photos as the pipeline sees them: upright 8-bit RGB.
//!
//! [`read`] decodes a PNG or JPEG (the format from the file's bytes, not its name), turns it the
//! way its EXIF orientation says (a phone's portrait JPEG is stored sideways with orientation 6:
//! without this the landmarker would look for a face lying on its side, and a fit would fit a
//! rotated photo), and makes every colour type RGB: grey is copied into the three channels, 16-bit
//! values are rounded to 8 bits, and alpha is composited over white.
//!
//! Why white: a transparent photo is almost always a cut-out portrait (background removed) or a
//! picture meant to be shown on a page, and viewers, browsers and documents show those on white;
//! so the face looks as its owner saw it, against a plain light background like an ID photo's.
//! Black would instead merge with the black padding that the detector's letterbox adds around the
//! photo and with dark hair. Dropping alpha without compositing is ruled out: fully transparent
//! pixels may hold any colour at all (often black, sometimes leftovers of an edited picture).

use crate::error::{Error, Result};
use image::{DynamicImage, ImageDecoder as _, RgbImage};
use std::path::Path;

/// The photo at `path`, upright (EXIF orientation applied), as 8-bit RGB (see the module's
/// documentation for grey and alpha). Errors are one line naming the file: missing or unreadable,
/// not an image this build decodes (PNG, JPEG), a corrupt or truncated image.
pub fn read(path: &Path) -> Result<RgbImage> {
    Ok(read_oriented(path)?.0)
}

/// [`read`], with the EXIF orientation that was applied (`NoTransforms` when the file has none).
pub fn read_oriented(path: &Path) -> Result<(RgbImage, image::metadata::Orientation)> {
    let not_image = |e: image::ImageError| match e {
        image::ImageError::IoError(e) => Error::file(path, e),
        image::ImageError::Unsupported(_) => Error::file(
            path,
            format!("not an image facemorph reads (PNG or JPEG): {e}"),
        ),
        e => Error::file(path, format!("not a readable image: {e}")),
    };
    if std::fs::metadata(path).is_ok_and(|m| m.is_dir()) {
        return Err(Error::file(path, "is a folder, not a photo"));
    }
    // The format from the bytes alone: a text file named `.png` is no image, not a broken PNG.
    let file = std::fs::File::open(path).map_err(|e| Error::file(path, e))?;
    let reader = image::ImageReader::new(std::io::BufReader::new(file))
        .with_guessed_format()
        .map_err(|e| Error::file(path, e))?;
    if reader.format().is_none() {
        return Err(Error::file(
            path,
            "not an image facemorph reads: its first bytes are neither PNG nor JPEG",
        ));
    }
    let mut decoder = reader.into_decoder().map_err(not_image)?;
    // A malformed EXIF block is no reason to refuse the pixels: it reads as no orientation.
    let orientation = decoder
        .orientation()
        .unwrap_or(image::metadata::Orientation::NoTransforms);
    let mut img = DynamicImage::from_decoder(decoder).map_err(not_image)?;
    img.apply_orientation(orientation);
    Ok((to_rgb(&img), orientation))
}

/// `img` as 8-bit RGB: grey copied into all three channels, alpha composited over white.
pub fn to_rgb(img: &DynamicImage) -> RgbImage {
    if !img.color().has_alpha() {
        return img.to_rgb8();
    }
    let rgba = img.to_rgba8();
    let mut out = RgbImage::new(rgba.width(), rgba.height());
    for (o, p) in out.pixels_mut().zip(rgba.pixels()) {
        let a = u32::from(p[3]);
        for c in 0..3 {
            // Rounded c·a/255 + 255·(1 − a/255).
            o[c] = ((u32::from(p[c]) * a + 255 * (255 - a) + 127) / 255) as u8;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{GrayImage, Luma, Rgba, RgbaImage};

    #[test]
    fn grey_and_alpha_become_rgb_over_white() {
        let g = DynamicImage::ImageLuma8(GrayImage::from_pixel(2, 1, Luma([40])));
        assert_eq!(to_rgb(&g).get_pixel(1, 0).0, [40, 40, 40]);
        let mut a = RgbaImage::new(3, 1);
        a.put_pixel(0, 0, Rgba([10, 20, 30, 255]));
        a.put_pixel(1, 0, Rgba([0, 0, 0, 0]));
        a.put_pixel(2, 0, Rgba([0, 0, 0, 128]));
        let rgb = to_rgb(&DynamicImage::ImageRgba8(a));
        assert_eq!(rgb.get_pixel(0, 0).0, [10, 20, 30]);
        assert_eq!(rgb.get_pixel(1, 0).0, [255, 255, 255]);
        assert_eq!(rgb.get_pixel(2, 0).0, [127, 127, 127]);
    }

    #[test]
    fn unreadable_files_are_one_line_naming_the_file() {
        let d = tempfile::tempdir().unwrap();
        let text = d.path().join("notes.png");
        std::fs::write(&text, "not a picture\n").unwrap();
        let e = read(&text).unwrap_err().to_string();
        assert!(
            e.starts_with(&text.display().to_string()) && e.contains("not an image"),
            "{e}"
        );
        let missing = d.path().join("gone.jpg");
        let e = read(&missing).unwrap_err().to_string();
        assert!(e.starts_with(&missing.display().to_string()), "{e}");
        let e = read(d.path()).unwrap_err().to_string();
        assert!(e.contains("is a folder"), "{e}");
        // A PNG cut short.
        let png = d.path().join("cut.png");
        let mut bytes = vec![];
        DynamicImage::ImageRgb8(RgbImage::from_pixel(64, 64, image::Rgb([9, 9, 9])))
            .write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )
            .unwrap();
        std::fs::write(&png, &bytes[..bytes.len() / 2]).unwrap();
        let e = read(&png).unwrap_err().to_string();
        assert!(
            e.starts_with(&png.display().to_string()) && !e.contains('\n'),
            "{e}"
        );
    }
}
