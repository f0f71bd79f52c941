//! Solvers for the optimal-control problem of a known cycle.

pub mod dp;
pub mod pmp;
pub mod problem;
pub mod report;
pub mod thermal;

pub use dp::{
    memory_estimate, solve as solve_dp, solve_certified, Certificate, CertifyError, CostToGo,
    DpError, DpSettings, DpSolution, DpStatus, LowerBound, SlowCostToGo, Tolerance, Unavailable,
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

/// Solves `problem` as its settings say: over SoC × engine temperature where
/// the problem has an engine thermal model and `settings.temperature_step_k`
/// a spacing (the n-state DP), else the one-state DP, certified with
/// `settings.certify` (refined to `settings.tolerance`). The one dispatch of
/// `emsbench dp --cycle`, `dp --problem`, `run` and Python.
pub fn solve_problem(
    problem: &Problem,
    settings: &DpSettings,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<DpSolution, DpRunError> {
    let temperature = settings
        .temperature_step_k
        .and_then(|step| thermal::EngineTemperature::new(problem, step));
    Ok(if let Some(slow) = &temperature {
        // A car with an engine thermal model: the temperature is a DP state.
        dp::solve_with_slow_states(problem, settings, slow, progress)?
    } else if settings.certify {
        solve_certified(problem, settings, settings.tolerance, progress)?
    } else {
        solve_dp(problem, settings, progress)?
    })
}

/// Why a DP run did not finish.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DpRunError {
    /// The solve was refused (grid, memory).
    #[error(transparent)]
    Solve(#[from] DpError),
    /// The certified solve stopped (its tolerance, or memory before it).
    #[error(transparent)]
    Certify(#[from] CertifyError),
    /// The replay of the optimum failed.
    #[error("replaying the DP's optimum: {0}")]
    Replay(#[from] crate::error::SimError),
}

/// Solves the DP problem `problem` (built from `tables` of `cycle`, as
/// [`Problem::from_tables`] does) and replays its optimum: the one
/// solve-and-replay of the code base (`emsbench dp`, `emsbench run` and library
/// users call it). With `settings.certify` the solve is certified (a lower
/// bound beside the path, refinement to `settings.tolerance`). `started` is
/// when the caller began, for the runtime.
pub fn solve_dp_and_replay(
    problem: &Problem,
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    settings: &DpSettings,
    progress: &(dyn Fn(usize) + Sync),
    started: std::time::Instant,
) -> Result<DpRun, DpRunError> {
    let solution = solve_problem(problem, settings, progress)?;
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

/// Why the DP on a cycle did not finish.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CycleDpError {
    /// The solve was refused (grid, memory) before anything was built.
    #[error(transparent)]
    Refused(#[from] DpError),
    /// The memory estimate of the solve.
    #[error(transparent)]
    Memory(#[from] crate::limits::MemoryError),
    /// The candidate tables could not be built (a step the car cannot follow,
    /// or their memory).
    #[error(transparent)]
    Tables(#[from] crate::model::TablesError),
    /// The replay of the optimum failed.
    #[error(transparent)]
    Run(#[from] DpRunError),
}

/// The DP on a cycle from start to end, as `emsbench dp --cycle` runs it: the
/// grid and the memory estimate checked first (nothing is built when the solve
/// would not fit), the candidate tables built within the memory limit, the
/// problem, the solve and the replay ([`solve_dp_and_replay`]). Returns the
/// problem with the run (a [`DpReport`] needs both).
pub fn dp_on_cycle(
    model: &Model,
    cycle: &DriveCycle,
    settings: &DpSettings,
    progress: &(dyn Fn(usize) + Sync),
    started: std::time::Instant,
) -> Result<(Problem, DpRun), CycleDpError> {
    let b = &model.vehicle.config.battery;
    crate::limits::check_soc_step("the SoC step", settings.soc_step, b.soc_min, b.soc_max)
        .map_err(DpError::from)?;
    dp::check_memory_for(cycle.name(), cycle.steps(), b.soc_max - b.soc_min, settings)?;
    let tables = model.tables_within(cycle, settings.max_memory_bytes)?;
    let problem = Problem::from_tables(model, cycle, &tables, settings.soc_step);
    dp::check(&problem, settings)?;
    let run = solve_dp_and_replay(&problem, model, cycle, &tables, settings, progress, started)?;
    Ok((problem, run))
}
