//! The fit's settings as command-line options, shared by `facemorph fit` and `bench fit`.

use super::run::{Options, IMAGE_WEIGHT};
use crate::error::{Error, Result};
use crate::flags;
use crate::gpu::Backend;
use crate::render::likelihood::{PixelModel, OCCLUSION};
use std::path::PathBuf;

#[derive(clap::Args, Clone, Debug, serde::Serialize)]
pub struct Settings {
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value_t = 5000, value_parser = flags::count(0, MAX_STEPS))]
    pub landmark_steps: usize,
    #[arg(long, default_value_t = 10000, value_parser = flags::count(0, MAX_STEPS))]
    pub image_steps: usize,
    /// Fitting image side (px, 32–4096).
    #[arg(long, default_value_t = 384, value_parser = flags::int::<u32>(32, MAX_SIZE), allow_negative_numbers = true)]
    pub size: u32,
    /// The landmarks' box's longer side in the fitting image (px, at least 8 and below --size).
    #[arg(long, default_value_t = 256.0, value_parser = flags::float(8.0, MAX_SIZE as f64), allow_negative_numbers = true)]
    pub face_px: f64,
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: Backend,
    /// Vertices of the mesh the chains render (the model decimated; 0 = the model's own; else at
    /// least 100).
    #[arg(long, default_value_t = 15000, value_parser = flags::zero_or(100, 10_000_000))]
    pub fitting_vertices: usize,
    /// Weight of the image term in the posterior (1: every pixel an independent observation, as
    /// scalismo-faces; the default counts about one per 20 pixels, as neighbouring pixels' misfits
    /// go together).
    #[arg(long, default_value_t = IMAGE_WEIGHT, value_parser = flags::positive(1000.0), allow_negative_numbers = true)]
    pub image_weight: f64,
    /// L-BFGS steps on shape, expression, colour, light and pose between the chains, with the
    /// image term's gradient (0: the chains alone, the default).
    #[arg(long, default_value_t = Options::default().refine_iterations, value_parser = flags::count(0, 100_000))]
    pub refine_steps: usize,
    /// Prior probability that a face pixel is hidden (hair, hands, glasses): such a pixel costs
    /// −ln ρ instead of pulling the face away; 0: the whole face is visible.
    #[arg(long, default_value_t = OCCLUSION, value_parser = occlusion, allow_negative_numbers = true)]
    pub occlusion: f64,
    /// Let the image chain move shape and expression too (by default the shape is the landmark
    /// fit's and the image chain fits pose, camera, light and colour: on real geometry the image
    /// term's shape was the worse one, see `fit::run::IMAGE_SHAPE`).
    #[arg(long)]
    pub image_shape: bool,
}

/// The largest `--size` (px): a 4096² fitting image already takes gigabytes in the renderer.
pub const MAX_SIZE: u32 = 4096;
/// The most steps a chain may take (100 times the image chain's default; every step is kept in
/// the chain's log, about 64 bytes, and written to chain.csv).
pub const MAX_STEPS: usize = 1_000_000;

/// Memory a fit takes per pixel of the fitting image (rasterization buffers, the photo and its
/// background density, the covered pixels' surfaces, the written layers): twice the measured
/// ~50 bytes (peak RSS 78 MB at --size 1024, 236 MB at 2048, CPU twin).
pub const BYTES_PER_PIXEL: u64 = 100;

/// The memory the system can give this process (Linux's MemAvailable), if known.
fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// The occlusion prior: a probability in [0, 1) (the message as `PixelModel::check` says it).
fn occlusion(s: &str) -> std::result::Result<f64, String> {
    let v = flags::float(f64::MIN, f64::MAX)(s)?;
    if (0.0..1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("a probability in [0, 1), not {s}"))
    }
}

impl Settings {
    /// What the flags' own ranges cannot say: the landmarks' box must fit in the image.
    pub fn check(&self) -> Result<()> {
        if self.face_px >= self.size as f64 {
            return Err(Error::usage(format!(
                "--face-px {} must be smaller than --size {} (the landmarks' box inside the fitting image)",
                self.face_px, self.size
            )));
        }
        let need = BYTES_PER_PIXEL * (self.size as u64).pow(2);
        if let Some(free) = available_memory() {
            if need > free {
                return Err(Error::usage(format!(
                    "--size {}: a fit at this size needs about {:.1} GB of memory, more than the \
                     {:.1} GB available",
                    self.size,
                    need as f64 / 1e9,
                    free as f64 / 1e9
                )));
            }
        }
        Ok(())
    }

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
            image_shape: self.image_shape,
            pixel: PixelModel {
                occlusion: self.occlusion,
                ..Default::default()
            },
            ..Options::default()
        }
    }
}
