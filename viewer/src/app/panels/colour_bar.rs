//! The heat map's colour bar in the 3D view's top right corner, with its range and meaning.

use crate::app::{Colouring, Layout, Viewer};
use crate::doc::Document;
use egui::{Color32, Pos2, Rect, Vec2};
use facemorph::render::colormap::heat;

impl Viewer {
    /// The colour bar's title and upper end, when the view shows a heat map.
    fn heat_legend(&self) -> Option<(String, f64)> {
        if self.colouring != Colouring::Heat {
            return None;
        }
        match &self.doc {
            Some(Document::Model(m)) => Some((
                "marginal std. dev. (mm)".into(),
                m.shape_sd.iter().cloned().fold(0.0, f64::max),
            )),
            // The target alone carries no distances.
            Some(Document::Registration(_)) if self.layout != Layout::TargetOnly => {
                Some(("distance to target (mm)".into(), self.heat_max))
            }
            _ => None,
        }
    }

    /// Draws the colour bar at the right edge of `view`.
    pub(super) fn colour_bar(&self, ui: &egui::Ui, view: Rect) {
        let Some((title, max)) = self.heat_legend() else {
            return;
        };
        let bar = Rect::from_min_size(
            view.right_top() + Vec2::new(-30.0, 20.0),
            Vec2::new(14.0, 160.0),
        );
        let painter = ui.painter();
        let steps = 32;
        for s in 0..steps {
            let t0 = s as f32 / steps as f32;
            let c = heat((1.0 - t0 as f64) * max, max);
            let y0 = bar.top() + t0 * bar.height();
            // Half a pixel of overlap: no seams between the steps.
            painter.rect_filled(
                Rect::from_min_max(
                    Pos2::new(bar.left(), y0),
                    Pos2::new(bar.right(), y0 + bar.height() / steps as f32 + 0.5),
                ),
                0.0,
                Color32::from_rgb(
                    (c[0] * 255.0) as u8,
                    (c[1] * 255.0) as u8,
                    (c[2] * 255.0) as u8,
                ),
            );
        }
        let font = egui::FontId::proportional(11.0);
        let ink = Color32::from_rgb(30, 30, 30);
        painter.text(
            bar.left_top() + Vec2::new(-4.0, 0.0),
            egui::Align2::RIGHT_TOP,
            format!("{max:.2}"),
            font.clone(),
            ink,
        );
        painter.text(
            bar.left_bottom() + Vec2::new(-4.0, 0.0),
            egui::Align2::RIGHT_BOTTOM,
            "0",
            font.clone(),
            ink,
        );
        painter.text(
            bar.center_bottom() + Vec2::new(0.0, 4.0),
            egui::Align2::RIGHT_TOP,
            title,
            font,
            ink,
        );
    }
}
