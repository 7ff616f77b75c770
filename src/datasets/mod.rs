//! Faces to work with: the example reference prepared from the menpo3d template, and synthetic
//! targets with known truth from the ICT FaceKit model.

pub mod facekit_model;
pub mod ict;
pub mod james;
pub mod known_truth;
pub mod reference;
