//! The `[engine]` section: full-load curve, fuel model and start cost.

use serde::{Deserialize, Serialize};

use super::maps::{EfficiencyCurveConfig, MapConfig};
use super::thermal::EngineThermalConfig;
use super::validator::{Validator, MAX_SPEED_RPM, MAX_TORQUE_NM};
use crate::error::VehicleError;

/// Combustion engine: full-load curve, fuel model (a Willans line that
/// generates the fuel map, a speed-independent `efficiency_curve`, or a
/// measured `fuel_map`), start cost. The Willans fields are needed only
/// without a map or a curve, the map steps without a map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct EngineConfig {
    /// Needed by the Willans model's friction only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacement_l: Option<f64>,
    pub idle_speed_rpm: f64,
    pub max_speed_rpm: f64,
    pub full_load_speed_rpm: Vec<f64>,
    pub full_load_torque_nm: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub willans_e0: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub willans_e1: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_mep0_bar: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_mep1_bar: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_mep2_bar: Option<f64>,
    pub fuel_lhv_mj_per_kg: f64,
    pub fuel_density_kg_per_l: f64,
    pub start_fuel_g: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map_speed_step_rpm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map_torque_step_nm: Option<f64>,
    /// Efficiency against output power (FASTSim's engine model), sampled into
    /// the fuel map on the map steps; overrides the Willans model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub efficiency_curve: Option<EfficiencyCurveConfig>,
    /// Measured fuel rate [g/s] over speed × torque; overrides the Willans model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fuel_map: Option<MapConfig>,
    /// FASTSim 3's lumped engine-temperature model (`[engine.thermal]`):
    /// without it the engine is warm throughout.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal: Option<EngineThermalConfig>,
}

impl EngineConfig {
    /// The peak power on the points of the full-load curve \[kW\].
    pub(super) fn peak_power_kw(&self) -> f64 {
        self.full_load_speed_rpm
            .iter()
            .zip(&self.full_load_torque_nm)
            .map(|(n, t)| n * crate::vehicle::RPM * t / 1e3)
            .fold(0.0, f64::max)
    }

    /// The speeds, the full-load curve and the fuel model (the one the file
    /// gives complete, the others' fields checked wherever given).
    pub(super) fn validate(&self, v: &Validator) -> Result<(), VehicleError> {
        v.positive("engine.idle_speed_rpm", self.idle_speed_rpm)?;
        if self.max_speed_rpm <= self.idle_speed_rpm {
            return Err(v.invalid(
                "engine.max_speed_rpm",
                format!(
                    "{} must exceed idle_speed_rpm ({})",
                    self.max_speed_rpm, self.idle_speed_rpm
                ),
            ));
        }
        v.increasing("engine.full_load_speed_rpm", &self.full_load_speed_rpm)?;
        v.same_len(
            "engine.full_load_torque_nm",
            &self.full_load_torque_nm,
            "engine.full_load_speed_rpm",
            self.full_load_speed_rpm.len(),
        )?;
        for &t in &self.full_load_torque_nm {
            v.positive("engine.full_load_torque_nm", t)?;
            v.range("engine.full_load_torque_nm", t, 0.0, MAX_TORQUE_NM)?;
        }
        v.range(
            "engine.max_speed_rpm",
            self.max_speed_rpm,
            0.0,
            MAX_SPEED_RPM,
        )?;
        let (first, last) = (
            self.full_load_speed_rpm[0],
            self.full_load_speed_rpm[self.full_load_speed_rpm.len() - 1],
        );
        if first > self.idle_speed_rpm || last < self.max_speed_rpm {
            return Err(v.invalid(
                "engine.full_load_speed_rpm",
                format!(
                    "must cover idle to max speed ({} to {} rpm), covers {first} to {last}",
                    self.idle_speed_rpm, self.max_speed_rpm
                ),
            ));
        }
        // The Willans model: needed without a fuel map, checked wherever given.
        let willans = [
            ("engine.displacement_l", self.displacement_l),
            ("engine.willans_e0", self.willans_e0),
            ("engine.willans_e1", self.willans_e1),
            ("engine.friction_mep0_bar", self.friction_mep0_bar),
            ("engine.friction_mep1_bar", self.friction_mep1_bar),
            ("engine.friction_mep2_bar", self.friction_mep2_bar),
            ("engine.map_speed_step_rpm", self.map_speed_step_rpm),
            ("engine.map_torque_step_nm", self.map_torque_step_nm),
        ];
        if self.fuel_map.is_some() && self.efficiency_curve.is_some() {
            return Err(v.invalid(
                "engine.efficiency_curve",
                "an engine has one fuel model: give [engine.fuel_map] or [engine.efficiency_curve], not both".into(),
            ));
        }
        if self.fuel_map.is_none() {
            let needed = if self.efficiency_curve.is_some() {
                &willans[6..]
            } else {
                &willans[..]
            };
            if let Some((field, _)) = needed.iter().find(|(_, x)| x.is_none()) {
                return Err(v.invalid(
                    field,
                    if self.efficiency_curve.is_some() {
                        "missing: the fuel map is sampled from [engine.efficiency_curve] on map_speed_step_rpm × map_torque_step_nm".into()
                    } else {
                        "missing: without an [engine.fuel_map] or [engine.efficiency_curve] the fuel map is generated from the Willans model, which needs displacement_l, willans_e0, willans_e1, friction_mep0/1/2_bar, map_speed_step_rpm and map_torque_step_nm".into()
                    },
                ));
            }
        }
        if let Some(curve) = &self.efficiency_curve {
            curve.validate(v, "engine.efficiency_curve", self.peak_power_kw())?;
            if let Some(idle) = curve.idle_fuel_kw {
                v.range("engine.efficiency_curve.idle_fuel_kw", idle, 0.0, 1e3)?;
            }
            // Fuel power must not fall as output rises (checked finely).
            let top = curve.output_power_kw[curve.output_power_kw.len() - 1] * 1e3;
            let mut last = curve.fuel_power_w(0.0);
            for k in 1..=4096 {
                let p = top * f64::from(k) / 4096.0;
                let f = curve.fuel_power_w(p);
                if f < last * (1.0 - 1e-12) {
                    return Err(v.invalid(
                        "engine.efficiency_curve.efficiency",
                        format!("the fuel power P/η falls from {:.0} W to {f:.0} W near {:.2} kW: efficiency rises faster than power there", last, p / 1e3),
                    ));
                }
                last = f;
            }
        }
        if let Some(e0) = self.willans_e0 {
            v.range("engine.willans_e0", e0, 0.0, 1.0)?;
            let e_at_max = e0 - self.willans_e1.unwrap_or(0.0) * self.max_speed_rpm / 1000.0;
            if !(e_at_max > 0.0 && e_at_max < 1.0) {
                return Err(v.invalid("engine.willans_e1", format!("the efficiency e0 − e1·n/1000 is {e_at_max:.3} at max speed; it must stay in (0, 1)")));
            }
        }
        for (field, value) in &willans[3..6] {
            if let Some(x) = value {
                v.non_negative(field, *x)?;
            }
        }
        if let Some(t) = &self.thermal {
            t.validate(v)?;
        }
        v.positive("engine.fuel_lhv_mj_per_kg", self.fuel_lhv_mj_per_kg)?;
        v.positive("engine.fuel_density_kg_per_l", self.fuel_density_kg_per_l)?;
        // Physical ranges (a start of at most 100 g of fuel; petrol and diesel
        // hold 42–44 MJ/kg, hydrogen 120): beyond them a value is a typo.
        v.range("engine.start_fuel_g", self.start_fuel_g, 0.0, 100.0)?;
        v.range(
            "engine.fuel_lhv_mj_per_kg",
            self.fuel_lhv_mj_per_kg,
            1.0,
            200.0,
        )?;
        if let Some(d) = self.displacement_l {
            v.range("engine.displacement_l", d, 0.01, 100.0)?;
        }
        for (field, value) in &willans[6..] {
            if let Some(x) = value {
                v.positive(field, *x)?;
            }
        }
        if let (None, Some(ds), Some(dt)) = (
            &self.fuel_map,
            self.map_speed_step_rpm,
            self.map_torque_step_nm,
        ) {
            let t_max = self.full_load_torque_nm.iter().copied().fold(0.0, f64::max);
            v.map_size("engine", self.max_speed_rpm / ds, t_max / dt)?;
        }
        if let Some(m) = &self.fuel_map {
            m.validate(v, "engine.fuel_map")?;
            for (i, row) in m.values.iter().enumerate() {
                for (j, &f) in row.iter().enumerate() {
                    if f < 0.0 {
                        return Err(v.invalid(
                            "engine.fuel_map.values",
                            format!("fuel rate {f} g/s at row {i}, column {j} is negative"),
                        ));
                    }
                    if j > 0 && f < row[j - 1] {
                        return Err(v.invalid(
                            "engine.fuel_map.values",
                            format!("fuel rate must not fall as torque rises; row {i} ({} rpm) falls from {} to {f} g/s between {} and {} Nm", m.speed_rpm[i], row[j - 1], m.torque_nm[j - 1], m.torque_nm[j]),
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}
