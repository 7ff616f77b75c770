//! The `facemorph` commands: each file holds one command's arguments (clap) and prints what a user
//! needs to see; the work itself is a call into the library.

pub mod bench;
pub mod build_model;
pub mod eval;
pub mod expressions;
pub mod fit;
pub mod ict;
pub mod info;
pub mod landmark_mapping;
pub mod landmarks;
pub mod posterior;
pub mod prior;
pub mod reference;
pub mod register;
pub mod relabel;
pub mod sample;
pub mod view;
