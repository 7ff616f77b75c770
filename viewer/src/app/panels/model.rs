//! A prior's or model's controls: random sample, reset, heat map, the coefficient sliders of
//! each part, and the kernel / provenance information.

use super::file_label;
use crate::app::{Colouring, Viewer, SLIDER_RANGE};
use crate::doc::{Document, PartKind, SLIDERS_PER_PART};

impl Viewer {
    /// Returns whether a slider moved.
    pub(super) fn model_controls(&mut self, ui: &mut egui::Ui) -> bool {
        let Some(Document::Model(m)) = &self.doc else {
            return false;
        };
        ui.heading(if m.is_prior { "Prior" } else { "Model" });
        file_label(ui, &m.path);
        ui.horizontal(|ui| {
            if ui.button("Random sample (R)").clicked() {
                self.random_sample();
            }
            if ui.button("Reset (0)").clicked() {
                self.reset();
            }
        });
        let mut heat_on = self.colouring == Colouring::Heat;
        if ui
            .checkbox(&mut heat_on, "Marginal std. dev. heat map (H)")
            .changed()
        {
            self.toggle_heat();
        }
        // Borrowed again: the buttons above needed all of `self`.
        let Some(Document::Model(m)) = &self.doc else {
            unreachable!("the buttons do not close the document")
        };
        let mut changed = false;
        egui::ScrollArea::vertical().show(ui, |ui| {
            for (pi, part) in m.parts.iter().enumerate() {
                let label = part.kind.label();
                // Expression and colour start folded: shape is what most files are opened for.
                egui::CollapsingHeader::new(format!("{label} coefficients"))
                    .default_open(part.kind == PartKind::Shape)
                    .show(ui, |ui| {
                        let n = part.gp.rank().min(SLIDERS_PER_PART);
                        for k in 0..n {
                            let a = &mut self.alphas[pi][k];
                            // The text is also the slider's accessible name (tests find it).
                            changed |= ui
                                .add(
                                    egui::Slider::new(a, -SLIDER_RANGE..=SLIDER_RANGE)
                                        .text(format!("{label} {k}")),
                                )
                                .changed();
                        }
                    });
            }
            egui::CollapsingHeader::new(if m.is_prior { "Kernel" } else { "Model info" })
                .default_open(m.is_prior)
                .show(ui, |ui| {
                    for l in m.info_lines() {
                        ui.label(l);
                    }
                });
        });
        changed
    }
}
