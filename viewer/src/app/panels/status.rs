//! The status line: the last action and the render/frame timings.

use crate::app::Viewer;

impl Viewer {
    pub(super) fn status_line(&self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.label(&self.status);
            ui.separator();
            ui.label(format!(
                "renders {} · last {:.1} ms · frame {:.1} ms",
                self.renders, self.last_render_ms, self.last_frame_ms
            ));
        });
    }
}
