//! The error panel: shown instead of the document, so that a bad file does not end the viewer.

use egui::Color32;

pub(super) fn error_panel(ui: &mut egui::Ui, message: &str) {
    egui::Frame::group(ui.style())
        .fill(Color32::from_rgb(80, 20, 20))
        .show(ui, |ui| {
            ui.heading(egui::RichText::new("Could not open the file").color(Color32::WHITE));
            ui.label(egui::RichText::new(message).color(Color32::WHITE));
        });
}
