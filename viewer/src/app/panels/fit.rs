//! A fit: its side-panel summary and the photo with the rendered face blended over it.

use super::file_label;
use crate::app::Viewer;
use crate::doc::Document;
use egui::{Color32, ColorImage, Pos2, Rect, Sense, Vec2};

impl Viewer {
    pub(super) fn fit_controls(&mut self, ui: &mut egui::Ui) {
        let Some(Document::Fit(f)) = &self.doc else {
            return;
        };
        ui.heading("Fit");
        file_label(ui, &f.dir);
        if let Some(m) = &f.result.model {
            ui.label(format!("model: {m}"));
        }
        ui.label(format!(
            "photo {}: {}×{} px",
            f.result.photo,
            f.photo.width(),
            f.photo.height()
        ));
        // Neither needs a new scene: a fit has no 3D view.
        ui.add(egui::Slider::new(&mut self.blend, 0.0..=1.0).text("rendering over photo"));
        ui.checkbox(&mut self.show_landmarks, "Show landmarks (L)");
        let lms = &f.result.landmarks;
        if !lms.is_empty() {
            let mean = lms
                .iter()
                .map(|l| {
                    ((l.fitted[0] - l.target[0]).powi(2) + (l.fitted[1] - l.target[1]).powi(2))
                        .sqrt()
                })
                .sum::<f64>()
                / lms.len() as f64;
            ui.label(format!(
                "{} landmarks, fitted to target: mean {mean:.1} px",
                lms.len()
            ));
            ui.label("green ring: target, red dot: fitted");
        }
        let tr = &f.result.trace;
        ui.label(format!("chain: {} steps", tr.log_likelihood.len()));
        if let Some(a) = tr.acceptance() {
            ui.label(format!("acceptance {:.1}%", 100.0 * a));
        }
    }

    /// The photo with the rendering blended over it and the landmarks, aspect kept.
    pub(super) fn fit_view(&mut self, ui: &mut egui::Ui) {
        let Some(Document::Fit(f)) = &self.doc else {
            return;
        };
        // Uploaded once per document; egui frees them when the handles drop.
        let [photo, rendering] = self.fit_textures.get_or_insert_with(|| {
            let tex = |name: &str, img: &image::RgbaImage| {
                let size = [img.width() as usize, img.height() as usize];
                ui.ctx().load_texture(
                    name,
                    ColorImage::from_rgba_unmultiplied(size, img.as_raw()),
                    egui::TextureOptions::LINEAR,
                )
            };
            [
                tex("fit photo", &f.photo),
                tex("fit rendering", &f.rendering),
            ]
        });
        let avail = ui.available_size().max(Vec2::splat(16.0));
        let (w, h) = (f.photo.width() as f32, f.photo.height() as f32);
        let scale = (avail.x / w).min(avail.y / h);
        let (rect, resp) = ui.allocate_exact_size(Vec2::new(w, h) * scale, Sense::hover());
        resp.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Image, true, "fit view"));
        let full = Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0));
        let painter = ui.painter_at(rect);
        painter.image(photo.id(), rect, full, Color32::WHITE);
        let a = (self.blend.clamp(0.0, 1.0) * 255.0).round() as u8;
        painter.image(rendering.id(), rect, full, Color32::from_white_alpha(a));
        if self.show_landmarks {
            let at = |p: [f64; 2]| rect.min + Vec2::new(p[0] as f32, p[1] as f32) * scale;
            for l in &f.result.landmarks {
                let (t, q) = (at(l.target), at(l.fitted));
                painter.line_segment([t, q], (1.0, Color32::YELLOW));
                painter.circle_stroke(t, 4.0, (1.5, Color32::from_rgb(0, 200, 60)));
                painter.circle_filled(q, 2.5, Color32::from_rgb(230, 20, 20));
            }
        }
    }
}
