//! The vehicle file: one serde structure per section, each in its own file
//! with its checks; here the whole file, its parsing (an error names the file,
//! line and field) and the order of the sections' checks.
//!
//! Every field is required and unknown fields are rejected, so a typo never falls
//! back to a default silently. The built-in vehicle is `src/vehicle/default.toml`,
//! which documents the source of every number.

mod battery;
mod chassis;
mod control;
mod engine;
mod factors;
mod fastsim;
mod gearbox;
mod machine;
mod maps;
mod powertrain;
#[cfg(test)]
mod tests;
mod thermal;
mod validator;

pub use battery::BatteryConfig;
pub use chassis::ChassisConfig;
pub use control::{ControlConfig, GearChoice};
pub use engine::EngineConfig;
pub use factors::{fingerprint, FactorsConfig, Fingerprint};
pub use fastsim::{FastsimConfig, RgwdbConfig};
pub use gearbox::GearboxConfig;
pub use machine::MachineConfig;
pub use maps::{EfficiencyCurveConfig, MapConfig};
pub use powertrain::{ClutchConfig, GensetConfig, Kind, PlanetaryConfig, PowertrainConfig};
pub use thermal::{EngineThermalConfig, ThermalEfficiencyConfig};

use serde::{Deserialize, Serialize};

use crate::error::VehicleError;
use validator::Validator;

/// The built-in vehicle file, with its comments.
pub const DEFAULT_VEHICLE_TOML: &str = include_str!("../default.toml");

/// A whole vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleConfig {
    /// Free-text name.
    pub name: String,
    /// The layout (a file without this section is a through-the-road car, the
    /// only layout of the files before it).
    #[serde(default)]
    pub powertrain: PowertrainConfig,
    /// Body and road load.
    pub chassis: ChassisConfig,
    /// Combustion engine.
    pub engine: EngineConfig,
    /// Automatic gearbox and final drive (through-the-road: of the front axle).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gearbox: Option<GearboxConfig>,
    /// The traction motor (through-the-road: on the rear axle).
    pub motor: MachineConfig,
    /// Belt-driven starter-generator on the crankshaft (through-the-road).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub isg: Option<MachineConfig>,
    /// Engine disconnect clutch and launch element (P2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clutch: Option<ClutchConfig>,
    /// Generator on the engine (series).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generator: Option<MachineConfig>,
    /// The engine–generator set's power range and line search (series).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub genset: Option<GensetConfig>,
    /// The power-split planetary gear and the final drive (power-split).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planetary: Option<PlanetaryConfig>,
    /// FASTSim's power-based powertrain and controller (fastsim).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fastsim: Option<FastsimConfig>,
    /// Traction battery and auxiliary load.
    pub battery: BatteryConfig,
    /// The vehicle's equivalence factors (from its own sweep); without this
    /// section the commands derive them by a sweep on NEDC and say so.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub factors: Option<FactorsConfig>,
    /// Shared control discretisation.
    pub control: ControlConfig,
}

impl VehicleConfig {
    /// The built-in vehicle.
    pub fn builtin() -> Self {
        Self::from_toml(DEFAULT_VEHICLE_TOML, "built-in vehicle")
            .expect("the built-in vehicle file is valid (tested)")
    }

    /// Parses and validates a vehicle file's text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, VehicleError> {
        let cfg: VehicleConfig = toml::from_str(text).map_err(|e| {
            // One line: `file:line:column: message` (the parser's own text spans
            // several lines with a source excerpt).
            let location = e.span().map(|span| {
                let before = &text[..span.start.min(text.len())];
                let line = before.matches('\n').count() + 1;
                let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
                format!(":{line}:{column}")
            });
            let message = e.message().trim().replace('\n', " ");
            // Name the dotted field (`chassis.drag_coeficient`), or the section
            // whose header the error points at (a field missing from it).
            let field = e.span().and_then(|span| {
                field_at(text, span.start).or_else(|| section_at(text, span.start))
            });
            VehicleError::Parse {
                file: format!("{file}{}", location.unwrap_or_default()),
                message: match field {
                    Some(f) if !message.contains(&format!("`{f}`")) => {
                        format!("`{f}`: {message}")
                    }
                    _ => message,
                },
            }
        })?;
        // A value error names the line of its field (or section) too.
        cfg.validate(file).map_err(|e| match e {
            VehicleError::Invalid {
                file,
                field,
                reason,
            } => VehicleError::Invalid {
                file: match line_of(text, &field) {
                    Some(line) => format!("{file}:{line}"),
                    None => file,
                },
                field,
                reason,
            },
            other => other,
        })?;
        Ok(cfg)
    }

    /// Reads, parses and validates a vehicle file.
    pub fn load(path: &std::path::Path) -> Result<Self, VehicleError> {
        Self::from_toml(&read_text(path)?, &path.display().to_string())
    }

    /// Checks every value; the error names the field and says what is expected.
    /// The order matters: the first failing check is the one reported, so a
    /// section of another layout is named as such before any of its values.
    pub fn validate(&self, file: &str) -> Result<(), VehicleError> {
        let v = Validator { file };
        let e = &self.engine;
        self.chassis.validate(&v)?;
        e.validate(&v)?;
        self.powertrain.validate_sections(self, &v)?;
        self.chassis.validate_brake_shares(&v)?;
        if let Some(g) = &self.gearbox {
            g.validate(&v, e)?;
        }
        self.motor.validate(&v, "motor")?;
        if let Some(isg) = &self.isg {
            isg.validate(&v, "isg")?;
            isg.validate_turns_at_idle(
                &v,
                "isg",
                e,
                "the ISG cannot turn at engine idle through the belt ratio",
            )?;
        }
        if let Some(cl) = &self.clutch {
            cl.validate(&v, e, &self.motor)?;
        }
        if let Some(g) = &self.generator {
            g.validate(&v, "generator")?;
            g.validate_turns_at_idle(
                &v,
                "generator",
                e,
                "the generator cannot turn at engine idle through its ratio",
            )?;
        }
        if let Some(pl) = &self.planetary {
            pl.validate(&v, e, self.generator.as_ref())?;
        }
        if let (Some(gs), Some(g)) = (&self.genset, &self.generator) {
            gs.validate(&v, e, g)?;
        }
        self.battery
            .validate(&v, self.powertrain.kind == Kind::Fastsim)?;
        if let Some(fs) = &self.fastsim {
            let Some(curve) = &e.efficiency_curve else {
                return Err(v.invalid(
                    "engine.efficiency_curve",
                    "a fastsim vehicle's engine is its efficiency against output power: give [engine.efficiency_curve]".into(),
                ));
            };
            if self.motor.efficiency_curve.is_none() {
                return Err(v.invalid(
                    "motor.efficiency_curve",
                    "a fastsim vehicle's motor is its efficiency against output power: give [motor.efficiency_curve]".into(),
                ));
            }
            fs.validate(&v, curve.output_power_kw[curve.output_power_kw.len() - 1])?;
        }
        if let Some(f) = &self.factors {
            f.validate(&v)?;
        }
        self.control
            .validate(&v, self.powertrain.kind, self.gearbox.as_ref())
    }

    /// The file as TOML (without comments).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a vehicle config always serialises")
    }
}

/// The 1-based line of a dotted field (`section.key`, or `section` for its header,
/// or `section.key.sub`, reported at `key`) in a vehicle file's text.
fn line_of(text: &str, field: &str) -> Option<usize> {
    let mut parts = field.split('.');
    let section = parts.next()?;
    let key = parts.next().map(|k| k.split('[').next().unwrap_or(k));
    let mut in_section = false;
    let mut header = None;
    for (n, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.starts_with('[') {
            let name = t.trim_matches(|c| c == '[' || c == ']').trim();
            in_section = name == section || name.starts_with(&format!("{section}."));
            if name == section && header.is_none() {
                header = Some(n + 1);
            }
            if let Some(k) = key {
                if name == format!("{section}.{k}") {
                    return Some(n + 1);
                }
            }
            continue;
        }
        if let (true, Some(k)) = (in_section, key) {
            if t.split_once('=').is_some_and(|(lhs, _)| lhs.trim() == k) {
                return Some(n + 1);
            }
        }
    }
    header
}

/// A vehicle file's text, read with the input-size limit.
pub(crate) fn read_text(path: &std::path::Path) -> Result<String, VehicleError> {
    crate::io::read_text(path, crate::limits::MAX_TEXT_INPUT_BYTES).map_err(|source| {
        VehicleError::Io {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// The section (`[name]`) whose header line holds byte `offset`, as `name`.
fn section_at(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = text[line_start..].lines().next()?.trim();
    (line.starts_with('[') && line.ends_with(']')).then(|| {
        line.trim_matches(|c| c == '[' || c == ']')
            .trim()
            .to_string()
    })
}

/// The dotted field name (`section.key`) of the `key = value` line holding byte
/// `offset`, if that line is one.
fn field_at(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = text[line_start..].lines().next()?;
    let key = line.split_once('=')?.0.trim();
    if key.is_empty() || key.starts_with('[') {
        return None;
    }
    let section = text[..line_start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    Some(match section {
        Some(s) => format!("{s}.{key}"),
        None => key.to_string(),
    })
}
