//! The `[fastsim]` section of a `fastsim` vehicle (FASTSim 3's own power-based
//! HEV abstraction, `emsbench vehicle import --kind fastsim`): the parts of
//! FASTSim's powertrain that emsbench's physical layouts do not have — one
//! transmission efficiency at any speed, the battery's efficiency against its
//! C-rate, its power rating, the engine's power ramp — and FASTSim's own
//! controller (`[fastsim.controller]`, `pt_cntrl.RGWDB`), which the
//! `fastsim-rgwdb` strategy runs. docs/fastsim-import.md names the FASTSim
//! source of each.

use serde::{Deserialize, Serialize};

use super::validator::Validator;
use crate::error::VehicleError;

/// FASTSim's powertrain parameters beyond the engine, motor and battery
/// sections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FastsimConfig {
    /// Transmission efficiency, the same at every speed and power
    /// (`transmission.eff_interp`): `P_in = P_out/η` driving, `P_out·η` braking.
    pub transmission_efficiency: f64,
    /// The battery's power rating both ways \[kW\] (`res.pwr_out_max_watts`).
    pub battery_power_max_kw: f64,
    /// The battery's usable energy basis \[J\] (`res.energy_capacity_joules`):
    /// `SoC⁺ = SoC − P_chem·dt/E`, and the C-rate is `P/(E in Wh)`.
    pub battery_energy_j: f64,
    /// C-rate grid of the battery's efficiency (`res.eff_interp`), increasing;
    /// one point: a constant efficiency.
    pub battery_c_rate: Vec<f64>,
    /// The battery's efficiency at each C-rate, in (0, 1]: chemical power
    /// `P/η` discharging, `P·η` charging (clamped at the grid's ends, as FASTSim).
    pub battery_efficiency: Vec<f64>,
    /// The engine's power ramp \[s\] (`fc.pwr_ramp_lag_seconds`): its output may
    /// rise by `P_max/lag` per second from the last step's (a causal
    /// strategy's limit; the DP's candidates ignore it: a relaxation).
    pub engine_ramp_lag_s: f64,
    /// The floor of the ramp's limit \[kW\] (`fc.pwr_out_max_init_watts`).
    pub engine_power_init_kw: f64,
    /// Step of the engine's output-power levels with the engine on \[kW\] (the
    /// candidates; the controller's own operating point is a level too).
    pub engine_power_step_kw: f64,
    /// FASTSim's controller (`pt_cntrl.RGWDB`); `None`: the file had another.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<RgwdbConfig>,
}

/// FASTSim 3's `RESGreedyWithDynamicBuffers` parameters (fastsim-core
/// `src/vehicle/hev.rs`), in SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RgwdbConfig {
    /// Speed whose kinetic energy above `soc_min` starts derating discharge [m/s].
    pub speed_soc_disch_buffer_mps: f64,
    /// Its multiplier.
    pub speed_soc_disch_buffer_coeff: f64,
    /// Speed whose kinetic energy above `soc_min` forces the engine on [m/s].
    pub speed_soc_fc_on_buffer_mps: f64,
    /// Its multiplier.
    pub speed_soc_fc_on_buffer_coeff: f64,
    /// Speed above which kinetic energy below `soc_max` derates charging [m/s].
    pub speed_soc_regen_buffer_mps: f64,
    /// Its multiplier.
    pub speed_soc_regen_buffer_coeff: f64,
    /// Least time the engine stays on once started \[s\].
    pub fc_min_time_on_s: f64,
    /// Speed above which the engine is forced on [m/s].
    pub speed_fc_forced_on_mps: f64,
    /// Share of engine plus motor power above which demand forces the engine on.
    pub frac_pwr_demand_fc_forced_on: f64,
    /// The engine runs at least at this share of its peak-efficiency power.
    pub frac_of_most_eff_pwr_to_run_fc: f64,
    /// Below this engine temperature the engine is forced on \[K\] (a car with
    /// a thermal model).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temp_fc_forced_on_k: Option<f64>,
    /// Warm enough to be allowed off \[K\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temp_fc_allowed_off_k: Option<f64>,
}

impl FastsimConfig {
    /// Every value in range; `peak_kw` is the engine's peak power.
    pub(super) fn validate(&self, v: &Validator, peak_kw: f64) -> Result<(), VehicleError> {
        v.efficiency(
            "fastsim.transmission_efficiency",
            self.transmission_efficiency,
        )?;
        v.positive("fastsim.battery_power_max_kw", self.battery_power_max_kw)?;
        v.positive("fastsim.battery_energy_j", self.battery_energy_j)?;
        if self.battery_c_rate.is_empty() {
            return Err(v.invalid("fastsim.battery_c_rate", "needs at least one point".into()));
        }
        if self.battery_c_rate.len() > 1 {
            v.increasing("fastsim.battery_c_rate", &self.battery_c_rate)?;
        }
        v.same_len(
            "fastsim.battery_efficiency",
            &self.battery_efficiency,
            "fastsim.battery_c_rate",
            self.battery_c_rate.len(),
        )?;
        for &e in &self.battery_efficiency {
            v.efficiency("fastsim.battery_efficiency", e)?;
        }
        v.positive("fastsim.engine_ramp_lag_s", self.engine_ramp_lag_s)?;
        v.range(
            "fastsim.engine_power_init_kw",
            self.engine_power_init_kw,
            0.0,
            peak_kw,
        )?;
        v.range(
            "fastsim.engine_power_step_kw",
            self.engine_power_step_kw,
            peak_kw / 2000.0,
            peak_kw,
        )?;
        if let Some(c) = &self.controller {
            c.validate(v)?;
        }
        Ok(())
    }
}

impl RgwdbConfig {
    fn validate(&self, v: &Validator) -> Result<(), VehicleError> {
        let f = |n: &str| format!("fastsim.controller.{n}");
        for (name, x) in [
            (
                "speed_soc_disch_buffer_mps",
                self.speed_soc_disch_buffer_mps,
            ),
            (
                "speed_soc_disch_buffer_coeff",
                self.speed_soc_disch_buffer_coeff,
            ),
            (
                "speed_soc_fc_on_buffer_mps",
                self.speed_soc_fc_on_buffer_mps,
            ),
            (
                "speed_soc_fc_on_buffer_coeff",
                self.speed_soc_fc_on_buffer_coeff,
            ),
            (
                "speed_soc_regen_buffer_mps",
                self.speed_soc_regen_buffer_mps,
            ),
            (
                "speed_soc_regen_buffer_coeff",
                self.speed_soc_regen_buffer_coeff,
            ),
            ("fc_min_time_on_s", self.fc_min_time_on_s),
            ("speed_fc_forced_on_mps", self.speed_fc_forced_on_mps),
            (
                "frac_of_most_eff_pwr_to_run_fc",
                self.frac_of_most_eff_pwr_to_run_fc,
            ),
        ] {
            v.non_negative(&f(name), x)?;
        }
        v.range(
            &f("frac_pwr_demand_fc_forced_on"),
            self.frac_pwr_demand_fc_forced_on,
            0.0,
            1.0,
        )?;
        match (self.temp_fc_forced_on_k, self.temp_fc_allowed_off_k) {
            (None, None) => {}
            (Some(on), Some(off)) => {
                v.positive(&f("temp_fc_forced_on_k"), on)?;
                if off < on {
                    return Err(v.invalid(
                        &f("temp_fc_allowed_off_k"),
                        format!("{off} K is below temp_fc_forced_on_k ({on} K)"),
                    ));
                }
            }
            _ => {
                return Err(v.invalid(
                    &f("temp_fc_forced_on_k"),
                    "give both temp_fc_forced_on_k and temp_fc_allowed_off_k, or neither (FASTSim's rule)".into(),
                ))
            }
        }
        Ok(())
    }
}
