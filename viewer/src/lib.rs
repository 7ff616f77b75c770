//! facemorph-viewer: an egui viewer for the files facemorph reads and writes.
//!
//! [`doc`] loads files (no UI), [`scene`] turns them into an image with the library's CPU
//! preview renderer, [`app`] is the egui application.

pub mod app;
pub mod doc;
pub mod scene;

pub use app::Viewer;
