//! The fit's settings as command-line options, shared by `facemorph fit` and `bench fit`.

use super::run::{Options, IMAGE_WEIGHT};
use crate::gpu::Backend;
use crate::render::likelihood::{PixelModel, OCCLUSION};
use std::path::PathBuf;

#[derive(clap::Args, Clone, Debug)]
pub struct Settings {
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value_t = 5000)]
    pub landmark_steps: usize,
    #[arg(long, default_value_t = 10000)]
    pub image_steps: usize,
    /// Fitting image side (px).
    #[arg(long, default_value_t = 384)]
    pub size: u32,
    /// The landmarks' box's longer side in the fitting image (px).
    #[arg(long, default_value_t = 256.0)]
    pub face_px: f64,
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: Backend,
    /// Vertices of the mesh the chains render (the model decimated; 0 = the model's own).
    #[arg(long, default_value_t = 15000)]
    pub fitting_vertices: usize,
    /// Weight of the image term in the posterior (1: every pixel an independent observation, as
    /// scalismo-faces; the default counts about one per 20 pixels, as neighbouring pixels' misfits
    /// go together).
    #[arg(long, default_value_t = IMAGE_WEIGHT)]
    pub image_weight: f64,
    /// L-BFGS steps on shape, expression, colour, light and pose between the chains, with the
    /// image term's gradient (0: the chains alone, the default).
    #[arg(long, default_value_t = Options::default().refine_iterations)]
    pub refine_steps: usize,
    /// Prior probability that a face pixel is hidden (hair, hands, glasses): such a pixel costs
    /// −ln ρ instead of pulling the face away; 0: the whole face is visible.
    #[arg(long, default_value_t = OCCLUSION)]
    pub occlusion: f64,
}

impl Settings {
    /// The fit's options, landmarks mapped to model vertices by `mapping`.
    pub fn options(&self, mapping: Option<PathBuf>) -> Options {
        Options {
            landmark_steps: self.landmark_steps,
            image_steps: self.image_steps,
            seed: self.seed,
            face_px: self.face_px,
            size: self.size,
            backend: self.backend,
            mapping,
            image_weight: self.image_weight,
            refine_iterations: self.refine_steps,
            pixel: PixelModel {
                occlusion: self.occlusion,
                ..Default::default()
            },
            ..Options::default()
        }
    }
}
