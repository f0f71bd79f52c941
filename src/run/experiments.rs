//! The run's experiments beside its cases: the trip-distance estimate study,
//! the convex cross-check's rows, the equivalence-factor sweep and the
//! fuel-against-battery-loss front.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::Serialize;

use crate::convex::socp::FuelModel;
use crate::cycle::{self, DriveCycle};
use crate::model::{CandidateTable, Model};
use crate::sim::{simulate_tables, SimOptions, Trajectory};
use crate::solver::DpSettings;
use crate::strategy::{self, StrategySettings};

use super::{gap_pct, RunSpec};

/// The convex cross-check on one cycle (see [`crate::convex`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ConvexRow {
    /// Cycle.
    pub cycle: String,
    /// `solved`, `infeasible`, `numerical_error`, or `error: …`.
    pub status: String,
    /// The DP's corrected fuel \[g\].
    pub dp_fuel_g: Option<f64>,
    /// The convex solution's corrected fuel on the true model \[g\].
    pub fuel_corrected_g: Option<f64>,
    /// Its gap to the DP [%].
    pub gap_pct: Option<f64>,
    /// The convex model's own optimum \[g\].
    pub objective_g: Option<f64>,
    /// Largest relative slack of the loss cone at the solver's point.
    pub relaxation_gap: Option<f64>,
    /// Largest bound violation of the polished (tight) point.
    pub polish_violation: Option<f64>,
    /// Largest SoC distance of the true-model run from the programme's path.
    pub soc_tracking_max: Option<f64>,
    /// Largest error of a step's quadratic against its hull \[g\].
    pub fit_max_abs_g: Option<f64>,
    /// Engine map's quadratic fits at the trip's speeds: largest error \[W\].
    pub engine_fit_max_w: Option<f64>,
    /// … their RMS error \[W\].
    pub engine_fit_rms_w: Option<f64>,
    /// … largest error relative to the map's scale.
    pub engine_fit_max_rel: Option<f64>,
    /// Rear motor's fits: largest error \[W\].
    pub motor_fit_max_w: Option<f64>,
    /// … RMS error \[W\].
    pub motor_fit_rms_w: Option<f64>,
    /// … largest relative error.
    pub motor_fit_max_rel: Option<f64>,
    /// ISG's fits: largest error \[W\].
    pub isg_fit_max_w: Option<f64>,
    /// … RMS error \[W\].
    pub isg_fit_rms_w: Option<f64>,
    /// … largest relative error.
    pub isg_fit_max_rel: Option<f64>,
    /// Interior-point iterations.
    pub iterations: Option<u32>,
    /// Solve time \[s\].
    pub solve_s: Option<f64>,
}

/// The estimate errors of the default trip-distance experiment: −30 % … +30 % of
/// the true distance in steps of 5 %.
pub fn default_estimate_errors_pct() -> Vec<f64> {
    (-6..=6).map(|k| 5.0 * f64::from(k)).collect()
}

/// One run of the trip-distance experiment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EstimatePoint {
    /// Cycle.
    pub cycle: String,
    /// Estimate error [% of the true distance].
    pub error_pct: f64,
    /// The estimate given to ecms-blended \[km\].
    pub estimate_km: f64,
    /// Corrected fuel \[g\], if the run succeeded.
    pub fuel_corrected_g: Option<f64>,
    /// Gap to the cycle's DP [%].
    pub gap_pct: Option<f64>,
    /// Final SoC.
    pub soc_final: Option<f64>,
}

/// The equivalence-factor sweep on the cycle `spec` with the run's ECMS settings.
pub(super) fn sweep_on(
    model: &Model,
    spec: &str,
    settings: &StrategySettings,
) -> Result<crate::analysis::SweepResult, String> {
    let cycle = cycle::resolve(spec).map_err(|e| e.to_string())?;
    // On the trace the car achieves, as the run's cases on it.
    let (cycle, tables) = model
        .follow_tables(&cycle, crate::limits::DEFAULT_MAX_MEMORY_BYTES)
        .map_err(|e| e.to_string())?;
    // The CLI's default range first (the thesis's car); where it gives too few
    // points on a side (a car whose charge costs more), the wider range that
    // derives a vehicle's factors.
    match crate::analysis::sweep(
        model,
        &cycle,
        &tables,
        &settings.ecms,
        &crate::analysis::SweepSettings::default(),
    ) {
        Err(crate::analysis::SweepError::TooFewPoints { .. }) => crate::analysis::sweep(
            model,
            &cycle,
            &tables,
            &settings.ecms,
            &crate::analysis::sweep::FACTOR_SWEEP,
        ),
        other => other,
    }
    .map_err(|e| e.to_string())
}

/// The convex cross-check on the DP's replayed schedule.
pub(super) fn convex_row(
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    name: &str,
    dp: &Trajectory,
    dp_fuel_g: f64,
) -> ConvexRow {
    let mut row = ConvexRow {
        cycle: name.to_string(),
        dp_fuel_g: Some(dp_fuel_g),
        ..ConvexRow::default()
    };
    let result = crate::convex::Schedule::from_run("dp", dp, dp_fuel_g, tables)
        .and_then(|s| crate::convex::cross_check(model, cycle, tables, &s, FuelModel::default()));
    match result {
        Ok((cc, _, _)) => {
            row.status = cc.status.as_str().to_string();
            row.fuel_corrected_g = Some(cc.fuel_corrected_g);
            row.gap_pct = gap_pct(Some(dp_fuel_g), Some(cc.fuel_corrected_g));
            row.objective_g = Some(cc.objective_g);
            row.relaxation_gap = Some(cc.relaxation_gap);
            row.polish_violation = Some(cc.polish_violation);
            row.soc_tracking_max = Some(cc.soc_tracking_max);
            row.fit_max_abs_g = Some(cc.fit_max_abs_g);
            // A component with no fit (never at speed) has no error to show.
            let figures = |e: &crate::convex::fit::FitErrors| {
                let some = |v: f64| (e.fits > 0).then_some(v);
                (some(e.max_abs_w), some(e.rms_w), some(e.max_rel))
            };
            if let Some(c) = &cc.component_fits {
                (
                    row.engine_fit_max_w,
                    row.engine_fit_rms_w,
                    row.engine_fit_max_rel,
                ) = figures(&c.engine);
                (
                    row.motor_fit_max_w,
                    row.motor_fit_rms_w,
                    row.motor_fit_max_rel,
                ) = figures(&c.motor);
                (row.isg_fit_max_w, row.isg_fit_rms_w, row.isg_fit_max_rel) = figures(&c.isg);
            }
            row.iterations = Some(cc.iterations);
            row.solve_s = Some(cc.solve_s);
        }
        Err(e) => row.status = format!("error: {e}"),
    }
    row
}

/// The trip-distance experiment on one cycle: ecms-blended given an estimate
/// `(1 + e/100)` times the true distance, for every `e` of the spec.
#[allow(clippy::too_many_arguments)]
pub(super) fn estimate_study(
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    name: &str,
    dp_fuel: Option<f64>,
    spec: &RunSpec,
    stop: &AtomicBool,
    on_estimate: &(dyn Fn(&EstimatePoint) + Sync),
) -> Vec<EstimatePoint> {
    let distance_m = cycle.distance_m();
    let mut points = Vec::new();
    for &e in &spec.estimate_errors_pct {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let estimate_m = distance_m * (1.0 + e / 100.0);
        let opts = SimOptions {
            estimated_distance_m: Some(estimate_m),
            ..SimOptions::default()
        };
        let metrics = strategy::build("ecms-blended", &spec.settings, None)
            .ok()
            .and_then(|mut s| {
                simulate_tables(model, cycle, tables, s.as_mut(), &opts, Instant::now()).ok()
            })
            .map(|r| r.metrics);
        let fuel = metrics.as_ref().map(|m| m.fuel_corrected_g);
        let point = EstimatePoint {
            cycle: name.to_string(),
            error_pct: e,
            estimate_km: estimate_m / 1e3,
            fuel_corrected_g: fuel,
            gap_pct: gap_pct(dp_fuel, fuel),
            soc_final: metrics.map(|m| m.soc_final),
        };
        on_estimate(&point);
        points.push(point);
    }
    points
}

/// The DP's fuel-against-battery-loss front on one cycle at the spec's loss
/// weights, with the run's strategies (PMP and the causal builtins but
/// `ecms-const`) and `ecms-battery` beside it.
pub(super) fn pareto_on(
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    name: &str,
    spec: &RunSpec,
) -> Result<crate::analysis::Pareto, String> {
    let mut beside: Vec<String> = spec
        .strategies
        .iter()
        .filter(|s| {
            s.as_str() == "pmp"
                || (crate::strategy::NAMES.contains(&s.as_str()) && s.as_str() != "ecms-const")
        })
        .cloned()
        .collect();
    if !beside.iter().any(|s| s == "ecms-battery") {
        beside.push("ecms-battery".to_string());
    }
    let dp = DpSettings {
        soc_step: spec.soc_step,
        max_memory_bytes: spec.max_memory_bytes,
        ..DpSettings::default()
    };
    crate::analysis::pareto(
        model,
        cycle,
        tables,
        crate::analysis::Objective::Loss,
        &spec.pareto,
        &beside,
        &spec.settings,
        &dp,
    )
    .map(|mut p| {
        p.cycle = name.to_string();
        p
    })
    .map_err(|e| format!("the fuel-against-loss front on {name}: {e}"))
}
