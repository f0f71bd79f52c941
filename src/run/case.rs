//! One case of a run: a cycle × method, its status and summary row, and how it
//! runs on the cycle's shared candidate tables.

use std::time::Instant;

use serde::Serialize;

use crate::cycle::DriveCycle;
use crate::error::StrategyError;
use crate::model::{CandidateTable, Model};
use crate::sim::{simulate_tables, Metrics, SimOptions, Trajectory};
use crate::solver::{self, DpSettings, DpStatus, PmpSettings, Problem};

use super::registry::Method;
use super::RunSpec;

/// How a case ended; serialised as its snake-case name (`ok`, `target_missed`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CaseStatus {
    /// Solved or simulated; a valid row.
    Ok,
    /// The problem has no solution (the car cannot follow the cycle, the target
    /// cannot be reached).
    Infeasible,
    /// The method failed (a solver error, a refused allocation, a bad setting).
    Error,
    /// Not started: the run was interrupted.
    Skipped,
    /// PMP: no `s0` reaches the target.
    Unreachable,
    /// PMP: the shooting ran out of simulations.
    IterationLimit,
    /// PMP: converged, but the final SoC misses the target's tolerance.
    TargetMissed,
    /// PMP: the path rides a SoC limit, where a constant co-state is not the
    /// optimum.
    StateConstrained,
    /// The vehicle cannot follow the cycle (a step asks for more than its
    /// powertrain gives, whatever the control): a limit of the car, said with
    /// the step and the shortfall, not a failure of the method.
    CannotFollow,
}

impl CaseStatus {
    /// The name as in the summary.
    pub fn as_str(self) -> &'static str {
        match self {
            CaseStatus::Ok => "ok",
            CaseStatus::Infeasible => "infeasible",
            CaseStatus::Error => "error",
            CaseStatus::Skipped => "skipped",
            CaseStatus::Unreachable => "unreachable",
            CaseStatus::IterationLimit => "iteration_limit",
            CaseStatus::TargetMissed => "target_missed",
            CaseStatus::StateConstrained => "state_constrained",
            CaseStatus::CannotFollow => "cannot_follow",
        }
    }

    /// Whether the row is a valid result.
    pub fn is_ok(self) -> bool {
        self == CaseStatus::Ok
    }

    /// Whether the case failed: no result (an error, an infeasible problem, an
    /// unreachable target, the shooting's simulations used up). A case an
    /// interrupted run skipped is neither (the run says it was interrupted). A
    /// PMP result that ended off its tolerance or on a SoC limit, and a cycle
    /// the vehicle cannot follow, are findings, said as such, not failures.
    pub fn is_failure(self) -> bool {
        !matches!(
            self,
            CaseStatus::Ok
                | CaseStatus::TargetMissed
                | CaseStatus::StateConstrained
                | CaseStatus::Skipped
                | CaseStatus::CannotFollow
        )
    }

    /// The status of a PMP solution.
    pub fn of_pmp(status: &solver::PmpStatus) -> Self {
        match status {
            solver::PmpStatus::Optimal | solver::PmpStatus::Inactive => CaseStatus::Ok,
            solver::PmpStatus::Unreachable { .. } => CaseStatus::Unreachable,
            solver::PmpStatus::IterationLimit => CaseStatus::IterationLimit,
            solver::PmpStatus::TargetMissed { .. } => CaseStatus::TargetMissed,
            solver::PmpStatus::StateConstrained { .. } => CaseStatus::StateConstrained,
        }
    }
}

impl std::fmt::Display for CaseStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One row of the summary: a cycle × strategy case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// Cycle.
    pub cycle: String,
    /// Strategy.
    pub strategy: String,
    /// How the case ended.
    pub status: CaseStatus,
    /// The message of a failed case.
    pub message: Option<String>,
    /// Distance \[km\].
    pub distance_km: Option<f64>,
    /// Fuel \[g\].
    pub fuel_g: Option<f64>,
    /// Fuel [L/100 km].
    pub fuel_l_per_100km: Option<f64>,
    /// Corrected fuel \[g\].
    pub fuel_corrected_g: Option<f64>,
    /// Final SoC.
    pub soc_final: Option<f64>,
    /// Gap of the corrected fuel to the DP [%]; `None` for the DP itself or when
    /// the cycle has no DP result.
    pub gap_pct: Option<f64>,
    /// Gap of the corrected fuel to the DP \[g\] (meaningful where the DP burns
    /// little or no fuel and a percentage is not).
    pub gap_g: Option<f64>,
    /// The cycle's proven lower bound on the optimum \[g\] (the certified DP's;
    /// on every row of the cycle): the DP's fuel and this bracket the optimum.
    pub dp_lower_g: Option<f64>,
    /// The most the gap to the optimum can be [%]: the corrected fuel against
    /// the lower bound (the gap to the optimum lies in `gap_pct..=gap_max_pct`).
    pub gap_max_pct: Option<f64>,
    /// The corrected fuel is below the proven lower bound: a defect (of the
    /// bound or of the model's one candidate table), flagged in the report and
    /// the exit status.
    pub below_bound: bool,
    /// Battery losses \[kJ\].
    pub battery_loss_kj: Option<f64>,
    /// Ah throughput.
    pub ah_throughput: Option<f64>,
    /// Engine starts.
    pub engine_starts: Option<usize>,
    /// EV share of the distance.
    pub ev_share: Option<f64>,
    /// The strategy's mean equivalence factor, if it has one.
    pub s_mean: Option<f64>,
    /// PMP: the optimal `s0`.
    pub s0: Option<f64>,
    /// Wall time of the case \[s\].
    pub runtime_s: f64,
}

/// A finished case: its row and, when it ran, its trajectory.
#[derive(Debug, Clone)]
pub struct Case {
    /// The summary row.
    pub row: Row,
    /// The trajectory, if the case ran.
    pub trajectory: Option<Trajectory>,
}

fn row_from(m: &Metrics, status: CaseStatus, s0: Option<f64>, runtime_s: f64) -> Row {
    Row {
        cycle: m.cycle.clone(),
        strategy: m.strategy.clone(),
        status,
        message: None,
        distance_km: Some(m.distance_km),
        fuel_g: Some(m.fuel_g),
        fuel_l_per_100km: Some(m.fuel_l_per_100km),
        fuel_corrected_g: Some(m.fuel_corrected_g),
        soc_final: Some(m.soc_final),
        gap_pct: None,
        gap_g: None,
        dp_lower_g: None,
        gap_max_pct: None,
        below_bound: false,
        battery_loss_kj: Some(m.battery_loss_kj),
        ah_throughput: Some(m.ah_throughput),
        engine_starts: Some(m.engine_starts),
        ev_share: Some(m.ev_share),
        s_mean: m.s_mean,
        s0,
        runtime_s,
    }
}

pub(super) fn failed(
    cycle: &str,
    strategy: &str,
    status: CaseStatus,
    message: String,
    runtime_s: f64,
) -> Case {
    Case {
        row: Row {
            cycle: cycle.to_string(),
            strategy: strategy.to_string(),
            status,
            message: Some(message),
            distance_km: None,
            fuel_g: None,
            fuel_l_per_100km: None,
            fuel_corrected_g: None,
            soc_final: None,
            gap_pct: None,
            gap_g: None,
            dp_lower_g: None,
            gap_max_pct: None,
            below_bound: false,
            battery_loss_kj: None,
            ah_throughput: None,
            engine_starts: None,
            ev_share: None,
            s_mean: None,
            s0: None,
            runtime_s,
        },
        trajectory: None,
    }
}

/// Runs one strategy on one cycle's shared tables.
pub(super) fn run_case(
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    strategy: &str,
    spec: &RunSpec,
) -> Case {
    let started = Instant::now();
    let opts = SimOptions::default();
    let name = &cycle.name();
    let elapsed = || started.elapsed().as_secs_f64();
    let Some(method) = spec.registry.get(strategy) else {
        let e = StrategyError::Unknown {
            name: strategy.to_string(),
            available: spec.registry.names().join(", "),
        };
        return failed(name, strategy, CaseStatus::Error, e.to_string(), elapsed());
    };
    match method {
        Method::Dp => {
            let settings = DpSettings {
                soc_step: spec.soc_step,
                max_memory_bytes: spec.max_memory_bytes,
                tolerance: spec.tolerance,
                temperature_step_k: spec.temperature_step_k,
                ..DpSettings::default()
            };
            let p = Problem::from_tables(model, cycle, tables, spec.soc_step);
            match solver::solve_dp_and_replay(&p, model, cycle, tables, &settings, &|_| {}, started)
            {
                Ok(solver::DpRun {
                    run: Some(r),
                    solution,
                }) => {
                    let mut row = row_from(&r.metrics, CaseStatus::Ok, None, elapsed());
                    let cert = solution.certificate.as_ref();
                    row.dp_lower_g = cert.and_then(|c| c.lower_bound_g());
                    row.message = match (cert.and_then(|c| c.unavailable()), solution.bracket_g()) {
                        (Some(why), _) => Some(format!("no lower bound: {why}")),
                        (None, Some(b)) if spec.tolerance.is_some() && !solution.certified() => {
                            Some(format!(
                                "not certified: the bracket is {b:.2} g ({:.2} %) after {} refinement(s), beyond the tolerance",
                                solution.bracket_pct().unwrap_or(f64::INFINITY),
                                cert.map_or(0, |c| c.refinements)
                            ))
                        }
                        _ => None,
                    };
                    Case {
                        row,
                        trajectory: Some(r.trajectory),
                    }
                }
                Ok(solver::DpRun { solution, .. }) => {
                    let message = match &solution.status {
                        DpStatus::Infeasible {
                            step,
                            time_s,
                            reason,
                        } => format!("{reason} (step {step}, t = {time_s:.1} s)"),
                        DpStatus::Optimal => "no replay".to_string(),
                    };
                    failed(name, strategy, CaseStatus::Infeasible, message, elapsed())
                }
                Err(e) => failed(name, strategy, CaseStatus::Error, e.to_string(), elapsed()),
            }
        }
        Method::Pmp => {
            match solver::shoot_pmp(model, cycle, tables, &PmpSettings::default(), &opts) {
                Ok(sol) => {
                    let status = CaseStatus::of_pmp(&sol.status);
                    let mut row = row_from(&sol.run.metrics, status, Some(sol.s0), elapsed());
                    if !sol.status.is_optimal() {
                        // Not a reference: the report lists it with the reason, and
                        // its s0 stays out of the equivalence-factor validation.
                        row.message = Some(format!(
                        "PMP shooting ended `{}` after {} simulations: SoC_N − target = {:+.5} \
                         (tolerance {:.0e}); s0 {:.5} is not the optimal co-state",
                        sol.status.as_str(),
                        sol.iterations,
                        sol.soc_residual,
                        sol.soc_tolerance,
                        sol.s0
                    ));
                    }
                    Case {
                        row,
                        trajectory: Some(sol.run.trajectory),
                    }
                }
                Err(e) => failed(name, strategy, CaseStatus::Error, e.to_string(), elapsed()),
            }
        }
        Method::Causal(factory) => match factory(&spec.settings) {
            Ok(mut s) => match simulate_tables(model, cycle, tables, s.as_mut(), &opts, started) {
                Ok(r) => {
                    let mut row = row_from(&r.metrics, CaseStatus::Ok, None, elapsed());
                    // The registered name, whatever the controller calls itself:
                    // it names the row, the trajectory file and the report's series.
                    row.strategy = strategy.to_string();
                    Case {
                        row,
                        trajectory: Some(r.trajectory),
                    }
                }
                Err(e) => failed(name, strategy, CaseStatus::Error, e.to_string(), elapsed()),
            },
            Err(e) => failed(name, strategy, CaseStatus::Error, e.to_string(), elapsed()),
        },
    }
}
