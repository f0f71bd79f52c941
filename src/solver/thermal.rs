//! The engine's temperature as a slow state of the DP ([`dp::SlowStates`]):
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

use crate::cycle::DriveCycle;
use crate::model::{CandidateTable, Model};
use crate::vehicle::thermal::EngineThermal;

use super::dp::{Axis, SlowStates};
use super::problem::Problem;

/// The default spacing of the DP's temperature grid \[K\] (its convergence in
/// docs/multistate-dp.md).
pub const TEMP_STEP_K: f64 = 2.0;
/// How far above the thermostat's full opening the grid reaches \[K\]: the
/// radiator holds the engine below it on the bundled cycles; a path above
/// reads the top node's values (its replay is exact either way).
pub const TEMP_HEADROOM_K: f64 = 10.0;

/// The engine temperature's dynamics per step and candidate of a problem.
pub struct EngineTemperature {
    model: EngineThermal,
    axes: Vec<Axis>,
    /// `T_0` \[K\].
    start_k: f64,
    /// Speed at the start of each step \[m/s\] and its length \[s\].
    speed_mps: Vec<f64>,
    dt_s: Vec<f64>,
    /// Per step and candidate (the problem's solver order): the warm engine's
    /// fuel power and its shaft power \[W\] (0 with the engine off).
    fuel_w: Vec<Vec<f64>>,
    shaft_w: Vec<Vec<f64>>,
}

impl EngineTemperature {
    /// The engine temperature of `model` on `problem` (built from `tables` of
    /// `cycle`), started at `temp_start_k` (the model's own start without),
    /// on a grid of spacing `step_k`; `None` for a car without a thermal model.
    pub fn new(
        model: &Model,
        cycle: &DriveCycle,
        tables: &[CandidateTable],
        problem: &Problem,
        temp_start_k: Option<f64>,
        step_k: f64,
    ) -> Option<Self> {
        let th = model.vehicle.engine.thermal?;
        let theta0 = temp_start_k.unwrap_or(th.temp_start_k);
        let speed_mps: Vec<f64> = cycle.speed_mps()[..tables.len()].to_vec();
        let dt_s: Vec<f64> = tables.iter().map(CandidateTable::dt_s).collect();
        let (mut fuel_w, mut shaft_w) = (Vec::new(), Vec::new());
        for (t, st) in tables.iter().zip(&problem.steps) {
            let (f, s): (Vec<f64>, Vec<f64>) = st
                .index
                .iter()
                .map(|&i| {
                    let op = t.operating_point_on(&model.powertrain, usize::from(i));
                    (op.fuel_w, op.engine_torque_nm * op.engine_radps)
                })
                .unzip();
            fuel_w.push(f);
            shaft_w.push(s);
        }
        let start_k = th.step(theta0, 0.0, 0.0, speed_mps[0], dt_s[0]).temp_k;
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
            speed_mps,
            dt_s,
            fuel_w,
            shaft_w,
        })
    }

    /// The temperature grid's nodes \[K\].
    pub fn nodes(&self) -> &[f64] {
        &self.axes[0].nodes
    }
}

impl SlowStates for EngineTemperature {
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
        out[0] = match self.speed_mps.get(k + 1) {
            Some(&v) => {
                let fuel_w = self.fuel_w[k][c] / self.model.coefficient_at(x[0]);
                self.model
                    .step(x[0], fuel_w, self.shaft_w[k][c], v, self.dt_s[k + 1])
                    .temp_k
            }
            // After the last step nothing depends on the temperature.
            None => x[0],
        };
    }
}
