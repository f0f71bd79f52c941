//! The engine temperature's part of a problem, for a car with an
//! `[engine.thermal]` model: what the n-state DP needs beyond the one-state
//! problem — the thermal model (its start and ambient as the run set them),
//! and per step the speed and, per candidate, the warm engine's fuel and shaft
//! power — in memory ([`StepThermal`], solver order) and in the exported file
//! ([`StepThermalSpec`], the candidate tables' order; docs/problem-format.md).

use serde::{Deserialize, Serialize};

/// The thermal data of one step, candidates in the solver's order.
#[derive(Debug, Clone, PartialEq)]
pub struct StepThermal {
    /// Vehicle speed at the step's start \[m/s\] (what the radiator sees).
    pub speed_mps: f64,
    /// The warm engine's fuel power per candidate \[W\] (0 with it off); a
    /// temperature `T` divides it by the coefficient `c(T)`.
    pub fuel_w: Vec<f64>,
    /// The engine's shaft power per candidate \[W\] (0 with it off).
    pub shaft_w: Vec<f64>,
}

/// A step's thermal data as the file has it, candidates in the table's order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepThermalSpec {
    /// Vehicle speed at the step's start \[m/s\].
    pub speed_mps: f64,
    /// The warm engine's fuel power per candidate \[W\].
    pub engine_fuel_w: Vec<f64>,
    /// The engine's shaft power per candidate \[W\].
    pub engine_shaft_w: Vec<f64>,
}

/// Fastest speed a step may give \[m/s\] (720 km/h): beyond it a value is a
/// typo.
const MAX_SPEED_MPS: f64 = 200.0;
/// Largest power a candidate may give \[W\] (100 MW), as above.
const MAX_POWER_W: f64 = 1e8;

impl StepThermal {
    /// From the file's form; `index[c]` is solver candidate `c`'s place in
    /// the table's order. Checks every value: an error gives the field
    /// (under `steps[k].thermal`) and what is wrong.
    pub fn from_spec(
        spec: &StepThermalSpec,
        index: &[u16],
    ) -> Result<Self, (&'static str, String)> {
        let m = index.len();
        if spec.engine_fuel_w.len() != m || spec.engine_shaft_w.len() != m {
            return Err((
                "engine_fuel_w",
                format!("engine_fuel_w and engine_shaft_w need one value per candidate ({m})"),
            ));
        }
        if !(spec.speed_mps.is_finite() && (0.0..=MAX_SPEED_MPS).contains(&spec.speed_mps)) {
            return Err((
                "speed_mps",
                format!("{} must be in [0, {MAX_SPEED_MPS}] m/s", spec.speed_mps),
            ));
        }
        let in_range = |x: &f64| x.is_finite() && x.abs() <= MAX_POWER_W;
        if !spec.engine_fuel_w.iter().all(|x| in_range(x) && *x >= 0.0) {
            return Err((
                "engine_fuel_w",
                format!("every value must be finite, ≥ 0 and at most {MAX_POWER_W} W"),
            ));
        }
        if !spec.engine_shaft_w.iter().all(in_range) {
            return Err((
                "engine_shaft_w",
                format!("every value must be finite and within ±{MAX_POWER_W} W"),
            ));
        }
        Ok(Self::permuted(
            spec.speed_mps,
            &spec.engine_fuel_w,
            &spec.engine_shaft_w,
            index,
        ))
    }

    /// From values in the table's order.
    pub fn permuted(speed_mps: f64, fuel_w: &[f64], shaft_w: &[f64], index: &[u16]) -> Self {
        StepThermal {
            speed_mps,
            fuel_w: index.iter().map(|&i| fuel_w[usize::from(i)]).collect(),
            shaft_w: index.iter().map(|&i| shaft_w[usize::from(i)]).collect(),
        }
    }

    /// The file's form (the table's order).
    pub fn to_spec(&self, index: &[u16]) -> StepThermalSpec {
        let n = index.len();
        let (mut fuel, mut shaft) = (vec![0.0; n], vec![0.0; n]);
        for (c, &i) in index.iter().enumerate() {
            fuel[usize::from(i)] = self.fuel_w[c];
            shaft[usize::from(i)] = self.shaft_w[c];
        }
        StepThermalSpec {
            speed_mps: self.speed_mps,
            engine_fuel_w: fuel,
            engine_shaft_w: shaft,
        }
    }
}
