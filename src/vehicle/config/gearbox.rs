//! The `[gearbox]` section: ratios, efficiencies and the shift schedule.

use serde::{Deserialize, Serialize};

use super::engine::EngineConfig;
use super::validator::Validator;
use crate::error::VehicleError;

/// Gearbox, final drive and shift schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct GearboxConfig {
    pub ratios: Vec<f64>,
    pub final_drive_ratio: f64,
    pub gearbox_efficiency: f64,
    pub final_drive_efficiency: f64,
    pub shift_low_rpm: f64,
    pub shift_high_rpm: f64,
    pub shift_power_ref_kw: f64,
}

impl GearboxConfig {
    /// The ratios, the efficiencies and the shift schedule against the
    /// engine's speeds.
    pub(super) fn validate(&self, v: &Validator, e: &EngineConfig) -> Result<(), VehicleError> {
        if self.ratios.is_empty() {
            return Err(v.invalid("gearbox.ratios", "needs at least one gear".into()));
        }
        for &r in &self.ratios {
            v.positive("gearbox.ratios", r)?;
        }
        if self.ratios.windows(2).any(|w| w[1] >= w[0]) {
            return Err(v.invalid(
                "gearbox.ratios",
                "must decrease strictly from first gear to top gear".into(),
            ));
        }
        v.positive("gearbox.final_drive_ratio", self.final_drive_ratio)?;
        v.efficiency("gearbox.gearbox_efficiency", self.gearbox_efficiency)?;
        v.efficiency(
            "gearbox.final_drive_efficiency",
            self.final_drive_efficiency,
        )?;
        v.positive("gearbox.shift_low_rpm", self.shift_low_rpm)?;
        v.finite("gearbox.shift_high_rpm", self.shift_high_rpm)?;
        if self.shift_high_rpm < self.shift_low_rpm || self.shift_high_rpm > e.max_speed_rpm {
            return Err(v.invalid(
                "gearbox.shift_high_rpm",
                format!(
                    "must lie between shift_low_rpm ({}) and engine.max_speed_rpm ({})",
                    self.shift_low_rpm, e.max_speed_rpm
                ),
            ));
        }
        v.positive("gearbox.shift_power_ref_kw", self.shift_power_ref_kw)?;
        Ok(())
    }
}
