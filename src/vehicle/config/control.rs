//! The `[control]` section: the control grid every strategy and solver shares.

use serde::{Deserialize, Serialize};

use super::gearbox::GearboxConfig;
use super::powertrain::Kind;
use super::validator::Validator;
use crate::error::VehicleError;

/// The control discretisation every strategy and solver shares. Which fields a
/// file needs depends on its layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Through-the-road: step of the rear motor's share `u1` of the wheel torque.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub u1_step: Option<f64>,
    /// Through-the-road: ISG levels from −1 to +1 of its limit (odd).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub isg_levels: Option<usize>,
    /// Regeneration levels when braking, from the motor's limit to friction only.
    pub regen_levels: usize,
    /// P2: motor torque levels with the engine on, −1 to +1 of its limit (odd).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motor_levels: Option<usize>,
    /// P2: `free` (the optimiser chooses the gear) or `schedule` (the shift
    /// schedule's gear); default free.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gear_choice: Option<GearChoice>,
    /// Series: genset power levels from idle (0 W) to `genset.max_power_kw`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub genset_levels: Option<usize>,
    /// Power-split: engine speed levels from idle to max speed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub engine_speed_levels: Option<usize>,
    /// Power-split: engine torque levels from 0 to full load at each speed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub engine_torque_levels: Option<usize>,
}

/// Which gears the optimiser may choose (`control.gear_choice`, P2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GearChoice {
    /// Every gear the speed limits allow: the DP, the PMP and ECMS minimise
    /// over gears too.
    #[default]
    Free,
    /// The shift schedule's gear only (as a conventional automatic shifts).
    Schedule,
}

impl ControlConfig {
    /// The levels of the layout `kind` (which fields it has is checked with
    /// the layout's sections), each within the candidate-index limit of a
    /// step; `gearbox` counts a P2's gears.
    pub(super) fn validate(
        &self,
        v: &Validator,
        kind: Kind,
        gearbox: Option<&GearboxConfig>,
    ) -> Result<(), VehicleError> {
        if self.regen_levels < 2 {
            return Err(v.invalid(
                "control.regen_levels",
                "needs at least 2 (full regeneration and friction only)".into(),
            ));
        }
        match kind {
            Kind::PowerSplit => {
                let (Some(ns), Some(nt)) = (self.engine_speed_levels, self.engine_torque_levels)
                else {
                    unreachable!("checked with the kind's parts above")
                };
                if ns < 2 {
                    return Err(v.invalid(
                        "control.engine_speed_levels",
                        format!("{ns}: needs at least 2 (idle and max speed)"),
                    ));
                }
                if nt < 2 {
                    return Err(v.invalid(
                        "control.engine_torque_levels",
                        format!("{nt}: needs at least 2 (no load and full load)"),
                    ));
                }
                let worst = ns
                    .saturating_mul(nt)
                    .saturating_add(1)
                    .max(self.regen_levels.saturating_mul(ns.saturating_add(1)));
                if worst >= usize::from(u16::MAX) {
                    return Err(v.invalid(
                        "control.engine_speed_levels",
                        format!("{ns} speed levels × {nt} torque levels (or × {} regeneration levels) = {worst} candidates per step exceed the limit of {}; use fewer levels", self.regen_levels, u16::MAX - 1),
                    ));
                }
            }
            Kind::ThroughTheRoad => {
                let (Some(u1_step), Some(isg_levels)) = (self.u1_step, self.isg_levels) else {
                    unreachable!("checked with the kind's parts above")
                };
                v.range("control.u1_step", u1_step, 1e-3, 1.0)?;
                let steps = 1.0 / u1_step;
                if (steps - steps.round()).abs() > 1e-9 {
                    return Err(v.invalid("control.u1_step", format!("1/u1_step must be a whole number so that u1 = 0 and 1 are on the grid (1/{u1_step} = {steps})")));
                }
                if isg_levels == 0 || isg_levels.is_multiple_of(2) {
                    return Err(v.invalid(
                        "control.isg_levels",
                        format!("{isg_levels} must be odd so that 0 (ISG off) is a level"),
                    ));
                }
                // The rear axle's levels (traction: the u1 grid; braking: the
                // regeneration levels) times the ISG's levels with the engine on,
                // plus one per rear level with it off. Candidate indices are u16
                // with u16::MAX reserved.
                let rear = (steps.round() as usize + 1).max(self.regen_levels);
                let worst = rear.saturating_mul(isg_levels.saturating_add(1));
                if worst >= usize::from(u16::MAX) {
                    return Err(v.invalid(
                        "control.u1_step",
                        format!(
                            "{rear} rear-axle levels × ({isg_levels} ISG levels + 1) = {worst} candidates per step exceed the limit of {}; use a coarser u1_step or fewer isg_levels / regen_levels",
                            u16::MAX - 1
                        ),
                    ));
                }
            }
            Kind::P2 => {
                let Some(n) = self.motor_levels else {
                    unreachable!("checked with the kind's parts above")
                };
                if n < 3 || n.is_multiple_of(2) {
                    return Err(v.invalid(
                        "control.motor_levels",
                        format!("{n} must be odd and at least 3 so that 0 (engine alone) and both directions are levels"),
                    ));
                }
                let gears = gearbox.map_or(0, |g| g.ratios.len());
                let worst = 2usize
                    .saturating_mul(gears)
                    .saturating_mul(self.regen_levels)
                    .saturating_mul(n);
                if worst >= usize::from(u16::MAX) {
                    return Err(v.invalid(
                        "control.motor_levels",
                        format!("{gears} gears × {} regeneration levels × {n} motor levels × 2 = {worst} candidates per step exceed the limit of {}; use fewer levels", self.regen_levels, u16::MAX - 1),
                    ));
                }
            }
            // The engine's power levels are `[fastsim]`'s (bounded there to
            // 2000 + 2), the regeneration levels with the engine off only.
            Kind::Fastsim => {}
            Kind::Series => {
                let Some(n) = self.genset_levels else {
                    unreachable!("checked with the kind's parts above")
                };
                if n < 2 {
                    return Err(v.invalid(
                        "control.genset_levels",
                        format!("{n}: needs at least 2 (idle and full power)"),
                    ));
                }
                let worst = self.regen_levels.saturating_mul(n.saturating_add(1));
                if worst >= usize::from(u16::MAX) {
                    return Err(v.invalid(
                        "control.genset_levels",
                        format!("{} regeneration levels × ({n} genset levels + 1) = {worst} candidates per step exceed the limit of {}", self.regen_levels, u16::MAX - 1),
                    ));
                }
            }
        }
        Ok(())
    }
}
