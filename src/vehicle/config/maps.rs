//! Tables a section may give instead of its model: a measured map over speed ×
//! torque (`[engine.fuel_map]`, `[motor.loss_map]`, …) and an efficiency curve
//! over output power (`[engine.efficiency_curve]`, …).

use serde::{Deserialize, Serialize};

use super::validator::Validator;
use crate::error::VehicleError;

/// An efficiency curve may end this far (relative) below the component's peak
/// power: the rounding of a written file, whose curve is clamped beyond.
const CURVE_PEAK_REL_TOL: f64 = 1e-5;

/// A measured map on a speed × torque grid: `values[i][j]` at
/// `(speed_rpm[i], torque_nm[j])`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapConfig {
    /// Speed axis \[rpm\], strictly increasing.
    pub speed_rpm: Vec<f64>,
    /// Torque axis \[Nm\], strictly increasing.
    pub torque_nm: Vec<f64>,
    /// One row per speed, one value per torque.
    pub values: Vec<Vec<f64>>,
}

impl MapConfig {
    /// Strictly increasing axes and one value per grid point; `field` names the
    /// table (`engine.fuel_map`).
    pub(super) fn validate(&self, v: &Validator, field: &str) -> Result<(), VehicleError> {
        v.increasing(&format!("{field}.speed_rpm"), &self.speed_rpm)?;
        v.increasing(&format!("{field}.torque_nm"), &self.torque_nm)?;
        if self.values.len() != self.speed_rpm.len() {
            return Err(v.invalid(
                &format!("{field}.values"),
                format!(
                    "has {} rows but speed_rpm has {} entries",
                    self.values.len(),
                    self.speed_rpm.len()
                ),
            ));
        }
        for (i, row) in self.values.iter().enumerate() {
            v.same_len(
                &format!("{field}.values[{i}]"),
                row,
                &format!("{field}.torque_nm"),
                self.torque_nm.len(),
            )?;
        }
        Ok(())
    }
}

/// Efficiency against output power, independent of speed (FASTSim's model of
/// engines and machines): `efficiency[i]` at `output_power_kw[i]`, linear in
/// between. An engine's fuel power at output `P > 0` is `P/η(P)` plus
/// `idle_fuel_kw`; a machine's electrical power is `P/η(|P|)` motoring and
/// `P·η(|P|)` generating.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EfficiencyCurveConfig {
    /// Output (shaft) power \[kW\], from 0, strictly increasing, up to the peak.
    pub output_power_kw: Vec<f64>,
    /// Efficiency at each power, in (0, 1] (at 0 kW only the slope matters).
    pub efficiency: Vec<f64>,
    /// Engines: fuel power with the engine on at no output \[kW\] (FASTSim's
    /// `pwr_idle_fuel_watts`); machines: not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub idle_fuel_kw: Option<f64>,
}

impl EfficiencyCurveConfig {
    /// Efficiency at output power `p_w` \[W\] (clamped to the curve's ends).
    pub fn efficiency_at(&self, p_w: f64) -> f64 {
        let (i, f) = crate::vehicle::table::locate(&self.output_power_kw, p_w / 1e3);
        self.efficiency[i] + f * (self.efficiency[i + 1] - self.efficiency[i])
    }

    /// An engine's fuel power at output `p_w` \[W\]: `P/η(P)` plus idle fuel.
    pub fn fuel_power_w(&self, p_w: f64) -> f64 {
        let idle = self.idle_fuel_kw.unwrap_or(0.0) * 1e3;
        if p_w <= 0.0 {
            idle
        } else {
            p_w / self.efficiency_at(p_w) + idle
        }
    }

    /// A machine's loss at mechanical power `p_w` \[W\] (> 0 motoring).
    pub fn machine_loss_w(&self, p_w: f64) -> f64 {
        let eta = self.efficiency_at(p_w.abs());
        if p_w >= 0.0 {
            p_w / eta - p_w
        } else {
            -p_w * (1.0 - eta)
        }
    }

    /// A curve that starts at 0 kW and reaches `peak_kw`; `field` names it
    /// (`engine.efficiency_curve`).
    pub(super) fn validate(
        &self,
        v: &Validator,
        field: &str,
        peak_kw: f64,
    ) -> Result<(), VehicleError> {
        let powers = format!("{field}.output_power_kw");
        if self.output_power_kw.len() < 2 {
            return Err(v.invalid(&powers, "needs at least two points".into()));
        }
        v.increasing(&powers, &self.output_power_kw)?;
        v.same_len(
            &format!("{field}.efficiency"),
            &self.efficiency,
            &powers,
            self.output_power_kw.len(),
        )?;
        if self.output_power_kw[0] != 0.0 {
            return Err(v.invalid(
                &powers,
                format!("must start at 0 kW, starts at {}", self.output_power_kw[0]),
            ));
        }
        let last = self.output_power_kw[self.output_power_kw.len() - 1];
        if last < peak_kw * (1.0 - CURVE_PEAK_REL_TOL) {
            return Err(v.invalid(
                &powers,
                format!("ends at {last} kW, below the peak power ({peak_kw:.1} kW): the curve must cover every power the component gives"),
            ));
        }
        for &eta in &self.efficiency {
            if !(eta > 0.0 && eta <= 1.0) {
                return Err(v.invalid(
                    &format!("{field}.efficiency"),
                    format!("{eta} is not an efficiency in (0, 1]"),
                ));
            }
        }
        Ok(())
    }
}
