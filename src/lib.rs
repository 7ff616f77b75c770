//! facemorph: Gaussian-process morphable face models on WebGPU.
//!
//! Stages, each depending only on those before it:
//! `mesh`/`landmarks` → `kernel` → `gp` → `model` → `render`, plus `gpu` (device and GPU stages).

pub mod error;
pub mod gpu;
pub mod kernel;
pub mod gp;
pub mod landmarks;
pub mod mesh;
pub mod render;

pub use error::{Error, Result};
