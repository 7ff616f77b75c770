//! Registration (paper Algorithm 1): fit a low-rank GP face model to a target surface by MAP
//! estimation of its coefficients, with landmark and line-landmark posteriors and a schedule of
//! decreasing regularisation with outlier and hole rejection.

pub mod algorithm;
pub mod batch;
pub mod borders;
pub mod expressions;
pub mod huber;
pub mod landmark_term;
pub mod lbfgs;
pub mod lines;
pub mod objective;
pub mod precondition;
pub mod schedule;
pub mod transfer;

pub use algorithm::{
    register, register_with_progress, Align, Input, Options, Registration, Report,
};
