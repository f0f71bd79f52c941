//! The engine's temperature as a slow state of the DP ([`SlowStates`]):
//! the simulator's thermal model ([`EngineThermal`], FASTSim 3's lumped
//! engine), step by step in the simulator's own order, so that the DP's path
//! burns in the replay what it burnt in the recursion.
//!
//! The simulator advances the temperature first in a step, on the fuel and
//! shaft power of the step before: with `θ_k` the temperature at the start of
//! step `k`, `T_k = step(θ_k, P_fuel,k−1, P_shaft,k−1, v_k, dt_k)` gives the
//! step's coefficient `c(T_k)` and `θ_{k+1} = T_k`. The DP's state at stage `k`
//! is `T_k` itself — the temperature that governs step `k`'s fuel — so the
//! state is Markov: `T_{k+1} = step(T_k, P_fuel,c / c(T_k), P_shaft,c, v_{k+1},
//! dt_{k+1})` for the candidate `c` of step `k`, and `T_0 = step(θ_0, 0, 0,
//! v_0, dt_0)` from the start temperature `θ_0` (nothing burnt before).

use crate::vehicle::thermal::EngineThermal;

use super::dp::{Axis, SlowStates};
use super::problem::{Problem, StepThermal};

/// The default spacing of the DP's temperature grid \[K\] (its convergence in
/// docs/multistate-dp.md).
pub const TEMP_STEP_K: f64 = 2.0;
/// How far above the thermostat's full opening the grid reaches \[K\]: the
/// radiator holds the engine below it on the bundled cycles; a path above
/// reads the top node's values (its replay is exact either way).
pub const TEMP_HEADROOM_K: f64 = 10.0;

/// The engine temperature's dynamics per step and candidate of a problem.
pub struct EngineTemperature<'a> {
    model: EngineThermal,
    axes: Vec<Axis>,
    /// `T_0` \[K\].
    start_k: f64,
    /// Per step (the problem's own: the speed at its start, the warm engine's
    /// fuel and shaft power per candidate in the solver's order).
    steps: Vec<&'a StepThermal>,
    dt_s: Vec<f64>,
}

impl<'a> EngineTemperature<'a> {
    /// The engine temperature of `problem` on a grid of spacing `step_k`,
    /// started at the problem's start temperature; `None` for a problem
    /// without a thermal model.
    pub fn new(problem: &'a Problem, step_k: f64) -> Option<Self> {
        let th = problem.engine_thermal?;
        let steps: Vec<&StepThermal> = problem
            .steps
            .iter()
            .map(|s| s.thermal.as_ref())
            .collect::<Option<_>>()?;
        let dt_s: Vec<f64> = problem.steps.iter().map(|s| s.dt_s).collect();
        let theta0 = th.temp_start_k;
        let start_k = th
            .step(theta0, 0.0, 0.0, steps[0].speed_mps, dt_s[0])
            .temp_k;
        // The engine cools towards ambient and warms towards the thermostat's
        // regulation: the grid spans both and the start.
        let lo = start_k.min(theta0).min(th.ambient_k);
        let hi = (th.tstat_start_open_k + th.tstat_delta_k + TEMP_HEADROOM_K)
            .max(start_k)
            .max(theta0);
        Some(EngineTemperature {
            model: th,
            axes: vec![Axis::uniform("engine_temp", "K", lo, hi, step_k)],
            start_k,
            steps,
            dt_s,
        })
    }

    /// The temperature grid's nodes \[K\].
    pub fn nodes(&self) -> &[f64] {
        &self.axes[0].nodes
    }
}

impl SlowStates for EngineTemperature<'_> {
    fn axes(&self) -> &[Axis] {
        &self.axes
    }

    fn start(&self) -> Vec<f64> {
        vec![self.start_k]
    }

    fn fuel_divisor(&self, _k: usize, x: &[f64]) -> f64 {
        self.model.coefficient_at(x[0])
    }

    fn next(&self, k: usize, x: &[f64], c: usize, out: &mut [f64]) {
        out[0] = match self.steps.get(k + 1) {
            Some(next) => {
                let here = self.steps[k];
                let fuel_w = here.fuel_w[c] / self.model.coefficient_at(x[0]);
                self.model
                    .step(
                        x[0],
                        fuel_w,
                        here.shaft_w[c],
                        next.speed_mps,
                        self.dt_s[k + 1],
                    )
                    .temp_k
            }
            // After the last step nothing depends on the temperature.
            None => x[0],
        };
    }
}
