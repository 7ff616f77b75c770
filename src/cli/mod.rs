//! The `facemorph` commands. Each file turns arguments into library calls and prints what a user
//! needs to see; the work itself lives in the stages.

pub mod bench;
pub mod eval;
pub mod expressions;
pub mod files;
pub mod ict;
pub mod info;
pub mod pictures;
pub mod posterior;
pub mod prior;
pub mod reference;
pub mod register;
pub mod relabel;
pub mod sample;
pub mod view;
