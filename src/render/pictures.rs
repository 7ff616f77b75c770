//! Pictures for people: a target beside its registration coloured by distance, with a colour bar.

use super::colormap::heat;
use super::preview::{draw_label, render, View, BACKGROUND};
use crate::error::{Error, Result};
use crate::mesh::TriangleMesh;
use image::RgbImage;

/// PNG bytes: target (grey) | registration (heat map of `distances`, 0 … 2 mm) and a colour bar.
pub fn comparison_png(
    target: &TriangleMesh,
    registered: &TriangleMesh,
    distances: &[f64],
) -> Result<Vec<u8>> {
    let size = 480;
    let max = 2.0;
    let colours: Vec<[f32; 3]> = distances.iter().map(|&d| heat(d, max)).collect();
    let left = render(
        &target.positions,
        &target.triangles,
        None,
        size,
        &View::default(),
    );
    let right = render(
        &registered.positions,
        &registered.triangles,
        Some(&colours),
        size,
        &View::default(),
    );
    let bar_h = 40;
    let mut img = RgbImage::from_pixel(2 * size, size + bar_h, image::Rgb(BACKGROUND));
    image::imageops::overlay(&mut img, &left, 0, 0);
    image::imageops::overlay(&mut img, &right, size as i64, 0);
    draw_label(&mut img, 4, 4, size, "target");
    draw_label(&mut img, size + 4, 4, size, "registration");
    for x in 0..2 * size {
        let c = heat(max * x as f64 / (2 * size - 1) as f64, max);
        for y in size + 4..size + 18 {
            img.put_pixel(x, y, image::Rgb(c.map(|v| (v * 255.0) as u8)));
        }
    }
    draw_label(&mut img, 4, size + 22, 160, "0 mm");
    draw_label(&mut img, 2 * size - 40, size + 22, 160, "2 mm");
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| Error::msg(format!("PNG encoding failed: {e}")))?;
    Ok(out.into_inner())
}
