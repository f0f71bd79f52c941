//! The benchmark run: every cycle × strategy on one model, scored against the DP.
//!
//! Per cycle the candidate tables are built once and shared by every strategy and
//! solver; cycles run in parallel (rayon), and within a cycle the DP is parallel
//! over grid points. A case that fails becomes a row with its status and message;
//! the others go on. Results are written by the caller ([`crate::io`]).
//!
//! The files: `registry.rs` (the methods by name, where user strategies join),
//! `case.rs` (one case: its status, its row, how it runs), `experiments.rs`
//! (the trip-distance estimate study, the convex cross-check's rows, the
//! sweep, the fuel-against-loss front), `cold_start.rs` (a thermal car's
//! cases again from a hot engine); this one holds what to run and the run
//! itself.

mod case;
mod cold_start;
mod experiments;
mod registry;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use crate::cycle;
use crate::model::Model;
use crate::strategy::StrategySettings;

pub use case::{Case, CaseStatus, Row};
pub use cold_start::{hot_cases, hot_start_for, HOT_START_K};
pub use experiments::{default_estimate_errors_pct, ConvexRow, EstimatePoint};
pub use registry::{Method, Registry, StrategyFactory};

use case::{failed, run_case};
use experiments::{convex_row, estimate_study, pareto_on, sweep_on};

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
    /// DP grid spacing (of its first, uniform pass).
    pub soc_step: f64,
    /// The DP's engine-temperature spacing \[K\] on a car with an engine
    /// thermal model (`None`: the one-state DP, the warm map optimised).
    pub temperature_step_k: Option<f64>,
    /// The tolerance the DP is certified to (refined until its bracket is
    /// within it); `None`: the bracket of the uniform grid, not refined.
    pub tolerance: Option<crate::solver::Tolerance>,
    /// Strategy settings.
    pub settings: StrategySettings,
    /// Errors of the trip-distance estimate [% of the true distance] at which
    /// ecms-blended is rerun on every cycle whose DP ends on the SoC target (the
    /// trip-distance experiment); empty to skip it.
    pub estimate_errors_pct: Vec<f64>,
    /// Run the convex cross-check on the DP's schedule on every cycle whose DP
    /// ends on the SoC target.
    pub convex: bool,
    /// Largest allocation one DP solve may make \[bytes\].
    pub max_memory_bytes: u64,
    /// The methods the strategy names refer to ([`Registry::builtin`], or with
    /// user strategies added).
    pub registry: Registry,
    /// The cycle of the equivalence-factor sweep run after the cases (the
    /// thesis swept NEDC); `None` to skip it.
    pub sweep: Option<String>,
    /// Loss weights \[g/kJ\] of the DP's fuel-against-battery-loss front on
    /// every cycle whose DP ends on the SoC target, with the run's strategies
    /// and `ecms-battery` beside it ([`crate::analysis::pareto()`]); empty to
    /// skip it (the default: each weight is a DP solve).
    pub pareto: Vec<f64>,
}

/// A DP that ends within this of the SoC target has used the battery up: charge
/// was scarce, so how a strategy spreads it (and its distance estimate) matters.
/// Cycles inside the electric range end well above the target.
pub const TARGET_ACTIVE_TOL: f64 = 0.005;

/// Everything a run produced.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The cases, cycle-major in the order of the spec.
    pub cases: Vec<Case>,
    /// The trip-distance experiment, cycle-major.
    pub estimate: Vec<EstimatePoint>,
    /// The convex cross-check, one row per cycle it ran on.
    pub convex: Vec<ConvexRow>,
    /// The equivalence-factor sweep, when it was asked for and ran.
    pub sweep: Option<crate::analysis::SweepResult>,
    /// Why an asked-for extra did not run (the sweep on a vehicle that cannot
    /// follow its cycle, too few charging runs): the run goes on without it.
    pub warnings: Vec<String>,
    /// The fuel-against-battery-loss fronts, one per cycle they ran on.
    pub pareto: Vec<crate::analysis::Pareto>,
    /// The cold-start experiment's cases (a car with an engine thermal
    /// model): the run's cases again from [`RunOutput::hot_start_k`], gaps
    /// against the hot DP; empty where it did not run.
    pub hot: Vec<Case>,
    /// The hot runs' start temperature \[K\].
    pub hot_start_k: Option<f64>,
}

/// Runs every cycle × strategy. `on_case` is called as each case finishes (from
/// worker threads, in no fixed order), so the caller can write it at once and
/// advance a progress bar. Once `stop` is set no new case starts; the cases not
/// started are returned with status `skipped`. Rows come back in the order of
/// `spec` (cycle-major), with `gap_pct` filled in against each cycle's DP row.
/// `on_estimate` is called after each run of the trip-distance experiment.
pub fn run(
    model: &Model,
    spec: &RunSpec,
    stop: &AtomicBool,
    on_case: &(dyn Fn(&Case) + Sync),
    on_estimate: &(dyn Fn(&EstimatePoint) + Sync),
) -> RunOutput {
    type PerCycle = (
        Vec<Case>,
        Vec<EstimatePoint>,
        Option<ConvexRow>,
        Option<Result<crate::analysis::Pareto, String>>,
    );
    let per_cycle: Vec<PerCycle> = spec
        .cycles
        .par_iter()
        .map(|c| {
            let started = Instant::now();
            // Every strategy of the cycle ends with the same status and message.
            let all = |status: CaseStatus, msg: String, secs: f64| -> Vec<Case> {
                spec.strategies
                    .iter()
                    .map(|s| failed(c, s, status, msg.clone(), secs))
                    .collect()
            };
            if stop.load(Ordering::Relaxed) {
                return (
                    all(
                        CaseStatus::Skipped,
                        "interrupted before it started".to_string(),
                        0.0,
                    ),
                    Vec::new(),
                    None,
                    None,
                );
            }
            let prepared = cycle::resolve(c)
                .map_err(|e| (CaseStatus::Error, e.to_string()))
                .and_then(|cy| match model.follow_tables(&cy, spec.max_memory_bytes) {
                    // Where the car cannot meet the trace, every strategy and
                    // the DP run on the one trace it achieves (model::follow).
                    Ok(p) => Ok(p),
                    Err(e @ crate::model::TablesError::CannotFollow(_)) => {
                        Err((CaseStatus::CannotFollow, e.to_string()))
                    }
                    Err(e) => Err((CaseStatus::Error, e.to_string())),
                });
            let (cycle, tables) = match prepared {
                Ok(p) => p,
                Err((status, msg)) => {
                    let cases = all(status, msg, started.elapsed().as_secs_f64());
                    cases.iter().for_each(on_case);
                    return (cases, Vec::new(), None, None);
                }
            };
            let mut cases: Vec<Case> = spec
                .strategies
                .iter()
                .map(|s| {
                    if stop.load(Ordering::Relaxed) {
                        return failed(c, s, CaseStatus::Skipped, "interrupted".to_string(), 0.0);
                    }
                    let mut case = run_case(model, &cycle, &tables, s, spec);
                    // Name rows by the user's cycle spec, not the resolved name.
                    case.row.cycle = c.clone();
                    // Every row on an achieved trace says so, whatever its
                    // status (a PMP finding or a failure ran on it too).
                    if let Some(miss) = trace_miss_note(&cycle) {
                        case.row.message = Some(match case.row.message.take() {
                            Some(m) => format!("{miss}; {m}"),
                            None => miss,
                        });
                    }
                    on_case(&case);
                    case
                })
                .collect();
            let dp = cases
                .iter()
                .find(|c| c.row.strategy == "dp" && c.row.status.is_ok())
                .map(|c| &c.row);
            let dp_fuel = dp.and_then(|r| r.fuel_corrected_g);
            let dp_lower = dp.and_then(|r| r.dp_lower_g);
            let target_active = dp.and_then(|r| r.soc_final).is_some_and(|soc| {
                soc <= model.vehicle.config.battery.soc_final + TARGET_ACTIVE_TOL
            });
            for case in &mut cases {
                if case.row.strategy != "dp" {
                    case.row.gap_pct = gap_pct(dp_fuel, case.row.fuel_corrected_g);
                    case.row.gap_g = dp_fuel.zip(case.row.fuel_corrected_g).map(|(d, f)| f - d);
                    case.row.dp_lower_g = dp_lower;
                    case.row.gap_max_pct = gap_pct(dp_lower, case.row.fuel_corrected_g);
                    case.row.below_bound = case.row.status.is_ok()
                        && dp_lower
                            .zip(case.row.fuel_corrected_g)
                            .is_some_and(|(l, f)| below_bound(f, l));
                }
            }
            let estimate = if target_active {
                estimate_study(model, &cycle, &tables, c, dp_fuel, spec, stop, on_estimate)
            } else {
                Vec::new()
            };
            let convex = (spec.convex && target_active && !stop.load(Ordering::Relaxed))
                .then(|| {
                    cases
                        .iter()
                        .find(|c| c.row.strategy == "dp" && c.row.status.is_ok())
                        .and_then(|c| c.trajectory.as_ref().zip(c.row.fuel_g))
                        .map(|(t, fuel)| convex_row(model, &cycle, &tables, c, t, fuel))
                })
                .flatten();
            let pareto =
                (!spec.pareto.is_empty() && target_active && !stop.load(Ordering::Relaxed))
                    .then(|| pareto_on(model, &cycle, &tables, c, spec));
            (cases, estimate, convex, pareto)
        })
        .collect();
    let mut out = RunOutput {
        cases: Vec::new(),
        estimate: Vec::new(),
        convex: Vec::new(),
        sweep: None,
        warnings: Vec::new(),
        pareto: Vec::new(),
        hot: Vec::new(),
        hot_start_k: None,
    };
    for (cases, estimate, convex, pareto) in per_cycle {
        out.cases.extend(cases);
        out.estimate.extend(estimate);
        out.convex.extend(convex);
        match pareto {
            Some(Ok(p)) => out.pareto.push(p),
            Some(Err(w)) => out.warnings.push(w),
            None => {}
        }
    }
    if let (Some(c), false) = (&spec.sweep, stop.load(Ordering::SeqCst)) {
        match sweep_on(model, c, &spec.settings) {
            Ok(r) => out.sweep = Some(r),
            Err(e) => out.warnings.push(format!(
                "the equivalence-factor sweep on {c} did not run: {e}"
            )),
        }
    }
    out
}

/// The note a case on an achieved trace carries in its row's message (the
/// run's CSV keeps its columns): the distance deficit, `None` for a cycle that
/// was followed. It starts with [`TRACE_MISS_PREFIX`], by which `emsbench run`
/// finds it for its closing note; the report's *Every case* shows it.
pub fn trace_miss_note(cycle: &crate::cycle::DriveCycle) -> Option<String> {
    cycle.trace_miss().map(|m| {
        format!(
            "{TRACE_MISS_PREFIX} {:.3} km short of {:.3} km ({} steps from t = {:.0} s, up to {:.1} km/h below)",
            cycle.distance_deficit_m() / 1e3,
            m.target_distance_m / 1e3,
            m.steps_missed,
            m.first_missed_time_s,
            m.max_speed_shortfall_mps * 3.6
        )
    })
}

/// How a row's message starts when its car missed the trace.
pub const TRACE_MISS_PREFIX: &str = "trace missed:";

/// Whether `fuel` is below the lower bound `l` beyond rounding (the bound's
/// sums and the replay's are of thousands of terms: a relative 1e-9).
pub fn below_bound(fuel: f64, l: f64) -> bool {
    fuel < l - 1e-9 * l.abs().max(1.0)
}

/// The gap of `fuel` to the DP's `dp` [%], where the DP burns fuel at all.
fn gap_pct(dp: Option<f64>, fuel: Option<f64>) -> Option<f64> {
    match (dp, fuel) {
        (Some(d), Some(f)) if d > 0.0 => Some(100.0 * (f - d) / d),
        _ => None,
    }
}
