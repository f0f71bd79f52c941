//! The `[battery]` section: the equivalent circuit, its limits, the SoC window
//! and mission, the auxiliary load.

use serde::{Deserialize, Serialize};

use super::validator::Validator;
use crate::error::VehicleError;

/// Battery equivalent circuit, limits, SoC window and mission, auxiliary load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct BatteryConfig {
    pub capacity_ah: f64,
    pub soc_breakpoints: Vec<f64>,
    pub voc_v: Vec<f64>,
    pub r_discharge_ohm: Vec<f64>,
    pub r_charge_ohm: Vec<f64>,
    pub current_max_discharge_a: f64,
    pub current_max_charge_a: f64,
    pub soc_min: f64,
    pub soc_max: f64,
    pub soc_init: f64,
    pub soc_final: f64,
    pub aux_power_w: f64,
}

impl BatteryConfig {
    /// The circuit's tables over SoC, the current limits and the SoC window
    /// with the mission inside it.
    /// `efficiency_battery`: the losses are the layout's (a `fastsim` car's
    /// battery efficiency), so the resistances may be 0.
    pub(super) fn validate(
        &self,
        v: &Validator,
        efficiency_battery: bool,
    ) -> Result<(), VehicleError> {
        v.positive("battery.capacity_ah", self.capacity_ah)?;
        v.increasing("battery.soc_breakpoints", &self.soc_breakpoints)?;
        if self.soc_breakpoints[0] < 0.0
            || self.soc_breakpoints[self.soc_breakpoints.len() - 1] > 1.0
        {
            return Err(v.invalid("battery.soc_breakpoints", "must lie within [0, 1]".into()));
        }
        let n = self.soc_breakpoints.len();
        v.same_len("battery.voc_v", &self.voc_v, "battery.soc_breakpoints", n)?;
        v.same_len(
            "battery.r_discharge_ohm",
            &self.r_discharge_ohm,
            "battery.soc_breakpoints",
            n,
        )?;
        v.same_len(
            "battery.r_charge_ohm",
            &self.r_charge_ohm,
            "battery.soc_breakpoints",
            n,
        )?;
        for &x in &self.voc_v {
            v.positive("battery.voc_v", x)?;
        }
        // Flat is allowed (a battery known only by its energy, as FASTSim's).
        if self.voc_v.windows(2).any(|w| w[1] < w[0]) {
            return Err(v.invalid(
                "battery.voc_v",
                "open-circuit voltage must not fall as SoC rises".into(),
            ));
        }
        for (field, r) in [
            ("battery.r_discharge_ohm", &self.r_discharge_ohm),
            ("battery.r_charge_ohm", &self.r_charge_ohm),
        ] {
            for &x in r {
                if efficiency_battery {
                    v.non_negative(field, x)?;
                } else {
                    v.positive(field, x)?;
                }
            }
        }
        v.positive(
            "battery.current_max_discharge_a",
            self.current_max_discharge_a,
        )?;
        v.positive("battery.current_max_charge_a", self.current_max_charge_a)?;
        v.range("battery.soc_min", self.soc_min, 0.0, 1.0)?;
        v.range("battery.soc_max", self.soc_max, 0.0, 1.0)?;
        if self.soc_min >= self.soc_max {
            return Err(v.invalid(
                "battery.soc_min",
                format!(
                    "soc_min ({}) must be below soc_max ({}); are the limits reversed?",
                    self.soc_min, self.soc_max
                ),
            ));
        }
        v.range(
            "battery.soc_init",
            self.soc_init,
            self.soc_min,
            self.soc_max,
        )?;
        v.range(
            "battery.soc_final",
            self.soc_final,
            self.soc_min,
            self.soc_max,
        )?;
        v.non_negative("battery.aux_power_w", self.aux_power_w)?;
        Ok(())
    }
}
