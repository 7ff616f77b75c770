//! The 3D view: the rendered image, mouse orbit / pan / zoom, landmark labels, colour bar.

use crate::app::Viewer;
use crate::camera::Camera;
use crate::doc::Document;
use egui::{Color32, Pos2, Rect, Sense, Vec2};

impl Viewer {
    pub(super) fn view_3d(&mut self, ui: &mut egui::Ui) {
        let avail = ui.available_size().max(Vec2::splat(16.0));
        let ppp = ui.ctx().pixels_per_point();
        let size = [
            (avail.x * ppp).round() as u32,
            (avail.y * ppp).round() as u32,
        ];
        if self.gpu.is_none() {
            ui.label("The 3D view needs the wgpu renderer (no GPU device was found).");
            return;
        }
        if let Err(e) = self.refresh_view(size, 4.0 * ppp) {
            self.status = format!("3D view: {e}");
        }
        let Some(tex) = self.texture else {
            ui.label("Nothing open.");
            return;
        };
        // The camera the shown image was rendered with (interaction below moves self.camera).
        let cam = self.camera;
        let (rect, resp) = ui.allocate_exact_size(avail, Sense::click_and_drag());
        resp.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Image, true, "3D view"));
        let full = Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0));
        ui.painter().image(tex, rect, full, Color32::WHITE);
        if resp.dragged_by(egui::PointerButton::Primary) {
            let d = resp.drag_delta();
            self.camera.orbit(d.x as f64 * 0.5, d.y as f64 * 0.5);
        }
        if resp.dragged_by(egui::PointerButton::Secondary)
            || resp.dragged_by(egui::PointerButton::Middle)
        {
            // In view heights: the surface under the pointer follows it.
            let d = resp.drag_delta();
            let h = rect.height() as f64;
            self.camera.pan_by(d.x as f64 / h, d.y as f64 / h);
        }
        if resp.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.camera.zoom_by((scroll as f64 * 0.005).exp());
            }
        }
        self.labels_drawn = self.landmark_labels(ui, rect, cam);
        self.colour_bar(ui, rect);
    }

    /// Labels of the landmarks whose markers the depth test let through in the last render,
    /// placed with `cam`, the camera of that render; returns the ids drawn.
    fn landmark_labels(&self, ui: &egui::Ui, rect: Rect, cam: Camera) -> Vec<String> {
        let mut drawn = Vec::new();
        let (Some(Document::Mesh(m)), Some(frame), true) =
            (&self.doc, self.frame, self.show_landmarks)
        else {
            return drawn;
        };
        let Some((_, lms)) = &m.landmarks else {
            return drawn;
        };
        let aspect = rect.width() as f64 / rect.height() as f64;
        let painter = ui.painter_at(rect);
        for (l, visible) in lms.iter().zip(self.landmark_visible()) {
            let rel = [0, 1, 2].map(|k| l.point[k] - frame.centre[k]);
            let (true, Some(p)) = (*visible, cam.project(&frame, aspect, rel, [0.0; 3])) else {
                continue;
            };
            let s = rect.min + Vec2::new(p[0] as f32 * rect.width(), p[1] as f32 * rect.height());
            drawn.push(l.id.clone());
            painter.text(
                s + Vec2::new(5.0, -5.0),
                egui::Align2::LEFT_BOTTOM,
                &l.id,
                egui::FontId::proportional(11.0),
                Color32::from_rgb(110, 0, 0),
            );
        }
        drawn
    }
}
