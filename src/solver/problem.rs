//! The discretised optimal-control problem: per step the candidates' fuel, battery
//! terminal power and engine flag, plus the battery tables and SoC limits.
//!
//! This is what the DP solves, and what `emsbench export` writes as JSON
//! (`emsbench.problem.v1`, documented in docs/problem-format.md) so that an external
//! solver can solve the identical problem. `emsbench dp --problem FILE` reads it back.

mod thermal;

use serde::{Deserialize, Serialize};

pub use thermal::{StepThermal, StepThermalSpec};

use crate::cycle::DriveCycle;
use crate::model::{CandidateTable, Model, TablesError};
use crate::vehicle::table::Table1;
use crate::vehicle::thermal::EngineThermal;
use crate::vehicle::{Battery, EngineThermalConfig};

/// The format tag of the JSON export.
pub const FORMAT: &str = "emsbench.problem.v1";

/// SoC limits and grid spacing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SocSpec {
    /// SoC at the start.
    pub init: f64,
    /// The trip must end at or above this SoC.
    pub final_min: f64,
    /// Window, lower end.
    pub min: f64,
    /// Window, upper end.
    pub max: f64,
    /// DP grid spacing.
    pub step: f64,
}

/// Battery data as exported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatterySpec {
    /// Capacity \[Ah\].
    pub capacity_ah: f64,
    /// SoC breakpoints of the tables.
    pub soc_breakpoints: Vec<f64>,
    /// Open-circuit voltage \[V\].
    pub voc_v: Vec<f64>,
    /// Resistance when discharging \[Ω\].
    pub r_discharge_ohm: Vec<f64>,
    /// Resistance when charging \[Ω\].
    pub r_charge_ohm: Vec<f64>,
    /// Discharge current limit \[A\].
    pub current_max_discharge_a: f64,
    /// Charge current limit \[A\].
    pub current_max_charge_a: f64,
}

/// One step of the problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemStep {
    /// Start time \[s\].
    pub t_s: f64,
    /// Step length \[s\].
    pub dt_s: f64,
    /// Distance covered over the step \[m\].
    pub distance_m: f64,
    /// Fuel over the step per candidate \[g\] (start fuel not included).
    pub fuel_g: Vec<f64>,
    /// Battery terminal power per candidate \[W\] (> 0 discharges).
    pub power_w: Vec<f64>,
    /// Engine flag per candidate.
    pub engine_on: Vec<bool>,
    /// The engine temperature's data of the step (with the file's `thermal`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal: Option<StepThermalSpec>,
}

/// The exported problem file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// Cycle name.
    pub cycle: String,
    /// SoC limits and grid.
    pub soc: SocSpec,
    /// Battery.
    pub battery: BatterySpec,
    /// Fuel per engine start \[g\].
    pub engine_start_fuel_g: f64,
    /// Lower heating value [J/g], to convert the co-state to an equivalence factor.
    pub fuel_lhv_j_per_g: f64,
    /// Fuel density [g/L], for L/100 km.
    pub fuel_density_g_per_l: f64,
    /// The engine's thermal model (a car with `[engine.thermal]`: the
    /// temperature is a state of the problem; its start and ambient those of
    /// the run that wrote the file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal: Option<EngineThermalConfig>,
    /// Steps in time order.
    pub steps: Vec<ProblemStep>,
}

/// The problem in solver form: steps with engine-off candidates first.
#[derive(Debug, Clone)]
pub struct Problem {
    /// Cycle name.
    pub cycle: String,
    /// SoC limits and grid.
    pub soc: SocSpec,
    /// The battery (the same type, and so the same step, as the model's).
    pub battery: Battery,
    /// Fuel per engine start \[g\].
    pub engine_start_fuel_g: f64,
    /// Lower heating value [J/g].
    pub fuel_lhv_j_per_g: f64,
    /// Fuel density [g/L].
    pub fuel_density_g_per_l: f64,
    /// The engine's thermal model, its start temperature the problem's; with
    /// it every step carries its [`StepThermal`].
    pub engine_thermal: Option<EngineThermal>,
    /// Steps.
    pub steps: Vec<SolverStep>,
}

/// One step in solver form: candidates sorted by engine flag (off first), then by
/// terminal power, so that each engine block splits into a charging part (`P < 0`)
/// and a discharging part, and the battery-feasible candidates from any SoC form
/// one contiguous run (feasibility is monotone in `P`).
#[derive(Debug, Clone)]
pub struct SolverStep {
    /// Start time \[s\].
    pub t_s: f64,
    /// Step length \[s\].
    pub dt_s: f64,
    /// Distance over the step \[m\].
    pub distance_m: f64,
    /// Fuel per candidate \[g\].
    pub fuel_g: Vec<f64>,
    /// Terminal power per candidate \[W\].
    pub power_w: Vec<f64>,
    /// Candidates `0..n_off` have the engine off, the rest on.
    pub n_off: usize,
    /// First engine-off candidate with `P ≥ 0`.
    pub off_split: usize,
    /// First engine-on candidate with `P ≥ 0`.
    pub on_split: usize,
    /// Index of each candidate in the original candidate list (the step's table).
    pub index: Vec<u16>,
    /// The Pareto staircase of each engine block: candidates not dominated by one
    /// with less or equal power and less or equal fuel (see the DP's pruning rule).
    pub pareto: Block,
    /// The engine temperature's data (a problem with an engine thermal model).
    pub thermal: Option<StepThermal>,
}

/// Candidates of a step as the DP's pruned inner loop reads them: engine-off block
/// `0..n_off`, each block split at its first `P ≥ 0`.
#[derive(Debug, Clone, Default)]
pub struct Block {
    /// Fuel over the step \[g\].
    pub fuel_g: Vec<f64>,
    /// Terminal power \[W\], ascending within each block.
    pub power_w: Vec<f64>,
    /// End of the engine-off block.
    pub n_off: usize,
    /// First engine-off candidate with `P ≥ 0`.
    pub off_split: usize,
    /// First engine-on candidate with `P ≥ 0`.
    pub on_split: usize,
}

impl SolverStep {
    /// Solver form of a candidate list in any order.
    pub fn new(
        t_s: f64,
        dt_s: f64,
        distance_m: f64,
        fuel_g: &[f64],
        power_w: &[f64],
        engine_on: &[bool],
    ) -> Self {
        let mut order: Vec<usize> = (0..fuel_g.len()).collect();
        order.sort_by(|&a, &b| {
            engine_on[a]
                .cmp(&engine_on[b])
                .then(power_w[a].total_cmp(&power_w[b]))
                .then(a.cmp(&b))
        });
        let power: Vec<f64> = order.iter().map(|&c| power_w[c]).collect();
        let n_off = engine_on.iter().filter(|&&on| !on).count();
        let off_split = power[..n_off].partition_point(|&p| p < 0.0);
        let on_split = n_off + power[n_off..].partition_point(|&p| p < 0.0);
        let fuel: Vec<f64> = order.iter().map(|&c| fuel_g[c]).collect();
        // Staircase: in ascending power, keep a candidate only if it burns strictly
        // less than every one before it in its block.
        let mut pareto = Block::default();
        for (block, (lo, hi)) in [(0, n_off), (n_off, power.len())].into_iter().enumerate() {
            let mut least = f64::INFINITY;
            for c in lo..hi {
                if fuel[c] < least {
                    least = fuel[c];
                    pareto.fuel_g.push(fuel[c]);
                    pareto.power_w.push(power[c]);
                }
            }
            if block == 0 {
                pareto.n_off = pareto.fuel_g.len();
            }
        }
        pareto.off_split = pareto.power_w[..pareto.n_off].partition_point(|&p| p < 0.0);
        pareto.on_split =
            pareto.n_off + pareto.power_w[pareto.n_off..].partition_point(|&p| p < 0.0);
        SolverStep {
            t_s,
            dt_s,
            distance_m,
            fuel_g: fuel,
            power_w: power,
            n_off,
            off_split,
            on_split,
            index: order.iter().map(|&c| c as u16).collect(),
            pareto,
            thermal: None,
        }
    }

    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.fuel_g.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.fuel_g.is_empty()
    }

    /// Engine flag of candidate `c`.
    pub fn engine_on(&self, c: usize) -> bool {
        c >= self.n_off
    }
}

/// Why a problem file was rejected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ProblemError {
    /// Not readable or not JSON of this format.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A value is out of range.
    #[error("{file}: invalid `{field}`: {reason}")]
    Invalid {
        /// The file.
        file: String,
        /// The field.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

impl Problem {
    /// The problem of a cycle on a model with grid spacing `soc_step`. Fails where
    /// the vehicle cannot follow the cycle.
    pub fn build(model: &Model, cycle: &DriveCycle, soc_step: f64) -> Result<Self, TablesError> {
        let tables = model.tables(cycle)?;
        Ok(Self::from_tables(model, cycle, &tables, soc_step))
    }

    /// The problem from candidate tables already built.
    pub fn from_tables(
        model: &Model,
        cycle: &DriveCycle,
        tables: &[CandidateTable],
        soc_step: f64,
    ) -> Self {
        let v = &model.vehicle;
        let b = &v.config.battery;
        let steps = tables
            .iter()
            .enumerate()
            .map(|(k, t)| {
                let d = t.demand.speed_mps * t.dt_s();
                let mut step = SolverStep::new(
                    cycle.time_s()[k],
                    t.dt_s(),
                    d,
                    &t.fuel_g,
                    &t.power_w,
                    &t.engine_on,
                );
                if v.engine.thermal.is_some() {
                    // What the temperature's dynamics read of each candidate.
                    let (fuel_w, shaft_w): (Vec<f64>, Vec<f64>) = (0..t.len())
                        .map(|i| {
                            let op = t.operating_point_on(&model.powertrain, i);
                            (op.fuel_w, op.engine_torque_nm * op.engine_radps)
                        })
                        .unzip();
                    step.thermal = Some(StepThermal::permuted(
                        cycle.speed_mps()[k],
                        &fuel_w,
                        &shaft_w,
                        &step.index,
                    ));
                }
                step
            })
            .collect();
        Problem {
            cycle: cycle.name().to_string(),
            soc: SocSpec {
                init: b.soc_init,
                final_min: b.soc_final,
                min: b.soc_min,
                max: b.soc_max,
                step: soc_step,
            },
            battery: v.battery.clone(),
            engine_start_fuel_g: v.engine.start_fuel_g,
            fuel_lhv_j_per_g: v.engine.lhv_j_per_g,
            fuel_density_g_per_l: v.engine.density_g_per_l,
            engine_thermal: v.engine.thermal,
            steps,
        }
    }

    /// The exportable form.
    pub fn to_file(&self) -> ProblemFile {
        let b = &self.battery;
        ProblemFile {
            format: FORMAT.to_string(),
            cycle: self.cycle.clone(),
            soc: self.soc,
            battery: BatterySpec {
                capacity_ah: b.capacity_ah,
                soc_breakpoints: b.voc.x().to_vec(),
                voc_v: b.voc.y().to_vec(),
                r_discharge_ohm: b.r_discharge.y().to_vec(),
                r_charge_ohm: b.r_charge.y().to_vec(),
                current_max_discharge_a: b.current_max_discharge_a,
                current_max_charge_a: b.current_max_charge_a,
            },
            engine_start_fuel_g: self.engine_start_fuel_g,
            fuel_lhv_j_per_g: self.fuel_lhv_j_per_g,
            fuel_density_g_per_l: self.fuel_density_g_per_l,
            thermal: self.engine_thermal.as_ref().map(EngineThermal::to_config),
            // Candidates in their original (candidate-table) order, so that indices
            // in the file are the table's.
            steps: self
                .steps
                .iter()
                .map(|s| {
                    let n = s.len();
                    let (mut fuel_g, mut power_w, mut engine_on) =
                        (vec![0.0; n], vec![0.0; n], vec![false; n]);
                    for c in 0..n {
                        let q = usize::from(s.index[c]);
                        fuel_g[q] = s.fuel_g[c];
                        power_w[q] = s.power_w[c];
                        engine_on[q] = s.engine_on(c);
                    }
                    ProblemStep {
                        t_s: s.t_s,
                        dt_s: s.dt_s,
                        distance_m: s.distance_m,
                        fuel_g,
                        power_w,
                        engine_on,
                        thermal: s.thermal.as_ref().map(|t| t.to_spec(&s.index)),
                    }
                })
                .collect(),
        }
    }

    /// Reads a problem back from its JSON text, checking every field; `file` names it.
    pub fn from_json(text: &str, file: &str) -> Result<Self, ProblemError> {
        let f: ProblemFile = serde_json::from_str(text).map_err(|e| ProblemError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        Self::from_file(f, file)
    }

    /// Checks and converts a parsed problem file.
    pub fn from_file(f: ProblemFile, file: &str) -> Result<Self, ProblemError> {
        let bad = |field: &str, reason: String| ProblemError::Invalid {
            file: file.to_string(),
            field: field.to_string(),
            reason,
        };
        if f.format != FORMAT {
            return Err(bad("format", format!("`{}` is not `{FORMAT}`", f.format)));
        }
        let s = f.soc;
        let finite = [s.init, s.final_min, s.min, s.max, s.step]
            .iter()
            .all(|x| x.is_finite());
        if !(finite && 0.0 <= s.min && s.min < s.max && s.max <= 1.0) {
            return Err(bad("soc", "needs finite 0 ≤ min < max ≤ 1".into()));
        }
        if !(s.min..=s.max).contains(&s.init) || !(s.min..=s.max).contains(&s.final_min) {
            return Err(bad(
                "soc",
                "init and final_min must lie in [min, max]".into(),
            ));
        }
        if !(s.step > 0.0 && s.step <= s.max - s.min) {
            return Err(bad(
                "soc.step",
                format!("{} must be in (0, max − min]", s.step),
            ));
        }
        let b = &f.battery;
        let n = b.soc_breakpoints.len();
        if n < 2
            || b.soc_breakpoints
                .windows(2)
                .any(|w| w[1] <= w[0] || w[1].is_nan())
            || b.soc_breakpoints.iter().any(|x| !(0.0..=1.0).contains(x))
        {
            return Err(bad(
                "battery.soc_breakpoints",
                "needs ≥ 2 strictly increasing values in [0, 1]".into(),
            ));
        }
        // Physical ranges: a pack of at most 10 kV and 1 kΩ.
        for (field, t, max) in [
            ("battery.voc_v", &b.voc_v, 1e4),
            ("battery.r_discharge_ohm", &b.r_discharge_ohm, 1e3),
            ("battery.r_charge_ohm", &b.r_charge_ohm, 1e3),
        ] {
            if t.len() != n || t.iter().any(|x| !(x.is_finite() && *x > 0.0 && *x <= max)) {
                return Err(bad(field, format!("needs {n} positive values up to {max}")));
            }
        }
        for (field, x) in [
            ("battery.capacity_ah", b.capacity_ah),
            ("battery.current_max_discharge_a", b.current_max_discharge_a),
            ("battery.current_max_charge_a", b.current_max_charge_a),
            ("fuel_lhv_j_per_g", f.fuel_lhv_j_per_g),
            ("fuel_density_g_per_l", f.fuel_density_g_per_l),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(bad(field, format!("{x} must be > 0")));
            }
        }
        if !(f.engine_start_fuel_g.is_finite() && f.engine_start_fuel_g >= 0.0) {
            return Err(bad("engine_start_fuel_g", "must be ≥ 0".into()));
        }
        if f.steps.is_empty() {
            return Err(bad("steps", "no steps".into()));
        }
        if let Some(th) = &f.thermal {
            th.check(file).map_err(|e| bad("thermal", e.to_string()))?;
        }
        let mut steps = Vec::with_capacity(f.steps.len());
        for (k, st) in f.steps.into_iter().enumerate() {
            let field = |name: &str| format!("steps[{k}].{name}");
            let m = st.fuel_g.len();
            if m == 0 || st.power_w.len() != m || st.engine_on.len() != m {
                return Err(bad(
                    &field("fuel_g"),
                    "fuel_g, power_w and engine_on need the same, non-zero length".into(),
                ));
            }
            if m > usize::from(u16::MAX) {
                return Err(bad(
                    &field("fuel_g"),
                    format!("{m} candidates exceed {}", u16::MAX),
                ));
            }
            // At most a day per step, a time within 10⁹ s, a distance of at most
            // 1000 km per step: beyond these a value is a typo, and the DP's
            // arithmetic would overflow.
            if !(st.dt_s.is_finite() && st.dt_s > 0.0 && st.dt_s <= 86_400.0) {
                return Err(bad(&field("dt_s"), "must be in (0, 86400] s".into()));
            }
            if !(st.t_s.is_finite() && st.t_s.abs() <= 1e9) {
                return Err(bad(
                    &field("t_s"),
                    "must be a finite time within 1e9 s".into(),
                ));
            }
            if !(st.distance_m.is_finite() && (0.0..=1e6).contains(&st.distance_m)) {
                return Err(bad(&field("distance_m"), "must be in [0, 1e6] m".into()));
            }
            if st.fuel_g.iter().chain(&st.power_w).any(|x| !x.is_finite())
                || st.fuel_g.iter().any(|&x| x < 0.0)
            {
                return Err(bad(
                    &field("fuel_g"),
                    "fuel must be finite and ≥ 0, power finite".into(),
                ));
            }
            let mut step = SolverStep::new(
                st.t_s,
                st.dt_s,
                st.distance_m,
                &st.fuel_g,
                &st.power_w,
                &st.engine_on,
            );
            step.thermal =
                match (&f.thermal, &st.thermal) {
                    (Some(_), Some(t)) => Some(StepThermal::from_spec(t, &step.index).map_err(
                        |(name, reason)| bad(&field(&format!("thermal.{name}")), reason),
                    )?),
                    (Some(_), None) => {
                        return Err(bad(
                            &field("thermal"),
                            "missing: a problem with a `thermal` model gives every step's".into(),
                        ))
                    }
                    (None, Some(_)) => {
                        return Err(bad(
                            &field("thermal"),
                            "given, but the problem has no `thermal` model".into(),
                        ))
                    }
                    (None, None) => None,
                };
            steps.push(step);
        }
        let battery = Battery {
            capacity_ah: b.capacity_ah,
            voc: Table1::new(b.soc_breakpoints.clone(), b.voc_v.clone()),
            r_discharge: Table1::new(b.soc_breakpoints.clone(), b.r_discharge_ohm.clone()),
            r_charge: Table1::new(b.soc_breakpoints.clone(), b.r_charge_ohm.clone()),
            current_max_discharge_a: b.current_max_discharge_a,
            current_max_charge_a: b.current_max_charge_a,
            soc_min: s.min,
            soc_max: s.max,
            // The auxiliary load is part of every candidate's terminal power.
            aux_power_w: 0.0,
        };
        Ok(Problem {
            cycle: f.cycle,
            soc: s,
            battery,
            engine_start_fuel_g: f.engine_start_fuel_g,
            fuel_lhv_j_per_g: f.fuel_lhv_j_per_g,
            fuel_density_g_per_l: f.fuel_density_g_per_l,
            engine_thermal: f.thermal.as_ref().map(EngineThermal::from_config),
            steps,
        })
    }
}
