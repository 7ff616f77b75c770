//! The window's layout: menu bar, status line and bottom panels, the side panel with the
//! document's controls, and the central view. One file per panel or document kind.

mod colour_bar;
mod error;
mod fit;
mod menu;
mod mesh;
mod model;
mod registration;
mod side;
mod status;
mod trace;
mod view3d;

use super::Viewer;
use crate::doc::Document;
use std::path::Path;

impl Viewer {
    /// All panels of one frame. egui lays out outer panels first, so the order here is the
    /// order in which they take space from the window.
    pub(super) fn panels(&mut self, ui: &mut egui::Ui) {
        egui::Panel::top("menu").show(ui, |ui| self.menu(ui));
        if self.show_status {
            egui::Panel::bottom("status").show(ui, |ui| self.status_line(ui));
        }
        if matches!(self.doc, Some(Document::Registration(_))) && self.error.is_none() {
            egui::Panel::bottom("report").show(ui, |ui| self.report_panel(ui));
        }
        if matches!(self.doc, Some(Document::Fit(_))) && self.error.is_none() {
            egui::Panel::bottom("trace").show(ui, |ui| self.trace_panel(ui));
        }
        egui::Panel::left("controls")
            .default_size(300.0)
            .show(ui, |ui| self.side_panel(ui));
        egui::CentralPanel::default().show(ui, |ui| self.central(ui));
    }

    /// The error, a fit's photo, or the 3D view.
    fn central(&mut self, ui: &mut egui::Ui) {
        if let Some(e) = &self.error {
            error::error_panel(ui, e);
            return;
        }
        if matches!(self.doc, Some(Document::Fit(_))) {
            self.fit_view(ui);
            return;
        }
        self.view_3d(ui);
    }
}

/// The last component of `p`: full paths are too long for the side panel.
fn file_name(p: &Path) -> String {
    p.file_name().map_or_else(
        || p.display().to_string(),
        |n| n.to_string_lossy().to_string(),
    )
}

/// A file's name, with its full path on hover.
fn file_label(ui: &mut egui::Ui, p: &Path) {
    ui.label(file_name(p))
        .on_hover_text(p.display().to_string());
}
