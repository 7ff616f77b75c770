//! A registration's controls (layout, heat map, colour bar range) and its per-level report.

use super::file_name;
use crate::app::{Colouring, Layout, Viewer};
use crate::doc::Document;

impl Viewer {
    /// Returns whether the colour bar's range changed.
    pub(super) fn registration_controls(&mut self, ui: &mut egui::Ui) -> bool {
        let Some(Document::Registration(r)) = &self.doc else {
            return false;
        };
        ui.heading(format!("Registration {}", r.name));
        ui.label(format!("target: {}", file_name(&r.target_path)))
            .on_hover_text(r.target_path.display().to_string());
        if let (Some(m), Some(p)) = (r.mean_distance, r.p95_distance) {
            ui.label(format!("mean distance {m:.3} mm, p95 {p:.3} mm"));
        }
        let mut layout = self.layout;
        ui.label("Layout (S):");
        ui.radio_value(&mut layout, Layout::Overlay, "Overlay");
        ui.radio_value(&mut layout, Layout::SideBySide, "Side by side");
        ui.radio_value(&mut layout, Layout::RegisteredOnly, "Registration only");
        ui.radio_value(&mut layout, Layout::TargetOnly, "Target only");
        if layout != self.layout {
            self.set_layout(layout);
        }
        let mut heat_on = self.colouring == Colouring::Heat;
        if ui.checkbox(&mut heat_on, "Distance heat map (H)").changed() {
            self.toggle_heat();
        }
        ui.add(egui::Slider::new(&mut self.heat_max, 0.1..=10.0).text("colour bar max (mm)"))
            .changed()
    }

    /// The table of the registration's levels, as `report.json` gives them.
    pub(super) fn report_panel(&self, ui: &mut egui::Ui) {
        let Some(Document::Registration(r)) = &self.doc else {
            return;
        };
        ui.label("Per-level report");
        egui::Grid::new("levels").striped(true).show(ui, |ui| {
            for h in [
                "level",
                "regularization",
                "outliers (mm)",
                "cost",
                "points",
                "mean (mm)",
                "p95 (mm)",
                "iters",
                "s",
            ] {
                ui.strong(h);
            }
            ui.end_row();
            for (i, l) in r.levels.iter().enumerate() {
                ui.label(i.to_string());
                ui.label(format!("{:e}", l.regularization));
                ui.label(l.outlier_threshold.map_or("–".into(), |t| format!("{t}")));
                ui.label(format!("{:.4}", l.cost));
                ui.label(l.points_used.to_string());
                ui.label(format!("{:.3}", l.mean_distance));
                ui.label(format!("{:.3}", l.p95_distance));
                ui.label(l.iterations.map_or("–".into(), |n| n.to_string()));
                ui.label(format!("{:.2}", l.seconds));
                ui.end_row();
            }
        });
    }
}
