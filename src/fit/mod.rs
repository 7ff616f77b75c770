//! Fitting a model to a photo (analysis by synthesis, paper §5): `face` (the model as rendered),
//! `crop` (the fitting image), `background` (the pixels its background histogram counts), `init`
//! (pose from landmarks), `landmark_noise` (each landmark's uncertainty), `landmark_map` (the
//! landmark fit's maximum), `posterior`, `proposals`, `chain` (Metropolis–Hastings with
//! landmark-filtered delayed acceptance), `run` (one photo), `folder` (what a fit writes) and
//! `result` (the fit folder the viewer reads).

pub mod background;
pub mod batch;
pub mod chain;
pub mod crop;
pub mod dense_landmarks;
pub mod dense_mapping;
pub mod detected;
pub mod face;
pub mod folder;
pub mod init;
pub mod landmark_map;
pub mod landmark_noise;
pub mod params;
pub mod posterior;
pub mod proposals;
pub mod reduced;
pub mod refine;
pub mod result;
pub mod run;
pub mod settings;
