//! The fitting image at a fraction of its resolution, rendered on the CPU twin: the least-squares
//! light and colour and the MAP steps' gradients need every pixel's buffers, not the device's
//! sums, and a fraction of the pixels serves them at a fraction of the cost.

use super::face::{position_coefficients, FitModel};
use super::params::Parameters;
use crate::error::Result;
use crate::render::engine::{Coefficients, CpuRenderer};
use crate::render::layers::Buffers;
use crate::render::likelihood::{PixelModel, Target};
use crate::render::scene::Scene;
use image::RgbImage;
use std::sync::Arc;

pub struct Reduced {
    pub renderer: CpuRenderer,
    /// Fitting pixels per reduced pixel, along each axis.
    pub factor: u32,
    ranks: (usize, usize),
}

impl Reduced {
    pub fn new(model: &FitModel, image: &RgbImage, pixel: PixelModel, factor: u32) -> Self {
        let (w, h) = image.dimensions();
        let small = if factor > 1 {
            image::imageops::resize(
                image,
                (w / factor).max(1),
                (h / factor).max(1),
                image::imageops::FilterType::Triangle,
            )
        } else {
            image.clone()
        };
        Reduced {
            renderer: CpuRenderer::new(
                model.morphable.clone(),
                Arc::new(Target::new(&small)),
                pixel,
            ),
            factor,
            ranks: (model.shape_rank, model.expression_rank),
        }
    }

    /// Fitting pixels each reduced pixel stands for.
    pub fn area(&self) -> f64 {
        (self.factor * self.factor) as f64
    }

    fn scene(&self, p: &Parameters) -> (Scene, Vec<f64>) {
        let mut scene = p.scene;
        scene.camera = scene.camera.scaled(1.0 / self.factor as f64);
        let (s, e) = self.ranks;
        (scene, position_coefficients(s, e, &p.shape, &p.expression))
    }

    pub fn buffers(&mut self, p: &Parameters) -> Buffers {
        let (scene, a) = self.scene(p);
        self.renderer.buffers(&scene, &a, &p.color)
    }

    /// ln p(reduced image | face) and its gradient (`CpuRenderer::gradient`).
    pub fn gradient(&mut self, p: &Parameters) -> Result<(f64, Coefficients)> {
        let (scene, a) = self.scene(p);
        self.renderer.gradient(&scene, &a, &p.color)
    }
}
