//! facemorph: Gaussian-process morphable face models on WebGPU.
//!
//! Stages, each depending only on those before it:
//! `mesh`/`landmarks` → `kernel` → `gp` → `model` → `render`, plus `gpu` (device and GPU stages).

pub mod cli;
pub mod closest_point;
pub mod error;
pub mod fit;
pub mod gp;
pub mod gpu;
pub mod kernel;
pub mod landmarks;
pub mod mesh;
pub mod model;
pub mod reference;
pub mod register;
pub mod render;
pub mod statismo;

pub use error::{Error, Result};
