//! The command line's outcomes that are not plain errors, and their exit
//! statuses: 2 for a result that is not an optimum (or failed cases, written
//! beside the others), 3 for benchmark regressions, 130 for an interrupted run.

use std::process::ExitCode;

/// Marker error: benchmarks got slower (exit status 3).
#[derive(Debug, thiserror::Error)]
#[error("{0} benchmark(s) more than {1:.0} % slower than the previous run on this machine (listed above)")]
pub struct Regressed(pub usize, pub f64);

/// Marker error: the run was interrupted (exit status 130, finished cases kept).
#[derive(Debug, thiserror::Error)]
#[error("interrupted: the finished cases and the report are written; skipped cases are marked `skipped`")]
pub struct Interrupted;

/// Marker error: some cases failed (exit status 2; the others are in the report).
#[derive(Debug, thiserror::Error)]
#[error(
    "{0} case(s) failed (listed above, and as rows with their status in the summary and report)"
)]
pub struct CasesFailed(pub usize);

/// Marker error: the problem is infeasible or the target unreachable (exit
/// status 2, message printed).
#[derive(Debug, thiserror::Error)]
#[error("the problem is infeasible (see the reason above)")]
pub struct Infeasible;

/// An outcome that is not an error of the input but not a result either (an
/// infeasible problem, a solver that ended without the optimum): its message, and
/// exit status 2 after the files are written.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Exit2(pub String);

/// Prints the error (if any) and gives the process's exit status.
pub fn code(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is::<Interrupted>() => {
            eprintln!("{e:#}");
            ExitCode::from(130)
        }
        Err(e) if e.is::<Regressed>() => {
            eprintln!("error: {e:#}");
            ExitCode::from(3)
        }
        Err(e) if e.is::<Infeasible>() || e.is::<Exit2>() || e.is::<CasesFailed>() => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
