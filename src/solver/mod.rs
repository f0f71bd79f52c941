//! Solvers for the optimal-control problem of a known cycle.

pub mod dp;
pub mod problem;

pub use dp::{solve as solve_dp, DpSettings, DpSolution, DpStatus};
pub use problem::{Problem, ProblemError, ProblemFile};
