//! Causal strategies on the [`crate::sim::Strategy`] trait, and the registry that
//! builds one by name.

mod ecms;
mod external;
mod rgwdb;
mod rule_cdcs;

pub use ecms::{
    blended_reference, min_equivalent_fuel, tangent_feedback, Ecms, EcmsMode, EcmsSettings,
    Restriction,
};
pub use external::{
    parse_answer, start_message, step_message, External, ExternalSettings, PROTOCOL_VERSION,
};
pub use rgwdb::FastsimRgwdb;
pub use rule_cdcs::{RuleCdcs, RuleCdcsSettings};

use serde::{Deserialize, Serialize};

use crate::error::StrategyError;
use crate::sim::Strategy;

/// The documented settings file of the defaults (`emsbench settings`): every field
/// with its unit and meaning.
pub const SETTINGS_TOML: &str = include_str!("settings.toml");

/// Settings of every strategy, as read from a `--settings` TOML file (each section
/// optional; unknown fields rejected).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StrategySettings {
    /// Rule-based CDCS.
    pub rule_cdcs: RuleCdcsSettings,
    /// ECMS variants (blended, CDCS, constant, adaptive).
    pub ecms: EcmsSettings,
}

impl StrategySettings {
    /// Parses a settings file's text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, StrategyError> {
        let s: StrategySettings = toml::from_str(text).map_err(|e| StrategyError::Parse {
            file: file.to_string(),
            // The parser's diagnostic spans lines (a caret under the key): one
            // line, with the position it names.
            message: e
                .to_string()
                .split_whitespace()
                .collect::<Vec<_>>()
                .join(" "),
        })?;
        s.validate().map_err(|e| match e {
            StrategyError::Invalid { field, value, .. } => StrategyError::Invalid {
                file: format!("{file}: "),
                field,
                value,
            },
            other => other,
        })?;
        Ok(s)
    }

    /// Checks every section's ranges (settings made in code get the file's checks).
    pub fn validate(&self) -> Result<(), StrategyError> {
        self.rule_cdcs.validate()?;
        self.ecms.validate()
    }
}

/// Names accepted by [`build`] (causal strategies; `pmp` and `dp` need the whole
/// cycle and are run by their solvers).
pub const NAMES: [&str; 7] = [
    "rule-cdcs",
    "ecms-blended",
    "ecms-cdcs",
    "ecms-const",
    "aecms",
    "ecms-battery",
    rgwdb::NAME,
];

/// Builds a strategy by name; `s_const` is the factor of `ecms-const`.
pub fn build(
    name: &str,
    settings: &StrategySettings,
    s_const: Option<f64>,
) -> Result<Box<dyn Strategy>, StrategyError> {
    settings.validate()?;
    let ecms = |mode| Ok(Box::new(Ecms::new(mode, settings.ecms.clone())) as Box<dyn Strategy>);
    match name {
        "rule-cdcs" => Ok(Box::new(RuleCdcs::new(settings.rule_cdcs.clone()))),
        "ecms-blended" => ecms(EcmsMode::Blended),
        "ecms-cdcs" => ecms(EcmsMode::Cdcs),
        "aecms" => ecms(EcmsMode::Adaptive),
        "ecms-battery" => ecms(EcmsMode::BatteryAware),
        rgwdb::NAME => Ok(Box::new(FastsimRgwdb::new())),
        "ecms-const" => match s_const {
            Some(s) if s.is_finite() && s >= 0.0 => ecms(EcmsMode::Const(s)),
            Some(s) => Err(StrategyError::BadFactor(s)),
            None => Err(StrategyError::MissingFactor),
        },
        _ => Err(StrategyError::Unknown {
            name: name.to_string(),
            available: format!("{}, pmp", NAMES.join(", ")),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_settings_file_is_the_defaults_and_names_every_field() {
        let parsed = StrategySettings::from_toml(SETTINGS_TOML, "settings.toml").unwrap();
        assert_eq!(parsed, StrategySettings::default());
        let defaults: toml::Table =
            toml::from_str(&toml::to_string(&StrategySettings::default()).unwrap()).unwrap();
        for (section, fields) in &defaults {
            for key in fields.as_table().unwrap().keys() {
                assert!(
                    SETTINGS_TOML.contains(&format!("\n{key} = ")),
                    "[{section}] {key} is not in settings.toml"
                );
            }
        }
        for key in ["s_sustain", "s_blended", "s_depleting", "aecms_s_init"] {
            assert!(SETTINGS_TOML.contains(&format!("# {key} = ")), "{key}");
        }
    }
}
