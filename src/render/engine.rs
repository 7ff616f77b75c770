//! One evaluation of the image likelihood for a scene and coefficients, on the CPU twin or the
//! device, redoing only what changed: new position coefficients recompute the instance and
//! normals, new colour coefficients the colours, a new pose or camera re-rasterizes, and a new
//! light or colour transform only re-shades.

use super::instance::{self, Adjacency, Update};
use super::likelihood::{PixelModel, Target};
use super::morphable::Morphable;
use super::raster::{self, Frame, Visibility};
use super::scene::{Scene, View};
use super::shade;
use crate::error::Result;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Evaluation {
    /// ln p(photo | face): all pixels, face and background.
    pub log_likelihood: f64,
    /// Pixels the face covers.
    pub face_pixels: u32,
}

/// Where the time went, summed over evaluations.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    pub evaluations: u32,
    pub instance: Duration,
    pub raster: Duration,
    pub shade: Duration,
    /// Device only: waiting for the results to come back.
    pub read_back: Duration,
}

/// ∂ℓ/∂ the coefficients of a rendering.
#[derive(Clone, Debug, PartialEq)]
pub struct Coefficients {
    pub positions: Vec<f64>,
    pub colors: Vec<f64>,
    pub light: [[f64; 3]; 9],
    /// ∂ℓ/∂ the pose's rotation matrix and translation.
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
}

pub trait Renderer {
    fn evaluate(&mut self, scene: &Scene, positions: &[f64], colors: &[f64]) -> Result<Evaluation>;
    fn timings(&self) -> Timings;
    /// "cpu" or the device's description.
    fn backend(&self) -> String;
}

/// What decides each cached stage, so an evaluation knows what to redo.
#[derive(Default)]
pub(crate) struct Keys {
    pub positions: Option<Vec<f32>>,
    pub colors: Option<Vec<f32>>,
    pub geometry: Option<(super::camera::Camera, super::pose::Pose)>,
    pub shading: Option<View>,
    /// Delta instance updates since the last full one, per part.
    since_full: [u32; 2],
}

/// What one evaluation must redo (the same rules for the CPU twin and the device).
pub(crate) struct Changes {
    /// How each part's instance changes, if it does.
    pub positions: Option<Update>,
    pub colors: Option<Update>,
    /// Re-rasterize (new shape, camera or pose).
    pub geometry: bool,
    /// Re-shade (any of the above, or a new light or colour transform).
    pub shading: bool,
}

impl Keys {
    /// The changes from the cached state to `view`, `positions` and `colors` (coefficients in
    /// f32, one per component), which become the cached state.
    pub fn advance(
        &mut self,
        view: View,
        scene: &Scene,
        positions: Vec<f32>,
        colors: Vec<f32>,
    ) -> Changes {
        let [sp, sc] = &mut self.since_full;
        let positions_update = (self.positions.as_ref() != Some(&positions))
            .then(|| instance::plan(self.positions.as_deref(), &positions, sp));
        let colors_update = (self.colors.as_ref() != Some(&colors))
            .then(|| instance::plan(self.colors.as_deref(), &colors, sc));
        let geometry = (scene.camera, scene.pose);
        let new_geometry = positions_update.is_some() || self.geometry != Some(geometry);
        let shading = new_geometry || colors_update.is_some() || self.shading != Some(view);
        *self = Keys {
            positions: Some(positions),
            colors: Some(colors),
            geometry: Some(geometry),
            shading: Some(view),
            since_full: self.since_full,
        };
        Changes {
            positions: positions_update,
            colors: colors_update,
            geometry: new_geometry,
            shading,
        }
    }
}

pub(crate) fn as_f32(a: &[f64], rank: usize) -> Vec<f32> {
    let mut v: Vec<f32> = a.iter().take(rank).map(|&x| x as f32).collect();
    v.resize(rank, 0.0);
    v
}

pub struct CpuRenderer {
    pub morphable: Arc<Morphable>,
    pub target: Arc<Target>,
    pub pixel: PixelModel,
    adjacency: Adjacency,
    keys: Keys,
    positions: Vec<f32>,
    normals: Vec<[f32; 3]>,
    colors: Vec<f32>,
    frame: Option<Frame>,
    vis: Option<Visibility>,
    /// Rasterization scratch, kept between evaluations.
    depth_keys: Vec<std::sync::atomic::AtomicU64>,
    /// The covered pixels' geometry from the last rasterization.
    surfaces: shade::Surfaces,
    last: Option<Evaluation>,
    timings: Timings,
}

impl CpuRenderer {
    pub fn new(morphable: Arc<Morphable>, target: Arc<Target>, pixel: PixelModel) -> Self {
        let adjacency = Adjacency::new(&morphable.triangles, morphable.vertex_count());
        CpuRenderer {
            morphable,
            target,
            pixel,
            adjacency,
            keys: Keys::default(),
            positions: vec![],
            normals: vec![],
            colors: vec![],
            frame: None,
            vis: None,
            depth_keys: vec![],
            surfaces: shade::Surfaces::default(),
            last: None,
            timings: Timings::default(),
        }
    }

    /// Brings every stage up to date; true when the shading must be redone.
    fn update(&mut self, scene: &Scene, positions: &[f64], colors: &[f64]) -> (View, bool) {
        let m = self.morphable.clone();
        let view = View::new(scene, m.triangles.len(), m.vertex_count(), &self.pixel);
        let t0 = Instant::now();
        let pa = as_f32(positions, m.positions.rank());
        let ca = as_f32(colors, m.colors.rank());
        let c = self.keys.advance(view, scene, pa, ca);
        let apply = |basis, x: &mut Vec<f32>, u: Update, alpha: &[f32]| match u {
            Update::Full => *x = instance::instance(basis, alpha),
            Update::Delta(d) => instance::apply(basis, x, &d),
        };
        if let Some(u) = c.positions {
            apply(
                &m.positions,
                &mut self.positions,
                u,
                self.keys.positions.as_deref().unwrap(),
            );
            self.normals = instance::normals(&self.positions, &m.triangles, &self.adjacency);
        }
        if let Some(u) = c.colors {
            apply(
                &m.colors,
                &mut self.colors,
                u,
                self.keys.colors.as_deref().unwrap(),
            );
        }
        let t1 = Instant::now();
        if c.geometry {
            let frame = raster::transform(&view, &self.positions, &self.normals);
            let vis = self.vis.get_or_insert_with(Visibility::default);
            raster::raster_into(
                &view,
                &frame.screen,
                &m.triangles,
                &mut self.depth_keys,
                vis,
            );
            self.surfaces.update(&frame, &m.triangles, vis);
            self.frame = Some(frame);
        }
        let t2 = Instant::now();
        self.timings.instance += t1 - t0;
        self.timings.raster += t2 - t1;
        (view, c.shading)
    }

    /// The per-pixel buffers of a rendering (for pictures and EXR layers).
    pub fn buffers(
        &mut self,
        scene: &Scene,
        positions: &[f64],
        colors: &[f64],
    ) -> super::layers::Buffers {
        let (view, _) = self.update(scene, positions, colors);
        let (frame, vis) = (self.frame.as_ref().unwrap(), self.vis.as_ref().unwrap());
        let m = &self.morphable;
        let pixels = (0..vis.ids.len())
            .map(|i| shade::shade_pixel(&view, frame, &self.colors, &m.triangles, vis, i))
            .collect();
        super::layers::Buffers {
            width: vis.width as u32,
            height: vis.height as u32,
            pixels,
        }
    }

    /// ln p(photo | face) and its gradient with respect to the position and colour coefficients
    /// and the light, at the current visibility (see `gradient`).
    pub fn gradient(
        &mut self,
        scene: &Scene,
        positions: &[f64],
        colors: &[f64],
    ) -> Result<(f64, Coefficients)> {
        let e = self.evaluate(scene, positions, colors)?;
        let m = self.morphable.clone();
        let view = View::new(scene, m.triangles.len(), m.vertex_count(), &self.pixel);
        let g = super::gradient::gradient(&super::gradient::Inputs {
            view: &view,
            frame: self.frame.as_ref().unwrap(),
            positions: &self.positions,
            colors: &self.colors,
            triangles: &m.triangles,
            adjacency: &self.adjacency,
            vis: self.vis.as_ref().unwrap(),
            target: &self.target,
        });
        Ok((
            e.log_likelihood,
            Coefficients {
                positions: super::gradient::coefficients(&m.positions, &g.positions),
                colors: super::gradient::coefficients(&m.colors, &g.colors),
                light: g.light,
                rotation: g.rotation,
                translation: g.translation,
            },
        ))
    }

    pub fn visibility(&self) -> Option<&Visibility> {
        self.vis.as_ref()
    }
}

impl Renderer for CpuRenderer {
    fn evaluate(&mut self, scene: &Scene, positions: &[f64], colors: &[f64]) -> Result<Evaluation> {
        let (view, reshade) = self.update(scene, positions, colors);
        self.timings.evaluations += 1;
        if let (false, Some(last)) = (reshade, self.last) {
            return Ok(last);
        }
        let t = Instant::now();
        let (sum, n) = shade::face_sum(&view, &self.colors, &self.surfaces, &self.target);
        self.timings.shade += t.elapsed();
        let e = Evaluation {
            log_likelihood: self.target.background_sum + sum,
            face_pixels: n,
        };
        self.last = Some(e);
        Ok(e)
    }

    fn timings(&self) -> Timings {
        self.timings
    }

    fn backend(&self) -> String {
        "CPU twin".into()
    }
}
