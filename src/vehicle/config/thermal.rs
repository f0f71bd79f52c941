//! The `[engine.thermal]` section: FASTSim 3's lumped engine-temperature model
//! (`FuelConverterThermal`), optional. The model itself is
//! [`crate::vehicle::thermal::EngineThermal`]; docs/fastsim-import.md names the
//! FASTSim field each comes from.

use serde::{Deserialize, Serialize};

use super::validator::Validator;
use crate::error::VehicleError;

/// The engine's lumped thermal mass, its heat from combustion, its heat to
/// ambient and the efficiency coefficient it gives. Temperatures in kelvin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineThermalConfig {
    /// Heat capacitance of block and coolant [J/K] (> 0).
    pub heat_capacitance_j_per_k: f64,
    /// Characteristic length for convection \[m\] (the engine as a sphere of
    /// this diameter; its area `π·L²/4`).
    pub length_for_convection_m: f64,
    /// Heat transfer coefficient to ambient with the car stopped [W/(m²·K)].
    pub htc_to_amb_stop_w_per_m2k: f64,
    /// Conductance from the combustion gas (at the adiabatic flame
    /// temperature) to the block [W/K].
    pub conductance_from_comb_w_per_k: f64,
    /// Largest share of the fuel heat (fuel power less shaft power) that goes
    /// to the block, in \[0, 1\]; the rest leaves with the exhaust.
    pub max_frac_from_comb: f64,
    /// Temperature at which the thermostat starts to open \[K\].
    pub tstat_start_open_k: f64,
    /// Temperature rise over which it opens fully \[K\] (> 0).
    pub tstat_delta_k: f64,
    /// Radiator effectiveness: the heat rejected with the thermostat open,
    /// car stopped, over the passive rejection (≥ 1).
    pub radiator_effectiveness: f64,
    /// Adiabatic flame temperature of the combustion gas \[K\] (FASTSim's
    /// value for petrol at 22 °C: 3153.8 K).
    pub adiabatic_flame_temp_k: f64,
    /// Ambient temperature \[K\].
    pub ambient_k: f64,
    /// The engine's temperature at the start of a cycle \[K\] (a problem
    /// setting: `--engine-temp-start` overrides it).
    pub temp_start_k: f64,
    /// How the engine's efficiency depends on its temperature.
    pub efficiency: ThermalEfficiencyConfig,
}

/// FASTSim's `fc_eff_model`: the coefficient `c(T)` that multiplies the
/// engine's efficiency map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "lowercase", deny_unknown_fields)]
pub enum ThermalEfficiencyConfig {
    /// `c(T) = max(minimum, 1 − exp(−(T − offset_k)/lag_k))`.
    Exponential {
        /// Temperature at which the coefficient starts to rise above 0 \[K\].
        offset_k: f64,
        /// Its exponential scale \[K\] (> 0).
        lag_k: f64,
        /// Its floor, in (0, 1\].
        minimum: f64,
    },
    /// `c(T) = max(minimum, min(1, offset + slope_per_k·T))`.
    Linear {
        /// The coefficient at 0 K.
        offset: f64,
        /// Its slope [1/K].
        slope_per_k: f64,
        /// Its floor, in (0, 1\].
        minimum: f64,
    },
}

impl EngineThermalConfig {
    /// Checks the section where it stands alone (an exported problem's
    /// `thermal.model`), `file` naming where it came from; the fields are
    /// named as in the vehicle file (`engine.thermal.*`).
    pub fn check(&self, file: &str) -> Result<(), VehicleError> {
        self.validate(&Validator { file })
    }

    /// Every field finite and in its physical range.
    pub(super) fn validate(&self, v: &Validator) -> Result<(), VehicleError> {
        let f = |name: &str| format!("engine.thermal.{name}");
        v.positive(
            &f("heat_capacitance_j_per_k"),
            self.heat_capacitance_j_per_k,
        )?;
        v.positive(&f("length_for_convection_m"), self.length_for_convection_m)?;
        v.non_negative(
            &f("htc_to_amb_stop_w_per_m2k"),
            self.htc_to_amb_stop_w_per_m2k,
        )?;
        v.non_negative(
            &f("conductance_from_comb_w_per_k"),
            self.conductance_from_comb_w_per_k,
        )?;
        v.range(&f("max_frac_from_comb"), self.max_frac_from_comb, 0.0, 1.0)?;
        v.positive(&f("tstat_delta_k"), self.tstat_delta_k)?;
        v.finite(&f("radiator_effectiveness"), self.radiator_effectiveness)?;
        if self.radiator_effectiveness < 1.0 {
            return Err(v.invalid(
                &f("radiator_effectiveness"),
                format!(
                    "{} must be ≥ 1: the radiator adds to the passive heat rejection",
                    self.radiator_effectiveness
                ),
            ));
        }
        // Temperatures: above 150 K and below 1000 K (coolant and block); the
        // flame far above both.
        for (name, t) in [
            ("ambient_k", self.ambient_k),
            ("temp_start_k", self.temp_start_k),
            ("tstat_start_open_k", self.tstat_start_open_k),
        ] {
            v.range(&f(name), t, 150.0, 1000.0)?;
        }
        if self.tstat_start_open_k <= self.ambient_k {
            return Err(v.invalid(
                &f("tstat_start_open_k"),
                format!(
                    "the thermostat opens at {} K, not above the ambient {} K: it would cool the engine below ambient",
                    self.tstat_start_open_k, self.ambient_k
                ),
            ));
        }
        v.range(
            &f("adiabatic_flame_temp_k"),
            self.adiabatic_flame_temp_k,
            1000.0,
            5000.0,
        )?;
        match self.efficiency {
            ThermalEfficiencyConfig::Exponential {
                offset_k,
                lag_k,
                minimum,
            } => {
                v.range(&f("efficiency.offset_k"), offset_k, 0.0, 1000.0)?;
                v.positive(&f("efficiency.lag_k"), lag_k)?;
                v.positive(&f("efficiency.minimum"), minimum)?;
                v.range(&f("efficiency.minimum"), minimum, 0.0, 1.0)?;
            }
            ThermalEfficiencyConfig::Linear {
                offset,
                slope_per_k,
                minimum,
            } => {
                v.finite(&f("efficiency.offset"), offset)?;
                v.finite(&f("efficiency.slope_per_k"), slope_per_k)?;
                v.positive(&f("efficiency.minimum"), minimum)?;
                v.range(&f("efficiency.minimum"), minimum, 0.0, 1.0)?;
            }
        }
        Ok(())
    }
}
