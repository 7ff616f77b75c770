//! The egui application: panels, sliders, the 3D view and its render cache.
//!
//! The mesh is rebuilt and uploaded only when the document or the coefficients/colouring change
//! ([`Viewer::scene_generation`]), and the view is re-rendered only when the scene, the camera or
//! the view size change ([`Viewer::renders`] counts renders, for tests and the status line).
//! Files open on a background thread; the UI keeps running meanwhile.

use crate::camera::{Camera, Frame};
use crate::doc::{self, Document, PartKind, SLIDERS_PER_PART};
use crate::render3d::MeshView;
use crate::scene::{Item, Scene, GREY};
use eframe::egui_wgpu::RenderState;
use egui::{Color32, ColorImage, Key, Modifiers, Pos2, Rect, Sense, Vec2};
use facemorph::render::colormap::heat;
use rand::rngs::StdRng;
use rand::SeedableRng;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, TryRecvError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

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
    /// Opacity of a fit's rendering over its photo.
    pub blend: f32,
    pub rng: StdRng,
    pub open_text: String,
    /// Messages for the status line (last action).
    pub status: String,
    /// Number of renders of the 3D view so far.
    pub renders: u64,
    pub last_render_ms: f64,
    /// Milliseconds of the last `ui` call (CPU side of a frame).
    pub last_frame_ms: f64,
    /// Orbit by this many degrees of yaw per frame and print frame times (for timing runs).
    pub auto_orbit: Option<f64>,
    /// Show the status line (timings); tests turn it off for reproducible snapshots.
    pub show_status: bool,
    /// The sphere the camera frames; refitted on open, layout change and Home.
    pub frame: Option<Frame>,
    /// Landmark labels drawn in the last frame.
    pub labels_drawn: Vec<String>,
    /// Number of mesh uploads to the GPU so far.
    pub uploads: u64,
    gpu: Option<MeshView>,
    scene: Option<Scene>,
    scene_generation: u64,
    scene_built_for: Option<u64>,
    view_key: Option<ViewKey>,
    texture: Option<egui::TextureId>,
    loading: Option<Loading>,
    /// A fit's photo and rendering as egui textures (made on first show).
    fit_textures: Option<[egui::TextureHandle; 2]>,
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
            blend: 0.6,
            rng: StdRng::seed_from_u64(1),
            open_text: String::new(),
            status: String::new(),
            renders: 0,
            last_render_ms: 0.0,
            last_frame_ms: 0.0,
            auto_orbit: None,
            show_status: true,
            frame: None,
            labels_drawn: Vec::new(),
            uploads: 0,
            gpu: None,
            scene: None,
            scene_generation: 0,
            scene_built_for: None,
            view_key: None,
            texture: None,
            loading: None,
            fit_textures: None,
            pending_window_shot: Arc::new(Mutex::new(None)),
            frames: 0,
            last_frame_at: None,
        }
    }
}

/// What a rendered view depends on besides the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ViewKey {
    generation: u64,
    camera: Camera,
    frame: Frame,
    size: [u32; 2],
    marker_px: f32,
}

struct Loading {
    path: PathBuf,
    started: Instant,
    result: Receiver<Result<Document, String>>,
}

impl Viewer {
    /// A viewer with `path` opened (synchronously) and no 3D renderer yet.
    pub fn new(path: Option<&Path>) -> Self {
        let mut v = Viewer::default();
        if let Some(p) = path {
            v.open_now(p);
        }
        v
    }

    /// Renders the 3D view with egui's wgpu device.
    pub fn attach_gpu(&mut self, rs: &RenderState) {
        self.gpu = Some(MeshView::new(rs));
        self.scene_built_for = None;
        self.view_key = None;
    }

    /// Opens `path` on a background thread; the current document stays until it is loaded.
    pub fn open(&mut self, path: &Path) {
        self.open_text = path.display().to_string();
        let (tx, rx) = mpsc::channel();
        let p = path.to_path_buf();
        std::thread::spawn(move || {
            let _ = tx.send(doc::open(&p));
        });
        self.status = format!("opening {}…", path.display());
        self.loading = Some(Loading {
            path: path.to_path_buf(),
            started: Instant::now(),
            result: rx,
        });
    }

    /// True while a file is being opened in the background.
    pub fn is_loading(&self) -> bool {
        self.loading.is_some()
    }

    /// Takes the background load's result if it has arrived.
    pub fn poll_loading(&mut self) {
        let Some(l) = &self.loading else { return };
        let result = match l.result.try_recv() {
            Ok(r) => r,
            Err(TryRecvError::Empty) => return,
            Err(TryRecvError::Disconnected) => Err(format!(
                "{}: the loader stopped unexpectedly",
                l.path.display()
            )),
        };
        let l = self.loading.take().expect("checked above");
        self.finish_open(&l.path, result, l.started);
    }

    /// Opens `path` now, replacing the document; on failure the error panel shows why and the
    /// previous document is closed.
    pub fn open_now(&mut self, path: &Path) {
        self.open_text = path.display().to_string();
        self.loading = None;
        let t = Instant::now();
        self.finish_open(path, doc::open(path), t);
    }

    fn finish_open(&mut self, path: &Path, result: Result<Document, String>, t: Instant) {
        match result {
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
        self.frame = None;
        self.fit_textures = None;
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

    pub fn toggle_landmarks(&mut self) {
        self.show_landmarks = !self.show_landmarks;
        self.changed();
    }

    pub fn toggle_heat(&mut self) {
        self.colouring = match self.colouring {
            Colouring::Plain => Colouring::Heat,
            Colouring::Heat => Colouring::Plain,
        };
        self.changed();
    }

    /// The meshes and markers to draw for the current document and state.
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
                Some(Scene::single(Item::new(
                    pos,
                    m.reference.triangles.clone(),
                    colours,
                )))
            }
            Document::Mesh(m) => {
                let colours = m
                    .mesh
                    .colors
                    .as_ref()
                    .map(|c| c.iter().map(|c| [c[0], c[1], c[2]]).collect());
                let mut s = Scene::single(Item::new(
                    m.mesh.positions.clone(),
                    m.mesh.triangles.clone(),
                    colours,
                ));
                if self.show_landmarks {
                    if let Some((_, lms)) = &m.landmarks {
                        s.markers = lms.iter().map(|l| l.point).collect();
                    }
                }
                Some(s)
            }
            Document::Fit(_) => None,
            Document::Registration(r) => {
                let target =
                    Item::new(r.target.positions.clone(), r.target.triangles.clone(), None);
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
                let reg = Item::new(
                    r.registered.positions.clone(),
                    r.registered.triangles.clone(),
                    Some(reg_colours),
                );
                Some(match self.layout {
                    Layout::Overlay => Scene::overlay(reg, target),
                    Layout::SideBySide => Scene::side_by_side(target, reg),
                    Layout::RegisteredOnly => Scene::single(reg),
                    Layout::TargetOnly => Scene::single(target),
                })
            }
        }
    }

    /// Brings the scene and the rendered view up to date for a view of `size` pixels with
    /// markers `marker_px` in radius; returns whether it rendered.
    pub fn refresh_view(&mut self, size: [u32; 2], marker_px: f32) -> Result<bool, String> {
        let generation = self.scene_generation;
        if self.scene_built_for != Some(generation) {
            self.scene = self.build_scene();
            self.scene_built_for = Some(generation);
            if self.frame.is_none() {
                self.frame = self.scene.as_ref().map(Scene::frame);
            }
            if let (Some(gpu), Some(scene), Some(frame)) = (&mut self.gpu, &self.scene, &self.frame)
            {
                gpu.set_scene(scene, frame);
                self.uploads += 1;
            }
            self.view_key = None;
        }
        let (Some(gpu), Some(frame)) = (&mut self.gpu, self.frame) else {
            self.texture = None;
            return Ok(false);
        };
        if self.scene.is_none() {
            self.texture = None;
            return Ok(false);
        }
        let key = ViewKey {
            generation,
            camera: self.camera,
            frame,
            size,
            marker_px,
        };
        if self.view_key == Some(key) {
            return Ok(false);
        }
        let t = Instant::now();
        self.texture = Some(gpu.render(size, &self.camera, &frame, marker_px)?);
        self.last_render_ms = t.elapsed().as_secs_f64() * 1e3;
        self.view_key = Some(key);
        self.renders += 1;
        Ok(true)
    }

    /// The last rendered view.
    pub fn view_image(&self) -> Result<image::RgbaImage, String> {
        match (&self.gpu, &self.texture) {
            (Some(gpu), Some(_)) => gpu.read_pixels(),
            _ => Err("nothing to save: no view rendered yet".into()),
        }
    }

    /// Saves the current 3D view as PNG.
    pub fn save_view_png(&mut self, path: &Path) -> Result<(), String> {
        let img = self.view_image()?;
        img.save(path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        self.status = format!("saved the view to {}", path.display());
        Ok(())
    }

    /// Camera back to the front view of the whole scene.
    /// Landmark visibility from the last render (markers that passed the depth test).
    pub fn landmark_visible(&self) -> &[bool] {
        self.gpu.as_ref().map_or(&[], |g| &g.visible)
    }

    pub fn wait_gpu(&self) {
        if let Some(g) = &self.gpu {
            g.wait();
        }
    }

    pub fn home(&mut self) {
        self.camera = Camera::default();
        self.frame = self.scene.as_ref().map(Scene::frame);
        self.scene_built_for = None;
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
            self.toggle_landmarks();
        }
        if layout {
            self.layout = match self.layout {
                Layout::Overlay => Layout::SideBySide,
                Layout::SideBySide => Layout::RegisteredOnly,
                Layout::RegisteredOnly => Layout::TargetOnly,
                Layout::TargetOnly => Layout::Overlay,
            };
            self.frame = None;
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
            self.home();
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
                changed |= ui
                    .checkbox(&mut self.show_landmarks, "Show landmarks (L)")
                    .changed();
            }
            Some(Document::Fit(f)) => {
                ui.heading("Fit");
                file_label(ui, &f.dir);
                if let Some(m) = &f.result.model {
                    ui.label(format!("model: {m}"));
                }
                ui.label(format!(
                    "photo {}: {}×{} px",
                    f.result.photo,
                    f.photo.width(),
                    f.photo.height()
                ));
                ui.add(egui::Slider::new(&mut self.blend, 0.0..=1.0).text("rendering over photo"));
                ui.checkbox(&mut self.show_landmarks, "Show landmarks (L)");
                let lms = &f.result.landmarks;
                if !lms.is_empty() {
                    let mean = lms
                        .iter()
                        .map(|l| {
                            ((l.fitted[0] - l.target[0]).powi(2)
                                + (l.fitted[1] - l.target[1]).powi(2))
                            .sqrt()
                        })
                        .sum::<f64>()
                        / lms.len() as f64;
                    ui.label(format!(
                        "{} landmarks, fitted to target: mean {mean:.1} px",
                        lms.len()
                    ));
                    ui.label("green ring: target, red dot: fitted");
                }
                let tr = &f.result.trace;
                ui.label(format!("chain: {} steps", tr.log_likelihood.len()));
                if let Some(a) = tr.acceptance() {
                    ui.label(format!("acceptance {:.1}%", 100.0 * a));
                }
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
                    self.frame = None;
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
        if matches!(self.doc, Some(Document::Fit(_))) {
            self.fit_view(ui);
            return;
        }
        let avail = ui.available_size().max(Vec2::splat(16.0));
        let ppp = ui.ctx().pixels_per_point();
        let size = [
            (avail.x * ppp).round() as u32,
            (avail.y * ppp).round() as u32,
        ];
        if self.gpu.is_none() {
            ui.label("The 3D view needs the wgpu renderer (no GPU device was found).");
            return;
        }
        if let Err(e) = self.refresh_view(size, 4.0 * ppp) {
            self.status = format!("3D view: {e}");
        }
        let Some(tex) = self.texture else {
            ui.label("Nothing open.");
            return;
        };
        // The camera the shown image was rendered with (interaction below moves self.camera).
        let cam = self.camera;
        let (rect, resp) = ui.allocate_exact_size(avail, Sense::click_and_drag());
        resp.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Image, true, "3D view"));
        let full = Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0));
        ui.painter().image(tex, rect, full, Color32::WHITE);
        // Interaction: the surface under the pointer follows it when panning.
        if resp.dragged_by(egui::PointerButton::Primary) {
            let d = resp.drag_delta();
            self.camera.orbit(d.x as f64 * 0.5, d.y as f64 * 0.5);
        }
        if resp.dragged_by(egui::PointerButton::Secondary)
            || resp.dragged_by(egui::PointerButton::Middle)
        {
            let d = resp.drag_delta();
            let h = rect.height() as f64;
            self.camera.pan_by(d.x as f64 / h, d.y as f64 / h);
        }
        if resp.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.camera.zoom_by((scroll as f64 * 0.005).exp());
            }
        }
        // Labels of the landmarks whose markers the depth test let through (last render).
        let mut drawn = Vec::new();
        if let (Some(Document::Mesh(m)), Some(frame), true) =
            (&self.doc, self.frame, self.show_landmarks)
        {
            if let Some((_, lms)) = &m.landmarks {
                let aspect = rect.width() as f64 / rect.height() as f64;
                let painter = ui.painter_at(rect);
                for (l, visible) in lms.iter().zip(self.landmark_visible()) {
                    let rel = [0, 1, 2].map(|k| l.point[k] - frame.centre[k]);
                    let (true, Some(p)) = (*visible, cam.project(&frame, aspect, rel, [0.0; 3]))
                    else {
                        continue;
                    };
                    let s = rect.min
                        + Vec2::new(p[0] as f32 * rect.width(), p[1] as f32 * rect.height());
                    drawn.push(l.id.clone());
                    painter.text(
                        s + Vec2::new(5.0, -5.0),
                        egui::Align2::LEFT_BOTTOM,
                        &l.id,
                        egui::FontId::proportional(11.0),
                        Color32::from_rgb(110, 0, 0),
                    );
                }
            }
        }
        self.labels_drawn = drawn;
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

    /// A fit: the photo with the rendering blended over it and the landmarks, aspect kept.
    fn fit_view(&mut self, ui: &mut egui::Ui) {
        let Some(Document::Fit(f)) = &self.doc else {
            return;
        };
        let [photo, rendering] = self.fit_textures.get_or_insert_with(|| {
            let tex = |name: &str, img: &image::RgbaImage| {
                let size = [img.width() as usize, img.height() as usize];
                ui.ctx().load_texture(
                    name,
                    ColorImage::from_rgba_unmultiplied(size, img.as_raw()),
                    egui::TextureOptions::LINEAR,
                )
            };
            [
                tex("fit photo", &f.photo),
                tex("fit rendering", &f.rendering),
            ]
        });
        let avail = ui.available_size().max(Vec2::splat(16.0));
        let (w, h) = (f.photo.width() as f32, f.photo.height() as f32);
        let scale = (avail.x / w).min(avail.y / h);
        let (rect, resp) = ui.allocate_exact_size(Vec2::new(w, h) * scale, Sense::hover());
        resp.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Image, true, "fit view"));
        let full = Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0));
        let painter = ui.painter_at(rect);
        painter.image(photo.id(), rect, full, Color32::WHITE);
        let a = (self.blend.clamp(0.0, 1.0) * 255.0).round() as u8;
        painter.image(rendering.id(), rect, full, Color32::from_white_alpha(a));
        if self.show_landmarks {
            let at = |p: [f64; 2]| rect.min + Vec2::new(p[0] as f32, p[1] as f32) * scale;
            for l in &f.result.landmarks {
                let (t, q) = (at(l.target), at(l.fitted));
                painter.line_segment([t, q], (1.0, Color32::YELLOW));
                painter.circle_stroke(t, 4.0, (1.5, Color32::from_rgb(0, 200, 60)));
                painter.circle_filled(q, 2.5, Color32::from_rgb(230, 20, 20));
            }
        }
    }

    /// The chain's log-likelihood against its step.
    fn trace_panel(&self, ui: &mut egui::Ui) {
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
        let span = if hi > lo { hi - lo } else { 1.0 };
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

    /// The whole UI, also used by the tests through egui_kittest.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let t = Instant::now();
        let ctx = ui.ctx().clone();
        if let Some(msg) = self.pending_window_shot.lock().unwrap().take() {
            self.status = msg;
        }
        self.poll_loading();
        if self.loading.is_some() {
            ctx.request_repaint_after(Duration::from_millis(50));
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
        if matches!(self.doc, Some(Document::Fit(_))) && self.error.is_none() {
            egui::Panel::bottom("trace").show(ui, |ui| self.trace_panel(ui));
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
