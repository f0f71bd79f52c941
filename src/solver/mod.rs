//! Solvers for the optimal-control problem of a known cycle.

pub mod dp;
pub mod pmp;
pub mod problem;
pub mod report;

pub use dp::{
    grid_tolerance, memory_estimate, solve as solve_dp, DpError, DpSettings, DpSolution, DpStatus,
};
pub use pmp::{shoot as shoot_pmp, PmpPolicy, PmpSettings, PmpSolution, PmpStatus};
pub use problem::{Problem, ProblemError, ProblemFile};
pub use report::{peak_memory_mb, DpReport, PmpReport, ShootingRun};

use crate::cycle::DriveCycle;
use crate::model::{CandidateTable, Model};
use crate::sim::{simulate_tables, Replay, SimOptions, SimResult};

/// The DP's optimum on a cycle and, when there is one, its replay through the
/// forward simulator: the trajectory with operating points and the metrics of
/// every strategy, from the same candidate tables.
#[derive(Debug, Clone)]
pub struct DpRun {
    /// The solver's result.
    pub solution: DpSolution,
    /// The replayed optimum (`None` when the problem is infeasible).
    pub run: Option<SimResult>,
}

/// Why a DP run did not finish.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DpRunError {
    /// The solve was refused (grid, memory).
    #[error(transparent)]
    Solve(#[from] DpError),
    /// The replay of the optimum failed.
    #[error("replaying the DP's optimum: {0}")]
    Replay(#[from] crate::error::SimError),
}

/// Solves the DP problem `problem` (built from `tables` of `cycle`, as
/// [`Problem::from_tables`] does) and replays its optimum: the one
/// solve-and-replay of the code base (`emsbench dp`, `emsbench run` and library
/// users call it). `started` is when the caller began, for the runtime.
pub fn solve_dp_and_replay(
    problem: &Problem,
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    settings: &DpSettings,
    progress: &(dyn Fn(usize) + Sync),
    started: std::time::Instant,
) -> Result<DpRun, DpRunError> {
    let solution = solve_dp(problem, settings, progress)?;
    let run = match solution.status {
        DpStatus::Optimal => {
            let mut replay = Replay::new(
                "dp",
                solution.path.clone(),
                solution.lambda.clone(),
                solution.s.clone(),
            );
            Some(simulate_tables(
                model,
                cycle,
                tables,
                &mut replay,
                &SimOptions::default(),
                started,
            )?)
        }
        DpStatus::Infeasible { .. } => None,
    };
    Ok(DpRun { solution, run })
}
