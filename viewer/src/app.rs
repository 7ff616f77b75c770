//! The egui application: the [`Viewer`] state and the frame loop.
//!
//! The mesh is rebuilt and uploaded only when the document or the coefficients/colouring change
//! ([`Viewer::scene_generation`]), and the view is re-rendered only when the scene, the camera or
//! the view size change ([`Viewer::renders`] counts renders, for tests and the status line).
//! Files open on a background thread; the UI keeps running meanwhile.
//!
//! One file per idea below this module: [`loading`] opens files, `document_scene` says what a
//! document draws, `render_cache` keeps the rendered view up to date, `actions` are what buttons,
//! keys and menus do, `shortcuts` maps keys to them, `screenshot` saves pictures, `panels` lay
//! out the UI. They are child modules so that they share `Viewer`'s private fields.

mod actions;
mod document_scene;
mod loading;
mod panels;
mod render_cache;
mod screenshot;
mod shortcuts;

use crate::camera::{Camera, Frame};
use crate::doc::Document;
use crate::render3d::MeshView;
use crate::scene::Scene;
use eframe::egui_wgpu::RenderState;
use rand::rngs::StdRng;
use rand::SeedableRng;
use std::path::Path;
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
    view_key: Option<render_cache::ViewKey>,
    texture: Option<egui::TextureId>,
    loading: Option<loading::Loading>,
    /// A fit's photo and rendering as egui textures (made on first show).
    fit_textures: Option<[egui::TextureHandle; 2]>,
    /// Filled by the screenshot callback, which runs outside `show`; read at the next frame.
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

    /// Mark the scene as out of date (coefficients, colouring or layout changed).
    pub fn changed(&mut self) {
        self.scene_generation += 1;
    }

    pub fn scene_generation(&self) -> u64 {
        self.scene_generation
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
            // Nothing else wakes egui when the loader finishes.
            ctx.request_repaint_after(Duration::from_millis(50));
        }
        self.shortcuts(&ctx);
        if let Some(step) = self.auto_orbit {
            self.camera.orbit(step, 0.0);
            ctx.request_repaint();
        }
        self.panels(ui);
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
