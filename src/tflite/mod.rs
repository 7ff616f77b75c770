//! A small TensorFlow Lite interpreter in plain Rust, for Google MediaPipe's face detector
//! (`face_detection_short_range.tflite`) and face landmarker (`face_landmark.tflite`), which
//! `scripts/fetch-landmarker` puts in `data/mediapipe/`. It reads the FlatBuffers file with its
//! own bounds-checked reader ([`flatbuffer`], [`schema`]) and runs the float ops these models
//! use — CONV_2D, DEPTHWISE_CONV_2D, MAX_POOL_2D, ADD, PRELU, RELU, PAD, RESHAPE,
//! CONCATENATION, and DEQUANTIZE of FLOAT16 weights (done once at load) — with TFLite's
//! semantics, in f32, NHWC ([`conv`], [`ops`], [`padding`], [`gemm`], [`simd`]); `plan.rs`
//! turns the file into the list of kernels [`Model::run`] executes. A corrupt or unsupported
//! file is a one-line error naming the file and the problem. `tests/tflite_oracle.rs` checks
//! both models against Google's own runtime.
//!
//! ```no_run
//! use facemorph::tflite::{Model, Tensor};
//! let m = Model::read("data/mediapipe/face_detection_short_range.tflite".as_ref())?;
//! let image = Tensor::zeros(m.inputs()[0].shape.clone());
//! let out = m.run(&[image])?; // regressors [1, 896, 16], classificators [1, 896, 1]
//! # Ok::<(), facemorph::Error>(())
//! ```

pub mod conv;
pub mod flatbuffer;
pub mod gemm;
pub mod model;
pub mod ops;
pub mod padding;
mod plan;
pub mod schema;
pub mod simd;

pub use model::{Model, Port};

use crate::error::Error;
use crate::Result;

/// A dense f32 tensor, row-major (NHWC for images).
#[derive(Clone, Debug, PartialEq)]
pub struct Tensor {
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

impl Tensor {
    /// A tensor whose data fits its shape.
    pub fn new(shape: Vec<usize>, data: Vec<f32>) -> Result<Tensor> {
        let n: usize = shape.iter().product();
        if data.len() != n {
            return Err(Error::msg(format!(
                "{} values for a tensor of shape {shape:?} ({n} elements)",
                data.len()
            )));
        }
        Ok(Tensor { shape, data })
    }

    pub fn zeros(shape: Vec<usize>) -> Tensor {
        let n = shape.iter().product();
        Tensor {
            shape,
            data: vec![0.0; n],
        }
    }
}
