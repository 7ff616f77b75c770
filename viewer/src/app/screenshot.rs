//! Saving pictures: the 3D view (read back from the renderer) and the whole window (egui's
//! viewport screenshot, which arrives in a later frame).

use super::Viewer;
use egui::ColorImage;
use std::path::{Path, PathBuf};
use std::sync::Arc;

impl Viewer {
    /// Saves the current 3D view as PNG.
    pub fn save_view_png(&mut self, path: &Path) -> Result<(), String> {
        let img = self.view_image()?;
        img.save(path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        self.status = format!("saved the view to {}", path.display());
        Ok(())
    }

    /// A file name beside the working directory that does not exist yet.
    pub fn next_screenshot_path(&self, what: &str) -> PathBuf {
        let stem = self
            .doc
            .as_ref()
            .and_then(|d| {
                d.path()
                    .file_stem()
                    .map(|s| s.to_string_lossy().to_string())
            })
            .unwrap_or_else(|| "facemorph".into());
        (1..)
            .map(|i| PathBuf::from(format!("{stem}-{what}-{i}.png")))
            .find(|p| !p.exists())
            .expect("some free name")
    }

    /// Saves the view under the next free name; a failure goes to the status line.
    pub(super) fn save_view_shot(&mut self) {
        let p = self.next_screenshot_path("view");
        if let Err(e) = self.save_view_png(&p) {
            self.status = e;
        }
    }

    /// Asks egui for a picture of the window; the callback saves it and leaves the message
    /// for the next frame's status line.
    pub(super) fn request_window_screenshot(&mut self, ctx: &egui::Context) {
        let path = self.next_screenshot_path("window");
        let msg = self.pending_window_shot.clone();
        let ctx2 = ctx.clone();
        ctx.send_viewport_cmd(egui::ViewportCommand::Screenshot(
            egui::ScreenshotCallback::new(move |img: Arc<ColorImage>| {
                let [w, h] = img.size;
                let rgba: Vec<u8> = img.pixels.iter().flat_map(|c| c.to_array()).collect();
                let r = image::RgbaImage::from_raw(w as u32, h as u32, rgba)
                    .ok_or_else(|| "bad screenshot size".to_string())
                    .and_then(|i| i.save(&path).map_err(|e| e.to_string()));
                *msg.lock().unwrap() = Some(match r {
                    Ok(()) => format!("saved the window to {}", path.display()),
                    Err(e) => format!("window screenshot failed: {e}"),
                });
                ctx2.request_repaint();
            }),
        ));
        self.status = "taking a window screenshot…".into();
    }
}
