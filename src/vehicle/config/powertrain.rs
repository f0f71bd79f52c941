//! The `[powertrain]` section and the layouts' own sections: the layout
//! ([`Kind`]), which sections and fields belong to which layout, and the P2's
//! `[clutch]`, the series `[genset]` and the power-split `[planetary]`.

use serde::{Deserialize, Serialize};

use super::engine::EngineConfig;
use super::machine::MachineConfig;
use super::validator::Validator;
use super::VehicleConfig;
use crate::error::VehicleError;

/// The powertrain layouts, as the vehicle file's `powertrain.kind` names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// Parallel through the road: engine on one axle, motor on the other.
    #[default]
    ThroughTheRoad,
    /// P2 parallel: the motor between a disconnect clutch and the gearbox.
    P2,
    /// Series: an engine–generator set and a traction motor.
    Series,
    /// Power-split (THS-II): a planetary gear set joins engine, generator and
    /// the ring gear with the motor.
    PowerSplit,
    /// FASTSim 3's own power-based HEV: engine and motor power summed through
    /// one transmission efficiency at any speed (`[fastsim]`).
    Fastsim,
}

impl Kind {
    /// Every kind, in the order `emsbench vehicle --kind` lists them.
    pub const ALL: [Kind; 5] = [
        Kind::ThroughTheRoad,
        Kind::P2,
        Kind::Series,
        Kind::PowerSplit,
        Kind::Fastsim,
    ];

    /// The name in vehicle files.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::ThroughTheRoad => "through-the-road",
            Kind::P2 => "p2",
            Kind::Series => "series",
            Kind::PowerSplit => "power-split",
            Kind::Fastsim => "fastsim",
        }
    }
}

impl std::fmt::Display for Kind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The `[powertrain]` section: which layout the other sections describe.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PowertrainConfig {
    /// The layout.
    pub kind: Kind,
}

impl PowertrainConfig {
    /// Which layout uses each kind-specific section and field: one of another
    /// layout is an error (never silently ignored), one this layout needs and
    /// lacks too.
    pub(super) fn validate_sections(
        &self,
        cfg: &VehicleConfig,
        v: &Validator,
    ) -> Result<(), VehicleError> {
        let kind = self.kind;
        let (c, k) = (&cfg.chassis, &cfg.control);
        use Kind::{Fastsim as Fs, PowerSplit as Ps, Series, ThroughTheRoad as Ttr, P2};
        let parts: [(&str, bool, &[Kind]); 15] = [
            ("fastsim", cfg.fastsim.is_some(), &[Fs]),
            ("gearbox", cfg.gearbox.is_some(), &[Ttr, P2]),
            ("isg", cfg.isg.is_some(), &[Ttr]),
            ("clutch", cfg.clutch.is_some(), &[P2]),
            ("generator", cfg.generator.is_some(), &[Series, Ps]),
            ("genset", cfg.genset.is_some(), &[Series]),
            ("planetary", cfg.planetary.is_some(), &[Ps]),
            (
                "chassis.rear_brake_share",
                c.rear_brake_share.is_some(),
                &[Ttr],
            ),
            (
                "chassis.driven_axle_brake_share",
                c.driven_axle_brake_share.is_some(),
                &[P2, Series, Ps],
            ),
            ("control.u1_step", k.u1_step.is_some(), &[Ttr]),
            ("control.isg_levels", k.isg_levels.is_some(), &[Ttr]),
            ("control.motor_levels", k.motor_levels.is_some(), &[P2]),
            (
                "control.genset_levels",
                k.genset_levels.is_some(),
                &[Series],
            ),
            (
                "control.engine_speed_levels",
                k.engine_speed_levels.is_some(),
                &[Ps],
            ),
            (
                "control.engine_torque_levels",
                k.engine_torque_levels.is_some(),
                &[Ps],
            ),
        ];
        for (name, present, kinds) in parts {
            let what = if name.contains('.') {
                "field"
            } else {
                "section"
            };
            let shown = if name.contains('.') {
                format!("`{name}`")
            } else {
                format!("[{name}]")
            };
            if present && !kinds.contains(&kind) {
                let owners: Vec<&str> = kinds.iter().map(|k| k.as_str()).collect();
                return Err(v.invalid(
                    name,
                    format!(
                        "the {what} {shown} belongs to a {} vehicle, and this file's powertrain.kind is {kind}: remove it, or set the kind",
                        owners.join(" or ")
                    ),
                ));
            }
            if !present && kinds.contains(&kind) {
                return Err(v.invalid(
                    name,
                    format!(
                        "a {kind} vehicle needs the {what} {shown} (`emsbench vehicle --kind {kind}` prints a template)"
                    ),
                ));
            }
        }
        if k.gear_choice.is_some() && kind != P2 {
            return Err(v.invalid(
                "control.gear_choice",
                format!("the field `control.gear_choice` belongs to a p2 vehicle, and this file's powertrain.kind is {kind}"),
            ));
        }
        Ok(())
    }
}

/// The P2's clutches: the engine disconnect clutch (K0) and the launch element
/// after the motor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClutchConfig {
    /// Drag torque of the open (wet) disconnect clutch on the input shaft \[Nm\].
    pub disconnect_drag_nm: f64,
    /// Gearbox input speed below which the launch element slips with the engine
    /// on \[rpm\]; engine and motor turn at least this fast (≥ engine idle).
    pub launch_speed_rpm: f64,
}

impl ClutchConfig {
    /// The drag and the launch speed, which the engine and the motor (through
    /// its ratio) must reach.
    pub(super) fn validate(
        &self,
        v: &Validator,
        e: &EngineConfig,
        motor: &MachineConfig,
    ) -> Result<(), VehicleError> {
        v.range(
            "clutch.disconnect_drag_nm",
            self.disconnect_drag_nm,
            0.0,
            100.0,
        )?;
        v.range(
            "clutch.launch_speed_rpm",
            self.launch_speed_rpm,
            e.idle_speed_rpm,
            e.max_speed_rpm,
        )?;
        if self.launch_speed_rpm * motor.gear_ratio > motor.max_speed_rpm {
            return Err(v.invalid(
                "clutch.launch_speed_rpm",
                "the motor cannot turn at the launch speed through its ratio".into(),
            ));
        }
        Ok(())
    }
}

/// The series genset's range and the search of its best-efficiency line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GensetConfig {
    /// Largest electrical power the genset delivers \[kW\].
    pub max_power_kw: f64,
    /// Engine-speed grid of the best-efficiency line's search \[rpm\].
    pub line_speed_step_rpm: f64,
}

impl GensetConfig {
    /// The power range, which the engine's full-load curve and the generator
    /// must give, and the line search's speed step.
    pub(super) fn validate(
        &self,
        v: &Validator,
        e: &EngineConfig,
        g: &MachineConfig,
    ) -> Result<(), VehicleError> {
        v.positive("genset.max_power_kw", self.max_power_kw)?;
        v.range(
            "genset.line_speed_step_rpm",
            self.line_speed_step_rpm,
            1.0,
            e.max_speed_rpm - e.idle_speed_rpm,
        )?;
        let peak_kw = e.peak_power_kw();
        if self.max_power_kw > peak_kw {
            return Err(v.invalid(
                "genset.max_power_kw",
                format!(
                    "{} kW is above the engine's peak power ({peak_kw:.1} kW on its full-load curve): the genset cannot deliver it",
                    self.max_power_kw
                ),
            ));
        }
        if self.max_power_kw > g.max_power_kw {
            return Err(v.invalid(
                "genset.max_power_kw",
                format!(
                    "{} kW is above the generator's max_power_kw ({})",
                    self.max_power_kw, g.max_power_kw
                ),
            ));
        }
        Ok(())
    }
}

/// The power-split device: engine on the planet carrier, the generator (MG1)
/// on the sun, the ring gear to the wheels with the motor (MG2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanetaryConfig {
    /// Ring over sun teeth (THS-II: 78/30 = 2.6).
    pub ring_sun_ratio: f64,
    /// Ring-gear speed over wheel speed (counter gear times final drive).
    pub final_drive_ratio: f64,
    /// Efficiency from the ring gear to the wheels.
    pub final_drive_efficiency: f64,
}

impl PlanetaryConfig {
    /// The gear ratios and efficiency; with the generator on the sun, its
    /// speed at rest with the engine at idle.
    pub(super) fn validate(
        &self,
        v: &Validator,
        e: &EngineConfig,
        generator: Option<&MachineConfig>,
    ) -> Result<(), VehicleError> {
        v.range("planetary.ring_sun_ratio", self.ring_sun_ratio, 1.0, 10.0)?;
        v.positive("planetary.final_drive_ratio", self.final_drive_ratio)?;
        v.efficiency(
            "planetary.final_drive_efficiency",
            self.final_drive_efficiency,
        )?;
        // At rest the sun turns (1 + k) times as fast as the engine.
        if let Some(g) = generator {
            let sun_rpm = (1.0 + self.ring_sun_ratio) * e.idle_speed_rpm * g.gear_ratio;
            if g.max_speed_rpm < sun_rpm {
                return Err(v.invalid(
                    "generator.max_speed_rpm",
                    format!("{} rpm: at rest with the engine at idle the generator on the sun turns at (1 + ring_sun_ratio) × idle = {sun_rpm:.0} rpm", g.max_speed_rpm),
                ));
            }
        }
        Ok(())
    }
}
