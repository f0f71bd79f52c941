//! The `[chassis]` section: body, road load and brake balance.

use serde::{Deserialize, Serialize};

use super::validator::Validator;
use crate::error::VehicleError;

/// Body and road-load parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ChassisConfig {
    pub mass_kg: f64,
    pub rotating_mass_factor: f64,
    pub drag_coefficient: f64,
    pub frontal_area_m2: f64,
    pub rolling_resistance: f64,
    pub wheel_radius_m: f64,
    /// Through-the-road: share of the braking force on the rear (motor) axle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rear_brake_share: Option<f64>,
    /// P2, series and power-split: share of the braking force on the driven (motor) axle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub driven_axle_brake_share: Option<f64>,
    pub air_density_kgpm3: f64,
    pub gravity_mps2: f64,
}

impl ChassisConfig {
    /// The body and road-load fields.
    pub(super) fn validate(&self, v: &Validator) -> Result<(), VehicleError> {
        v.positive("chassis.mass_kg", self.mass_kg)?;
        v.range(
            "chassis.rotating_mass_factor",
            self.rotating_mass_factor,
            1.0,
            2.0,
        )?;
        v.positive("chassis.drag_coefficient", self.drag_coefficient)?;
        v.positive("chassis.frontal_area_m2", self.frontal_area_m2)?;
        v.range(
            "chassis.rolling_resistance",
            self.rolling_resistance,
            0.0,
            0.1,
        )?;
        v.positive("chassis.wheel_radius_m", self.wheel_radius_m)?;
        v.positive("chassis.air_density_kgpm3", self.air_density_kgpm3)?;
        v.positive("chassis.gravity_mps2", self.gravity_mps2)?;
        Ok(())
    }

    /// The brake shares, checked once the layout's rule has said which one
    /// the file needs: a share of another layout is reported as misplaced,
    /// not as out of range.
    pub(super) fn validate_brake_shares(&self, v: &Validator) -> Result<(), VehicleError> {
        for (field, share) in [
            ("chassis.rear_brake_share", self.rear_brake_share),
            (
                "chassis.driven_axle_brake_share",
                self.driven_axle_brake_share,
            ),
        ] {
            if let Some(x) = share {
                v.range(field, x, 0.0, 1.0)?;
            }
        }
        Ok(())
    }
}
