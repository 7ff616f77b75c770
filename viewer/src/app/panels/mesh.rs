//! A mesh's controls: its size, where its landmarks came from (or why they did not load),
//! and the landmark toggle.

use super::{file_label, file_name};
use crate::app::Viewer;
use crate::doc::Document;
use egui::Color32;

impl Viewer {
    /// Returns whether the landmarks were toggled.
    pub(super) fn mesh_controls(&mut self, ui: &mut egui::Ui) -> bool {
        let Some(Document::Mesh(m)) = &self.doc else {
            return false;
        };
        ui.heading("Mesh");
        file_label(ui, &m.path);
        ui.label(format!(
            "{} vertices, {} triangles",
            m.mesh.positions.len(),
            m.mesh.triangles.len()
        ));
        match (&m.landmarks, &m.landmark_error) {
            (Some((p, l)), _) => {
                ui.label(format!("{} landmarks from {}", l.len(), file_name(p)))
                    .on_hover_text(p.display().to_string());
            }
            // The mesh still opens; the reason stays visible beside it.
            (None, Some(e)) => {
                ui.colored_label(Color32::RED, format!("landmarks: {e}"));
            }
            _ => {
                ui.label("no landmark file beside the mesh");
            }
        }
        ui.checkbox(&mut self.show_landmarks, "Show landmarks (L)")
            .changed()
    }
}
