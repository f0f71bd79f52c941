//! A machine section (`[motor]`, `[isg]`, `[generator]`): limits, transmission
//! and loss model.

use serde::{Deserialize, Serialize};

use super::engine::EngineConfig;
use super::maps::{EfficiencyCurveConfig, MapConfig};
use super::validator::{Validator, MAX_SPEED_RPM, MAX_TORQUE_NM};
use crate::error::VehicleError;

/// Largest power of an electric machine [kW].
const MAX_POWER_KW: f64 = 1e4;

/// An electric machine and its transmission. Its losses come from the loss
/// model `k0 + kc·T² + ki·ω + kw·ω³` (the four `loss_*` fields), from a
/// speed-independent `efficiency_curve`, or from a measured `loss_map`; the
/// loss-model fields are needed only without the other two.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct MachineConfig {
    pub gear_ratio: f64,
    pub transmission_efficiency: f64,
    pub max_torque_nm: f64,
    pub max_power_kw: f64,
    pub max_speed_rpm: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_k0_w: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_kc_w_per_nm2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_ki_w_s_per_rad: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_kw_w_s3_per_rad3: Option<f64>,
    pub map_speed_step_rpm: f64,
    pub map_torque_step_nm: f64,
    /// Efficiency against output power (FASTSim's machine model), sampled into
    /// the loss map; overrides the loss model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub efficiency_curve: Option<EfficiencyCurveConfig>,
    /// Measured loss \[W\] over speed × torque (motoring > 0, generating < 0 torque);
    /// overrides the loss model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_map: Option<MapConfig>,
}

impl MachineConfig {
    /// The section `name` (`motor`, `isg`, `generator`): its limits and its
    /// one loss model.
    pub(super) fn validate(&self, v: &Validator, name: &str) -> Result<(), VehicleError> {
        let f = |s: &str| format!("{name}.{s}");
        v.positive(&f("gear_ratio"), self.gear_ratio)?;
        v.efficiency(&f("transmission_efficiency"), self.transmission_efficiency)?;
        v.positive(&f("max_torque_nm"), self.max_torque_nm)?;
        v.positive(&f("max_power_kw"), self.max_power_kw)?;
        v.positive(&f("max_speed_rpm"), self.max_speed_rpm)?;
        v.range(&f("max_torque_nm"), self.max_torque_nm, 0.0, MAX_TORQUE_NM)?;
        v.range(&f("max_power_kw"), self.max_power_kw, 0.0, MAX_POWER_KW)?;
        v.range(&f("max_speed_rpm"), self.max_speed_rpm, 0.0, MAX_SPEED_RPM)?;
        if self.loss_map.is_some() && self.efficiency_curve.is_some() {
            return Err(v.invalid(
                &f("efficiency_curve"),
                format!("a machine has one loss model: give [{name}.loss_map] or [{name}.efficiency_curve], not both"),
            ));
        }
        for (field, k) in [
            ("loss_k0_w", self.loss_k0_w),
            ("loss_kc_w_per_nm2", self.loss_kc_w_per_nm2),
            ("loss_ki_w_s_per_rad", self.loss_ki_w_s_per_rad),
            ("loss_kw_w_s3_per_rad3", self.loss_kw_w_s3_per_rad3),
        ] {
            match k {
                Some(x) => v.non_negative(&f(field), x)?,
                None if self.loss_map.is_none() && self.efficiency_curve.is_none() => {
                    return Err(v.invalid(
                        &f(field),
                        format!("missing: without [{name}.loss_map] or [{name}.efficiency_curve] the loss map is generated from the loss model, which needs loss_k0_w, loss_kc_w_per_nm2, loss_ki_w_s_per_rad and loss_kw_w_s3_per_rad3"),
                    ))
                }
                None => {}
            }
        }
        if let Some(curve) = &self.efficiency_curve {
            curve.validate(v, &f("efficiency_curve"), self.max_power_kw)?;
            if curve.idle_fuel_kw.is_some() {
                return Err(v.invalid(
                    &f("efficiency_curve.idle_fuel_kw"),
                    "belongs to an engine's curve; a machine has no idle fuel".into(),
                ));
            }
        }
        v.positive(&f("map_speed_step_rpm"), self.map_speed_step_rpm)?;
        v.positive(&f("map_torque_step_nm"), self.map_torque_step_nm)?;
        if self.loss_map.is_none() {
            v.map_size(
                name,
                self.max_speed_rpm / self.map_speed_step_rpm,
                2.0 * self.max_torque_nm / self.map_torque_step_nm,
            )?;
        }
        if let Some(map) = &self.loss_map {
            let field = f("loss_map");
            map.validate(v, &field)?;
            if map.values.iter().flatten().any(|&l| l < 0.0) {
                return Err(v.invalid(&format!("{field}.values"), "losses must be ≥ 0 W".into()));
            }
            if map.torque_nm[0] > -self.max_torque_nm
                || map.torque_nm[map.torque_nm.len() - 1] < self.max_torque_nm
            {
                return Err(v.invalid(
                    &format!("{field}.torque_nm"),
                    format!(
                        "must cover −max_torque_nm to +max_torque_nm (±{})",
                        self.max_torque_nm
                    ),
                ));
            }
        }
        Ok(())
    }

    /// A machine on the crankshaft (the ISG, a generator) must turn at engine
    /// idle through its ratio; `reason` says so in the error.
    pub(super) fn validate_turns_at_idle(
        &self,
        v: &Validator,
        name: &str,
        e: &EngineConfig,
        reason: &str,
    ) -> Result<(), VehicleError> {
        if self.max_speed_rpm < e.idle_speed_rpm * self.gear_ratio {
            return Err(v.invalid(&format!("{name}.max_speed_rpm"), reason.into()));
        }
        Ok(())
    }
}
