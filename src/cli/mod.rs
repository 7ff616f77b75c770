//! The `facemorph` commands. Each file turns arguments into library calls and prints what a user
//! needs to see; the work itself lives in the stages.

pub mod bench;
pub mod files;
pub mod info;
pub mod posterior;
pub mod pictures;
pub mod prior;
pub mod register;
pub mod relabel;
pub mod reference;
pub mod sample;
