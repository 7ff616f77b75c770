//! facemorph-viewer: an egui viewer for the files facemorph reads and writes.
//!
//! [`doc`] loads files (no UI), [`scene`] says what to draw, [`camera`] how to look at it,
//! [`render3d`] draws it with wgpu (`shaders/mesh.wgsl`), [`app`] is the egui application.

pub mod app;
pub mod camera;
pub mod doc;
pub mod render3d;
pub mod scene;

pub use app::Viewer;
