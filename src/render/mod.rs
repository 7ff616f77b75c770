//! Rendering. Image formation for analysis by synthesis (paper §5, scalismo-faces' names):
//! `camera`, `pose`, `sh_light`, `color_transform` make a `scene`; a `morphable` face's `instance`
//! is rasterized (`raster`) and shaded (`shade`), and the photo's `likelihood` scored, by the
//! `engine` on the device (`device`, `shaders/*.wgsl`) or its CPU twins; `layers` writes the
//! pictures and EXR buffers. Also a small CPU preview rasterizer for PNG contact sheets and
//! comparison pictures, plots and the distance colour map.
pub mod camera;
pub mod color_transform;
pub mod colormap;
pub mod device;
pub mod engine;
pub mod gradient;
pub mod instance;
pub mod layers;
pub mod likelihood;
pub mod morphable;
pub mod pictures;
pub mod plot;
pub mod pose;
pub mod preview;
pub mod raster;
pub mod scene;
pub mod sh_light;
pub mod shade;
