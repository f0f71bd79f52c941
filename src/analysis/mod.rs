//! Analyses on top of the solvers and strategies: least-squares fits and the
//! equivalence-factor sweep.

pub mod fit;
pub mod sweep;

pub use sweep::{sweep, sweep_chart, SweepError, SweepPoint, SweepResult, SweepSettings};
