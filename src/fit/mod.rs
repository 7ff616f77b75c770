//! Fitting a model to a photo (analysis by synthesis). So far: the folder a fit leaves behind,
//! which the viewer shows.

pub mod result;
