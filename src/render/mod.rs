//! Rendering: a small CPU preview rasterizer for looking at meshes as PNG contact sheets.
pub mod preview;
