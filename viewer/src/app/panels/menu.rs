//! The menu bar: File / View / Help, the path field, and the spinner while a file loads.

use super::file_name;
use crate::app::Viewer;
use egui::Key;
use std::path::PathBuf;

impl Viewer {
    pub(super) fn menu(&mut self, ui: &mut egui::Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                if ui.button("Save view as PNG (Ctrl+S)").clicked() {
                    self.save_view_shot();
                    ui.close();
                }
                if ui.button("Save window as PNG (Ctrl+Shift+S)").clicked() {
                    self.request_window_screenshot(ui.ctx());
                    ui.close();
                }
                ui.separator();
                if ui.button("Quit").clicked() {
                    ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
                }
            });
            ui.menu_button("View", |ui| {
                if ui.button("Reset camera (Home)").clicked() {
                    self.home();
                    ui.close();
                }
                if ui.button("Toggle heat map (H)").clicked() {
                    self.toggle_heat();
                    ui.close();
                }
                if ui.button("Toggle landmarks (L)").clicked() {
                    self.toggle_landmarks();
                    ui.close();
                }
            });
            ui.menu_button("Help", |ui| {
                ui.label(
                    "Drag: orbit · right/middle drag: pan · scroll: zoom\n\
                     Arrows: orbit · +/-: zoom · Home: reset camera\n\
                     R: random sample · 0: reset coefficients · H: heat map\n\
                     L: landmarks · S: registration layout\n\
                     Ctrl+S: save view PNG · Ctrl+Shift+S: save window PNG",
                );
            });
            ui.separator();
            // Labelled for accessibility (and so that tests can find the field by name).
            let label = ui.label("Open:").id;
            let r = ui
                .add(
                    egui::TextEdit::singleline(&mut self.open_text)
                        .hint_text("path to open")
                        .desired_width(320.0),
                )
                .labelled_by(label);
            let enter = r.lost_focus() && ui.input(|i| i.key_pressed(Key::Enter));
            if ui.button("Open").clicked() || enter {
                let p = PathBuf::from(self.open_text.trim());
                self.open(&p);
            }
            if let Some(l) = &self.loading {
                ui.spinner();
                ui.label(format!("opening {}", file_name(&l.path)));
            }
        });
    }
}
