//! Keeping the rendered 3D view up to date without redoing work: the mesh is rebuilt and
//! uploaded only for a new scene generation, the view re-rendered only when its key changes.

use super::Viewer;
use crate::camera::{Camera, Frame};
use crate::scene::Scene;
use std::time::Instant;

/// What a rendered view depends on besides the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct ViewKey {
    generation: u64,
    camera: Camera,
    frame: Frame,
    size: [u32; 2],
    marker_px: f32,
}

impl Viewer {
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

    /// Landmark visibility from the last render (markers that passed the depth test).
    pub fn landmark_visible(&self) -> &[bool] {
        self.gpu.as_ref().map_or(&[], |g| &g.visible)
    }

    /// Waits until the GPU has finished the last render (for timings).
    pub fn wait_gpu(&self) {
        if let Some(g) = &self.gpu {
            g.wait();
        }
    }

    /// Camera back to the front view of the whole scene.
    pub fn home(&mut self) {
        self.camera = Camera::default();
        self.frame = self.scene.as_ref().map(Scene::frame);
        // Meshes are uploaded relative to the frame's centre: upload again for the new frame.
        self.scene_built_for = None;
    }
}
