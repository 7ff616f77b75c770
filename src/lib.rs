//! facemorph: Gaussian-process morphable face models on WebGPU.
//!
//! The library is the whole pipeline; the `facemorph` binary (`src/main.rs`, `src/cli/`) only
//! parses arguments and prints, and the viewer is a separate crate on top.
//!
//! # Layers
//! A module may use only modules on lower layers, never one on its own layer or above, so stages
//! never import each other in a loop. `tests/layering.rs` reads this list and checks every
//! `crate::` path in `src/` against it.
//!
//! ```text
//! layer 1: error
//! layer 2: vec3 stats output similarity dense view flags photo
//! layer 3: gpu
//! layer 4: mesh tflite
//! layer 5: landmarks statismo
//! layer 6: kernel closest_point render landmarker
//! layer 7: gp
//! layer 8: register
//! layer 9: eval model
//! layer 10: datasets
//! layer 11: fit describe
//! layer 12: bench
//! ```
//!
//! `gpu` is the device only; each GPU stage lives in its stage's module beside its CPU twin
//! (`kernel::matrix`, `closest_point::gpu`), with the WGSL in `shaders/`.

pub mod bench;
pub mod closest_point;
pub mod datasets;
pub mod dense;
pub mod describe;
pub mod error;
pub mod eval;
pub mod fit;
pub mod flags;
pub mod gp;
pub mod gpu;
pub mod kernel;
pub mod landmarker;
pub mod landmarks;
pub mod mesh;
pub mod model;
pub mod output;
pub mod photo;
pub mod register;
pub mod render;
pub mod similarity;
pub mod statismo;
pub mod stats;
pub mod tflite;
pub mod vec3;
pub mod view;

pub use error::{Error, Result};
