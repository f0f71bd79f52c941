//! The DP reference of the PMP and strategy tests: the certified DP of a
//! cycle's tables, its status checked, and its proven lower bound.

use emsbench::cycle::DriveCycle;
use emsbench::model::{CandidateTable, Model};
use emsbench::solver::{solve_certified, DpSettings, DpSolution, DpStatus, Problem};

/// The certified DP of `c` on `model` at SoC spacing `step` (asserted
/// `optimal`, `label` naming the case).
pub fn certified_dp(
    model: &Model,
    c: &DriveCycle,
    tables: &[CandidateTable],
    step: f64,
    label: &str,
) -> DpSolution {
    let p = Problem::from_tables(model, c, tables, step);
    let dp = solve_certified(
        &p,
        &DpSettings {
            soc_step: step,
            ..DpSettings::default()
        },
        None,
        &|_| {},
    )
    .unwrap();
    assert_eq!(dp.status, DpStatus::Optimal, "{label}");
    dp
}

/// The DP's proven lower bound \[g\] (asserted available).
#[allow(dead_code)] // not every test that solves the DP reads its bound
pub fn lower_bound_g(dp: &DpSolution, label: &str) -> f64 {
    dp.certificate
        .as_ref()
        .and_then(|c| c.lower_bound_g())
        .unwrap_or_else(|| panic!("{label}: no lower bound"))
}
