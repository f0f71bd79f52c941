//! The benchmark run: every cycle × strategy on one model, scored against the DP.
//!
//! Per cycle the candidate tables are built once and shared by every strategy and
//! solver; cycles run in parallel (rayon), and within a cycle the DP is parallel
//! over grid points. A case that fails becomes a row with its status and message;
//! the others go on. Results are written by the caller ([`crate::io`]).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::cycle::{self, DriveCycle};
use crate::model::{CandidateTable, Model};
use crate::sim::{simulate_tables, Metrics, Replay, SimOptions, Trajectory};
use crate::solver::{self, DpSettings, DpStatus, PmpSettings, Problem};
use crate::strategy::{self, StrategySettings};

/// Strategies of a default run, DP first (the reference of the gaps).
pub const DEFAULT_STRATEGIES: [&str; 6] = [
    "dp",
    "pmp",
    "ecms-blended",
    "ecms-cdcs",
    "aecms",
    "rule-cdcs",
];

/// Cycles of a default run: every trip, then every standard cycle.
pub fn default_cycles() -> Vec<String> {
    cycle::trip_names()
        .chain(cycle::builtin_names().iter().copied())
        .map(str::to_string)
        .collect()
}

/// What to run.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// Cycle specifications (names, files, compositions).
    pub cycles: Vec<String>,
    /// Strategy names (`dp`, `pmp` and the causal ones).
    pub strategies: Vec<String>,
    /// DP grid spacing.
    pub soc_step: f64,
    /// Strategy settings.
    pub settings: StrategySettings,
}

/// One row of the summary: a cycle × strategy case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// Cycle.
    pub cycle: String,
    /// Strategy.
    pub strategy: String,
    /// `ok`, or what went wrong (`infeasible`, `error`, `unreachable`, `skipped`).
    pub status: String,
    /// The message of a failed case.
    pub message: Option<String>,
    /// Distance [km].
    pub distance_km: Option<f64>,
    /// Fuel [g].
    pub fuel_g: Option<f64>,
    /// Fuel [L/100 km].
    pub fuel_l_per_100km: Option<f64>,
    /// Corrected fuel [g].
    pub fuel_corrected_g: Option<f64>,
    /// Final SoC.
    pub soc_final: Option<f64>,
    /// Gap of the corrected fuel to the DP [%]; `None` for the DP itself or when
    /// the cycle has no DP result.
    pub gap_pct: Option<f64>,
    /// Gap of the corrected fuel to the DP [g] (meaningful where the DP burns
    /// little or no fuel and a percentage is not).
    pub gap_g: Option<f64>,
    /// Battery losses [kJ].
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
    /// Wall time of the case [s].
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

fn row_from(m: &Metrics, status: &str, s0: Option<f64>, runtime_s: f64) -> Row {
    Row {
        cycle: m.cycle.clone(),
        strategy: m.strategy.clone(),
        status: status.to_string(),
        message: None,
        distance_km: Some(m.distance_km),
        fuel_g: Some(m.fuel_g),
        fuel_l_per_100km: Some(m.fuel_l_per_100km),
        fuel_corrected_g: Some(m.fuel_corrected_g),
        soc_final: Some(m.soc_final),
        gap_pct: None,
        gap_g: None,
        battery_loss_kj: Some(m.battery_loss_kj),
        ah_throughput: Some(m.ah_throughput),
        engine_starts: Some(m.engine_starts),
        ev_share: Some(m.ev_share),
        s_mean: m.s_mean,
        s0,
        runtime_s,
    }
}

fn failed(cycle: &str, strategy: &str, status: &str, message: String, runtime_s: f64) -> Case {
    Case {
        row: Row {
            cycle: cycle.to_string(),
            strategy: strategy.to_string(),
            status: status.to_string(),
            message: Some(message),
            distance_km: None,
            fuel_g: None,
            fuel_l_per_100km: None,
            fuel_corrected_g: None,
            soc_final: None,
            gap_pct: None,
            gap_g: None,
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
fn run_case(
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    strategy: &str,
    spec: &RunSpec,
) -> Case {
    let started = Instant::now();
    let opts = SimOptions::default();
    let name = &cycle.name;
    let elapsed = || started.elapsed().as_secs_f64();
    match strategy {
        "dp" => {
            let p = Problem::from_tables(model, cycle, tables, spec.soc_step);
            let settings = DpSettings {
                soc_step: spec.soc_step,
                ..DpSettings::default()
            };
            let sol = solver::solve_dp(&p, &settings, &|_| {});
            if let DpStatus::Infeasible {
                step,
                time_s,
                reason,
            } = &sol.status
            {
                return failed(
                    name,
                    strategy,
                    "infeasible",
                    format!("{reason} (step {step}, t = {time_s:.1} s)"),
                    elapsed(),
                );
            }
            let mut replay = Replay::new("dp", sol.path.clone(), sol.lambda.clone(), sol.s.clone());
            match simulate_tables(model, cycle, tables, &mut replay, &opts, started) {
                Ok(r) => Case {
                    row: row_from(&r.metrics, "ok", None, elapsed()),
                    trajectory: Some(r.trajectory),
                },
                Err(e) => failed(name, strategy, "error", e.to_string(), elapsed()),
            }
        }
        "pmp" => match solver::shoot_pmp(model, cycle, tables, &PmpSettings::default(), &opts) {
            Ok(sol) => {
                let status = match sol.status {
                    solver::PmpStatus::Optimal | solver::PmpStatus::Inactive => "ok",
                    ref other => other.as_str(),
                };
                Case {
                    row: row_from(&sol.run.metrics, status, Some(sol.s0), elapsed()),
                    trajectory: Some(sol.run.trajectory),
                }
            }
            Err(e) => failed(name, strategy, "error", e.to_string(), elapsed()),
        },
        _ => match strategy::build(strategy, &spec.settings, None) {
            Ok(mut s) => match simulate_tables(model, cycle, tables, s.as_mut(), &opts, started) {
                Ok(r) => Case {
                    row: row_from(&r.metrics, "ok", None, elapsed()),
                    trajectory: Some(r.trajectory),
                },
                Err(e) => failed(name, strategy, "error", e.to_string(), elapsed()),
            },
            Err(e) => failed(name, strategy, "error", e, elapsed()),
        },
    }
}

/// Runs every cycle × strategy. `on_case` is called as each case finishes (from
/// worker threads, in no fixed order), so the caller can write it at once and
/// advance a progress bar. Once `stop` is set no new case starts; the cases not
/// started are returned with status `skipped`. Rows come back in the order of
/// `spec` (cycle-major), with `gap_pct` filled in against each cycle's DP row.
pub fn run(
    model: &Model,
    spec: &RunSpec,
    stop: &AtomicBool,
    on_case: &(dyn Fn(&Case) + Sync),
) -> Vec<Case> {
    let mut per_cycle: Vec<Vec<Case>> = spec
        .cycles
        .par_iter()
        .map(|c| {
            let started = Instant::now();
            // Every strategy of the cycle ends with the same status and message.
            let all = |status: &str, msg: String, secs: f64| -> Vec<Case> {
                spec.strategies
                    .iter()
                    .map(|s| failed(c, s, status, msg.clone(), secs))
                    .collect()
            };
            if stop.load(Ordering::Relaxed) {
                return all("skipped", "interrupted before it started".to_string(), 0.0);
            }
            let prepared = cycle::resolve(c)
                .map_err(|e| ("error", e.to_string()))
                .and_then(|cy| match model.tables(&cy) {
                    Ok(t) => Ok((cy, t)),
                    Err(e) => Err(("infeasible", e.to_string())),
                });
            let (cycle, tables) = match prepared {
                Ok(p) => p,
                Err((status, msg)) => {
                    let cases = all(status, msg, started.elapsed().as_secs_f64());
                    cases.iter().for_each(on_case);
                    return cases;
                }
            };
            spec.strategies
                .iter()
                .map(|s| {
                    if stop.load(Ordering::Relaxed) {
                        return failed(c, s, "skipped", "interrupted".to_string(), 0.0);
                    }
                    let mut case = run_case(model, &cycle, &tables, s, spec);
                    // Name rows by the user's cycle spec, not the resolved name.
                    case.row.cycle = c.clone();
                    on_case(&case);
                    case
                })
                .collect()
        })
        .collect();
    for cases in &mut per_cycle {
        let dp = cases
            .iter()
            .find(|c| c.row.strategy == "dp" && c.row.status == "ok")
            .and_then(|c| c.row.fuel_corrected_g);
        for c in cases.iter_mut() {
            if c.row.strategy != "dp" {
                c.row.gap_pct = match (dp, c.row.fuel_corrected_g) {
                    (Some(d), Some(f)) if d > 0.0 => Some(100.0 * (f - d) / d),
                    _ => None,
                };
                c.row.gap_g = dp.zip(c.row.fuel_corrected_g).map(|(d, f)| f - d);
            }
        }
    }
    per_cycle.into_iter().flatten().collect()
}
