//! The side panel: the open document's controls, or a welcome line when nothing is open.

use crate::app::Viewer;
use crate::doc::Document;

impl Viewer {
    pub(super) fn side_panel(&mut self, ui: &mut egui::Ui) {
        // Controls report whether the scene must be rebuilt; it is marked once, after all.
        let changed = match &self.doc {
            None => {
                ui.heading("facemorph viewer");
                ui.label(
                    "Open a prior or model (.h5), a mesh (.ply/.obj) or a registration folder.",
                );
                false
            }
            Some(Document::Model(_)) => self.model_controls(ui),
            Some(Document::Mesh(_)) => self.mesh_controls(ui),
            Some(Document::Fit(_)) => {
                self.fit_controls(ui);
                false
            }
            Some(Document::Registration(_)) => self.registration_controls(ui),
        };
        if changed {
            self.changed();
        }
    }
}
