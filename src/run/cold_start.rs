//! The cold-start experiment of a car with an engine thermal model: every
//! cycle's strategies and the DP run again from a hot engine, so the report
//! can set the cold start's cost (the DP cold against the DP hot) beside each
//! strategy's gap cold and hot. The hot runs are the run's own cases on a
//! model that differs only in its start temperature: the same candidate
//! tables, the same DP settings, the gaps against the hot DP.

use std::sync::atomic::AtomicBool;

use crate::model::Model;

use super::{run, Case, RunSpec};

/// The hot start \[K\]: FASTSim's convention for a warm engine (issue 30's
/// parity table), above the Sonata's thermostat opening.
pub const HOT_START_K: f64 = 363.0;

/// A start this close to [`HOT_START_K`] or above is a hot start already:
/// the experiment would repeat the run \[K\].
const ALREADY_HOT_K: f64 = 1.0;

/// The hot start of the experiment for `model`: `None` for a car without a
/// thermal model or one that starts hot already.
pub fn hot_start_for(model: &Model) -> Option<f64> {
    let t = model.vehicle.engine.thermal.as_ref()?;
    (t.temp_start_k < HOT_START_K - ALREADY_HOT_K).then_some(HOT_START_K)
}

/// The run's cases started from `hot_k` (rows in the order of `spec`, gaps
/// against the hot DP); the run's experiments do not repeat. `on_case` is
/// called as each finishes, as [`run`] calls it.
pub fn hot_cases(
    model: &Model,
    spec: &RunSpec,
    hot_k: f64,
    stop: &AtomicBool,
    on_case: &(dyn Fn(&Case) + Sync),
) -> Vec<Case> {
    let mut hot = model.clone();
    if let Some(t) = hot.vehicle.engine.thermal.as_mut() {
        t.temp_start_k = hot_k;
    }
    let spec = RunSpec {
        estimate_errors_pct: Vec::new(),
        convex: false,
        sweep: None,
        pareto: Vec::new(),
        ..spec.clone()
    };
    run(&hot, &spec, stop, on_case, &|_| {}).cases
}
