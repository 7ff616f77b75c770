//! The egui application: panels, sliders, the 3D view and its render cache.
//!
//! The mesh is rebuilt only when the document or the coefficients/colouring change
//! ([`Viewer::scene_generation`]), and the image is re-rendered only when the scene, the orbit or
//! the render size change ([`Viewer::renders`] counts renders, for tests and the status line).

use crate::doc::{self, Document, PartKind, SLIDERS_PER_PART};
use crate::scene::{Camera, Scene};
use egui::{Color32, ColorImage, Key, Modifiers, Pos2, Rect, Sense, TextureHandle, Vec2};
use facemorph::cli::pictures::heat;
use facemorph::render::preview::GREY;
use image::RgbImage;
use rand::rngs::StdRng;
use rand::SeedableRng;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Slider range of each coefficient (standard deviations).
pub const SLIDER_RANGE: f64 = 3.0;

/// What colours the mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Colouring {
    /// Grey, or the model's / mesh's own colours.
    Plain,
    /// Marginal standard deviation (models) or distance to the target (registrations).
    Heat,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    Overlay,
    SideBySide,
    RegisteredOnly,
    TargetOnly,
}

pub struct Viewer {
    pub doc: Option<Document>,
    /// Shown in the error panel instead of the document.
    pub error: Option<String>,
    /// Coefficients per model part (full rank; the first sliders edit the leading ones).
    pub alphas: Vec<Vec<f64>>,
    pub camera: Camera,
    pub colouring: Colouring,
    pub layout: Layout,
    pub show_landmarks: bool,
    /// Upper end of the distance colour bar (mm).
    pub heat_max: f64,
    pub rng: StdRng,
    pub open_text: String,
    /// Messages for the status line (last action).
    pub status: String,
    /// Number of CPU renders of the 3D view so far.
    pub renders: u64,
    pub last_render_ms: f64,
    /// Milliseconds of the last `ui` call (CPU side of a frame).
    pub last_frame_ms: f64,
    /// Orbit by this many degrees of yaw per frame and print frame times (for timing runs).
    pub auto_orbit: Option<f64>,
    /// Show the status line (timings); tests turn it off for reproducible snapshots.
    pub show_status: bool,
    scene: Option<Scene>,
    scene_generation: u64,
    scene_built_for: Option<u64>,
    image: Option<RgbImage>,
    image_key: Option<(u64, i64, i64, u32)>,
    texture: Option<TextureHandle>,
    texture_key: Option<(u64, i64, i64, u32)>,
    pending_window_shot: Arc<Mutex<Option<String>>>,
    frames: u64,
    last_frame_at: Option<Instant>,
}

impl Default for Viewer {
    fn default() -> Self {
        Viewer {
            doc: None,
            error: None,
            alphas: Vec::new(),
            camera: Camera::default(),
            colouring: Colouring::Plain,
            layout: Layout::Overlay,
            show_landmarks: true,
            heat_max: 2.0,
            rng: StdRng::seed_from_u64(1),
            open_text: String::new(),
            status: String::new(),
            renders: 0,
            last_render_ms: 0.0,
            last_frame_ms: 0.0,
            auto_orbit: None,
            show_status: true,
            scene: None,
            scene_generation: 0,
            scene_built_for: None,
            image: None,
            image_key: None,
            texture: None,
            texture_key: None,
            pending_window_shot: Arc::new(Mutex::new(None)),
            frames: 0,
            last_frame_at: None,
        }
    }
}

impl Viewer {
    pub fn new(path: Option<&Path>) -> Self {
        let mut v = Viewer::default();
        if let Some(p) = path {
            v.open(p);
        }
        v
    }

    /// Opens `path`, replacing the document; on failure the error panel shows why and the
    /// previous document is closed.
    pub fn open(&mut self, path: &Path) {
        self.open_text = path.display().to_string();
        let t = Instant::now();
        match doc::open(path) {
            Ok(d) => {
                self.alphas = match &d {
                    Document::Model(m) => m.parts.iter().map(|p| vec![0.0; p.gp.rank()]).collect(),
                    _ => Vec::new(),
                };
                self.colouring = match &d {
                    Document::Registration(_) => Colouring::Heat,
                    _ => Colouring::Plain,
                };
                self.status = format!(
                    "opened {} {} in {:.2} s",
                    d.kind(),
                    path.display(),
                    t.elapsed().as_secs_f64()
                );
                self.doc = Some(d);
                self.error = None;
            }
            Err(e) => {
                self.doc = None;
                self.alphas.clear();
                self.status = format!("could not open {}", path.display());
                self.error = Some(e);
            }
        }
        self.camera = Camera::default();
        self.changed();
    }

    /// Mark the scene as out of date (coefficients, colouring or layout changed).
    pub fn changed(&mut self) {
        self.scene_generation += 1;
    }

    pub fn scene_generation(&self) -> u64 {
        self.scene_generation
    }

    pub fn random_sample(&mut self) {
        use rand_distr_free::normal;
        for a in &mut self.alphas {
            for x in a.iter_mut() {
                *x = normal(&mut self.rng);
            }
        }
        self.status = "random sample".into();
        self.changed();
    }

    pub fn reset(&mut self) {
        for a in &mut self.alphas {
            a.iter_mut().for_each(|x| *x = 0.0);
        }
        self.status = "reset to the mean".into();
        self.changed();
    }

    pub fn toggle_heat(&mut self) {
        self.colouring = match self.colouring {
            Colouring::Plain => Colouring::Heat,
            Colouring::Heat => Colouring::Plain,
        };
        self.changed();
    }

    /// The mesh to draw for the current document and state.
    pub fn build_scene(&self) -> Option<Scene> {
        let heat_on = self.colouring == Colouring::Heat;
        match self.doc.as_ref()? {
            Document::Model(m) => {
                let (pos, colours) = m.instance(&self.alphas);
                let colours = if heat_on {
                    let max = m.shape_sd.iter().cloned().fold(0.0, f64::max).max(1e-12);
                    Some(m.shape_sd.iter().map(|&s| heat(s, max)).collect())
                } else {
                    colours
                };
                Some(Scene::new(pos, m.reference.triangles.clone(), colours))
            }
            Document::Mesh(m) => {
                let colours = m
                    .mesh
                    .colors
                    .as_ref()
                    .map(|c| c.iter().map(|c| [c[0], c[1], c[2]]).collect());
                Some(Scene::new(
                    m.mesh.positions.clone(),
                    m.mesh.triangles.clone(),
                    colours,
                ))
            }
            Document::Registration(r) => {
                let target =
                    Scene::new(r.target.positions.clone(), r.target.triangles.clone(), None);
                let reg_colours = if heat_on {
                    r.distances
                        .iter()
                        .map(|&d| {
                            if d.is_finite() {
                                heat(d, self.heat_max)
                            } else {
                                [GREY; 3]
                            }
                        })
                        .collect()
                } else {
                    vec![[0.55, 0.7, 0.9]; r.registered.positions.len()]
                };
                let reg = Scene::new(
                    r.registered.positions.clone(),
                    r.registered.triangles.clone(),
                    Some(reg_colours),
                );
                Some(match self.layout {
                    // Registration first: where both surfaces coincide the registration wins.
                    Layout::Overlay => Scene::overlay(reg, target),
                    Layout::SideBySide => Scene::side_by_side(target, reg, &self.camera.view()),
                    Layout::RegisteredOnly => reg,
                    Layout::TargetOnly => target,
                })
            }
        }
    }

    /// Brings the scene and the rendered image up to date for a view `panel_px` wide; returns
    /// whether it rendered.
    pub fn refresh_image(&mut self, panel_px: u32) -> bool {
        let mut generation = self.scene_generation;
        if self.layout == Layout::SideBySide {
            // The offset between the two meshes depends on the orbit.
            generation = generation.wrapping_mul(1_000_003)
                ^ (self.camera.yaw_deg * 100.0) as i64 as u64
                ^ ((self.camera.pitch_deg * 100.0) as i64 as u64) << 20;
        }
        if self.scene_built_for != Some(generation) {
            self.scene = self.build_scene();
            self.scene_built_for = Some(generation);
        }
        let Some(scene) = &self.scene else {
            self.image = None;
            self.image_key = None;
            return false;
        };
        let size = self.camera.render_size(panel_px);
        let key = (
            generation,
            (self.camera.yaw_deg * 1000.0).round() as i64,
            (self.camera.pitch_deg * 1000.0).round() as i64,
            size,
        );
        if self.image_key == Some(key) {
            return false;
        }
        let t = Instant::now();
        self.image = Some(scene.render(size, &self.camera.view()));
        self.last_render_ms = t.elapsed().as_secs_f64() * 1e3;
        self.image_key = Some(key);
        self.renders += 1;
        true
    }

    pub fn image(&self) -> Option<&RgbImage> {
        self.image.as_ref()
    }

    /// Saves the current 3D view (full rendered image) as PNG.
    pub fn save_view_png(&mut self, path: &Path) -> Result<(), String> {
        let img = self
            .image
            .as_ref()
            .ok_or("nothing to save: no view rendered yet")?;
        img.save(path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        self.status = format!("saved the view to {}", path.display());
        Ok(())
    }

    /// A file name beside the working directory that does not exist yet.
    pub fn next_screenshot_path(&self, what: &str) -> PathBuf {
        let stem = self
            .doc
            .as_ref()
            .and_then(|d| {
                d.path()
                    .file_stem()
                    .map(|s| s.to_string_lossy().to_string())
            })
            .unwrap_or_else(|| "facemorph".into());
        (1..)
            .map(|i| PathBuf::from(format!("{stem}-{what}-{i}.png")))
            .find(|p| !p.exists())
            .expect("some free name")
    }

    fn request_window_screenshot(&mut self, ctx: &egui::Context) {
        let path = self.next_screenshot_path("window");
        let msg = self.pending_window_shot.clone();
        let ctx2 = ctx.clone();
        ctx.send_viewport_cmd(egui::ViewportCommand::Screenshot(
            egui::ScreenshotCallback::new(move |img: Arc<ColorImage>| {
                let [w, h] = img.size;
                let rgba: Vec<u8> = img.pixels.iter().flat_map(|c| c.to_array()).collect();
                let r = image::RgbaImage::from_raw(w as u32, h as u32, rgba)
                    .ok_or_else(|| "bad screenshot size".to_string())
                    .and_then(|i| i.save(&path).map_err(|e| e.to_string()));
                *msg.lock().unwrap() = Some(match r {
                    Ok(()) => format!("saved the window to {}", path.display()),
                    Err(e) => format!("window screenshot failed: {e}"),
                });
                ctx2.request_repaint();
            }),
        ));
        self.status = "taking a window screenshot…".into();
    }

    fn shortcuts(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (mut random, mut reset, mut heat_t, mut lms, mut layout, mut shot, mut wshot) =
            (false, false, false, false, false, false, false);
        let mut orbit = (0.0, 0.0);
        let mut zoom = 1.0;
        let mut home = false;
        ctx.input_mut(|i| {
            random = i.consume_key(Modifiers::NONE, Key::R);
            reset = i.consume_key(Modifiers::NONE, Key::Num0);
            heat_t = i.consume_key(Modifiers::NONE, Key::H);
            lms = i.consume_key(Modifiers::NONE, Key::L);
            layout = i.consume_key(Modifiers::NONE, Key::S);
            shot = i.consume_key(Modifiers::COMMAND, Key::S);
            wshot = i.consume_key(Modifiers::COMMAND | Modifiers::SHIFT, Key::S);
            home = i.consume_key(Modifiers::NONE, Key::Home);
            if i.consume_key(Modifiers::NONE, Key::ArrowLeft) {
                orbit.0 -= 10.0;
            }
            if i.consume_key(Modifiers::NONE, Key::ArrowRight) {
                orbit.0 += 10.0;
            }
            if i.consume_key(Modifiers::NONE, Key::ArrowUp) {
                orbit.1 += 10.0;
            }
            if i.consume_key(Modifiers::NONE, Key::ArrowDown) {
                orbit.1 -= 10.0;
            }
            if i.consume_key(Modifiers::NONE, Key::Plus)
                || i.consume_key(Modifiers::NONE, Key::Equals)
            {
                zoom *= 1.25;
            }
            if i.consume_key(Modifiers::NONE, Key::Minus) {
                zoom /= 1.25;
            }
        });
        if random {
            self.random_sample();
        }
        if reset {
            self.reset();
        }
        if heat_t {
            self.toggle_heat();
        }
        if lms {
            self.show_landmarks = !self.show_landmarks;
        }
        if layout {
            self.layout = match self.layout {
                Layout::Overlay => Layout::SideBySide,
                Layout::SideBySide => Layout::RegisteredOnly,
                Layout::RegisteredOnly => Layout::TargetOnly,
                Layout::TargetOnly => Layout::Overlay,
            };
            self.changed();
        }
        if shot {
            let p = self.next_screenshot_path("view");
            if let Err(e) = self.save_view_png(&p) {
                self.status = e;
            }
        }
        if wshot {
            self.request_window_screenshot(ctx);
        }
        if home {
            self.camera = Camera::default();
        }
        if orbit != (0.0, 0.0) {
            self.camera.orbit(orbit.0, orbit.1);
        }
        if zoom != 1.0 {
            self.camera.zoom_by(zoom);
        }
    }

    fn menu(&mut self, ui: &mut egui::Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                if ui.button("Save view as PNG (Ctrl+S)").clicked() {
                    let p = self.next_screenshot_path("view");
                    if let Err(e) = self.save_view_png(&p) {
                        self.status = e;
                    }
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
                    self.camera = Camera::default();
                    ui.close();
                }
                if ui.button("Toggle heat map (H)").clicked() {
                    self.toggle_heat();
                    ui.close();
                }
                if ui.button("Toggle landmarks (L)").clicked() {
                    self.show_landmarks = !self.show_landmarks;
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
        });
    }

    fn side_panel(&mut self, ui: &mut egui::Ui) {
        let mut changed = false;
        match &self.doc {
            None => {
                ui.heading("facemorph viewer");
                ui.label(
                    "Open a prior or model (.h5), a mesh (.ply/.obj) or a registration folder.",
                );
            }
            Some(Document::Model(m)) => {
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
                let m = match &self.doc {
                    Some(Document::Model(m)) => m,
                    _ => unreachable!(),
                };
                egui::ScrollArea::vertical().show(ui, |ui| {
                    for (pi, part) in m.parts.iter().enumerate() {
                        let label = part.kind.label();
                        egui::CollapsingHeader::new(format!("{label} coefficients"))
                            .default_open(part.kind == PartKind::Shape)
                            .show(ui, |ui| {
                                let n = part.gp.rank().min(SLIDERS_PER_PART);
                                for k in 0..n {
                                    let a = &mut self.alphas[pi][k];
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
            }
            Some(Document::Mesh(m)) => {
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
                    (None, Some(e)) => {
                        ui.colored_label(Color32::RED, format!("landmarks: {e}"));
                    }
                    _ => {
                        ui.label("no landmark file beside the mesh");
                    }
                }
                ui.checkbox(&mut self.show_landmarks, "Show landmarks (L)");
            }
            Some(Document::Registration(r)) => {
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
                    self.layout = layout;
                    changed = true;
                }
                let mut heat_on = self.colouring == Colouring::Heat;
                if ui.checkbox(&mut heat_on, "Distance heat map (H)").changed() {
                    self.toggle_heat();
                }
                changed |= ui
                    .add(
                        egui::Slider::new(&mut self.heat_max, 0.1..=10.0)
                            .text("colour bar max (mm)"),
                    )
                    .changed();
            }
        }
        if changed {
            self.changed();
        }
    }

    fn report_panel(&self, ui: &mut egui::Ui) {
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

    fn heat_legend(&self) -> Option<(String, f64)> {
        if self.colouring != Colouring::Heat {
            return None;
        }
        match &self.doc {
            Some(Document::Model(m)) => Some((
                "marginal std. dev. (mm)".into(),
                m.shape_sd.iter().cloned().fold(0.0, f64::max),
            )),
            Some(Document::Registration(r)) if self.layout != Layout::TargetOnly => {
                let _ = r;
                Some(("distance to target (mm)".into(), self.heat_max))
            }
            _ => None,
        }
    }

    fn view_panel(&mut self, ui: &mut egui::Ui) {
        if let Some(e) = &self.error {
            egui::Frame::group(ui.style())
                .fill(Color32::from_rgb(80, 20, 20))
                .show(ui, |ui| {
                    ui.heading(
                        egui::RichText::new("Could not open the file").color(Color32::WHITE),
                    );
                    ui.label(egui::RichText::new(e.as_str()).color(Color32::WHITE));
                });
            return;
        }
        let avail = ui.available_size();
        let side = avail.x.min(avail.y).max(16.0);
        let ppp = ui.ctx().pixels_per_point();
        if self.refresh_image((side * ppp).round() as u32) || self.texture.is_none() {
            // texture updated below
        }
        let Some(img) = &self.image else {
            ui.label("Nothing open.");
            return;
        };
        if self.texture_key != self.image_key || self.texture.is_none() {
            let ci =
                ColorImage::from_rgb([img.width() as usize, img.height() as usize], img.as_raw());
            match &mut self.texture {
                Some(t) => t.set(ci, egui::TextureOptions::LINEAR),
                None => {
                    self.texture = Some(ui.ctx().load_texture(
                        "view",
                        ci,
                        egui::TextureOptions::LINEAR,
                    ))
                }
            }
            self.texture_key = self.image_key;
        }
        let tex = self.texture.as_ref().expect("set above");
        let (rect, resp) = ui.allocate_exact_size(Vec2::splat(side), Sense::click_and_drag());
        resp.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Image, true, "3D view"));
        let uv = self.camera.uv();
        let uv_rect = Rect::from_min_max(
            Pos2::new(uv[0] as f32, uv[1] as f32),
            Pos2::new(uv[2] as f32, uv[3] as f32),
        );
        ui.painter().image(tex.id(), rect, uv_rect, Color32::WHITE);
        // Interaction.
        if resp.dragged_by(egui::PointerButton::Primary) {
            let d = resp.drag_delta();
            self.camera.orbit(d.x as f64 * 0.5, d.y as f64 * 0.5);
        }
        if resp.dragged_by(egui::PointerButton::Secondary)
            || resp.dragged_by(egui::PointerButton::Middle)
        {
            let d = resp.drag_delta();
            self.camera
                .pan_by(d.x as f64 / side as f64, d.y as f64 / side as f64);
        }
        if resp.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.camera.zoom_by((scroll as f64 * 0.005).exp());
            }
        }
        // Landmarks.
        if self.show_landmarks {
            if let (Some(Document::Mesh(m)), Some(scene)) = (&self.doc, &self.scene) {
                if let Some((_, lms)) = &m.landmarks {
                    let pts: Vec<[f64; 3]> = lms.iter().map(|l| l.point).collect();
                    let proj = scene.project(&pts, &self.camera.view());
                    let to_screen = |p: [f64; 2]| {
                        let u = (p[0] - uv[0]) / (uv[2] - uv[0]);
                        let v = (p[1] - uv[1]) / (uv[3] - uv[1]);
                        rect.min + Vec2::new(u as f32 * rect.width(), v as f32 * rect.height())
                    };
                    let painter = ui.painter_at(rect);
                    for (l, p) in lms.iter().zip(proj) {
                        let s = to_screen(p);
                        painter.circle_filled(s, 3.0, Color32::from_rgb(220, 30, 30));
                        painter.text(
                            s + Vec2::new(4.0, -4.0),
                            egui::Align2::LEFT_BOTTOM,
                            &l.id,
                            egui::FontId::proportional(10.0),
                            Color32::from_rgb(120, 0, 0),
                        );
                    }
                }
            }
        }
        // Colour bar.
        if let Some((title, max)) = self.heat_legend() {
            let bar = Rect::from_min_size(
                rect.right_top() + Vec2::new(-30.0, 20.0),
                Vec2::new(14.0, 160.0),
            );
            let painter = ui.painter();
            let steps = 32;
            for s in 0..steps {
                let t0 = s as f32 / steps as f32;
                let c = heat((1.0 - t0 as f64) * max, max);
                let y0 = bar.top() + t0 * bar.height();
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

    /// The whole UI, also used by the tests through egui_kittest.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let t = Instant::now();
        let ctx = ui.ctx().clone();
        if let Some(msg) = self.pending_window_shot.lock().unwrap().take() {
            self.status = msg;
        }
        self.shortcuts(&ctx);
        if let Some(step) = self.auto_orbit {
            self.camera.orbit(step, 0.0);
            ctx.request_repaint();
        }
        egui::Panel::top("menu").show(ui, |ui| self.menu(ui));
        if self.show_status {
            egui::Panel::bottom("status").show(ui, |ui| {
                ui.horizontal(|ui| {
                    ui.label(&self.status);
                    ui.separator();
                    ui.label(format!(
                        "renders {} · last {:.1} ms · frame {:.1} ms",
                        self.renders, self.last_render_ms, self.last_frame_ms
                    ));
                });
            });
        }
        if matches!(self.doc, Some(Document::Registration(_))) && self.error.is_none() {
            egui::Panel::bottom("report").show(ui, |ui| self.report_panel(ui));
        }
        egui::Panel::left("controls")
            .default_size(300.0)
            .show(ui, |ui| self.side_panel(ui));
        egui::CentralPanel::default().show(ui, |ui| self.view_panel(ui));
        self.last_frame_ms = t.elapsed().as_secs_f64() * 1e3;
        if self.auto_orbit.is_some() {
            let now = Instant::now();
            if let Some(prev) = self.last_frame_at {
                eprintln!(
                    "frame {} interval {:.1} ms, ui {:.1} ms, render {:.1} ms",
                    self.frames,
                    (now - prev).as_secs_f64() * 1e3,
                    self.last_frame_ms,
                    self.last_render_ms
                );
            }
            self.last_frame_at = Some(now);
        }
        self.frames += 1;
    }
}

impl eframe::App for Viewer {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }
}

fn file_name(p: &Path) -> String {
    p.file_name().map_or_else(
        || p.display().to_string(),
        |n| n.to_string_lossy().to_string(),
    )
}

fn file_label(ui: &mut egui::Ui, p: &Path) {
    ui.label(file_name(p))
        .on_hover_text(p.display().to_string());
}

/// Standard normal draws without another dependency (Box–Muller).
mod rand_distr_free {
    use rand::Rng;
    pub fn normal(rng: &mut impl Rng) -> f64 {
        let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}
