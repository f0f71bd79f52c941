//! Solvers for the optimal-control problem of a known cycle.

pub mod dp;
pub mod pmp;
pub mod problem;

pub use dp::{
    grid_tolerance, memory_estimate, solve as solve_dp, DpError, DpSettings, DpSolution, DpStatus,
};
pub use pmp::{shoot as shoot_pmp, PmpPolicy, PmpSettings, PmpSolution, PmpStatus};
pub use problem::{Problem, ProblemError, ProblemFile};
