//! A fit's log-likelihood trace: the chain's log-likelihood against its step.

use crate::app::Viewer;
use crate::doc::Document;
use egui::{Color32, Pos2, Sense, Vec2};

impl Viewer {
    pub(super) fn trace_panel(&self, ui: &mut egui::Ui) {
        let Some(Document::Fit(f)) = &self.doc else {
            return;
        };
        let ll = &f.result.trace.log_likelihood;
        ui.label("Log-likelihood trace");
        let (rect, resp) =
            ui.allocate_exact_size(Vec2::new(ui.available_width(), 140.0), Sense::hover());
        resp.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Image, true, "trace plot"));
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 2.0, Color32::from_gray(250));
        if ll.is_empty() {
            painter.text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "no trace",
                egui::FontId::proportional(12.0),
                Color32::GRAY,
            );
            return;
        }
        let (lo, hi) = ll
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        // A flat trace would divide by zero.
        let span = if hi > lo { hi - lo } else { 1.0 };
        // Room on the left for the axis labels.
        let plot = rect
            .shrink2(Vec2::new(60.0, 14.0))
            .translate(Vec2::new(25.0, 0.0));
        let n = ll.len();
        // At most ~2 points per pixel column: long chains stay cheap to draw.
        let stride = (n / (2 * plot.width().max(1.0) as usize)).max(1);
        let pts: Vec<Pos2> = (0..n)
            .step_by(stride)
            .chain(std::iter::once(n - 1))
            .map(|i| {
                let x = plot.left() + plot.width() * i as f32 / (n - 1).max(1) as f32;
                let y = plot.bottom() - plot.height() * ((ll[i] - lo) / span) as f32;
                Pos2::new(x, y)
            })
            .collect();
        painter.add(egui::Shape::line(
            pts,
            (1.2, Color32::from_rgb(30, 80, 200)),
        ));
        let font = egui::FontId::proportional(11.0);
        let ink = Color32::from_gray(40);
        painter.text(
            plot.left_top(),
            egui::Align2::RIGHT_TOP,
            format!("{hi:.1} "),
            font.clone(),
            ink,
        );
        painter.text(
            plot.left_bottom(),
            egui::Align2::RIGHT_BOTTOM,
            format!("{lo:.1} "),
            font.clone(),
            ink,
        );
        painter.text(
            plot.right_bottom() + Vec2::new(0.0, 2.0),
            egui::Align2::RIGHT_TOP,
            format!("step {}", n - 1),
            font.clone(),
            ink,
        );
        painter.text(
            plot.left_bottom() + Vec2::new(0.0, 2.0),
            egui::Align2::LEFT_TOP,
            "0",
            font,
            ink,
        );
    }
}
