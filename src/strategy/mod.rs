//! Causal strategies on the [`crate::sim::Strategy`] trait, and the registry that
//! builds one by name.

mod rule_cdcs;

pub use rule_cdcs::{RuleCdcs, RuleCdcsSettings};

use serde::{Deserialize, Serialize};

use crate::sim::Strategy;

/// Settings of every strategy, as read from a `--settings` TOML file (each section
/// optional; unknown fields rejected).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StrategySettings {
    /// Rule-based CDCS.
    pub rule_cdcs: RuleCdcsSettings,
}

impl StrategySettings {
    /// Parses a settings file's text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, String> {
        let s: StrategySettings = toml::from_str(text).map_err(|e| format!("{file}: {e}"))?;
        s.rule_cdcs.validate().map_err(|e| format!("{file}: {e}"))?;
        Ok(s)
    }
}

/// Names accepted by [`build`].
pub const NAMES: [&str; 1] = ["rule-cdcs"];

/// Builds a strategy by name.
pub fn build(name: &str, settings: &StrategySettings) -> Result<Box<dyn Strategy>, String> {
    match name {
        "rule-cdcs" => Ok(Box::new(RuleCdcs::new(settings.rule_cdcs.clone()))),
        _ => Err(format!(
            "unknown strategy `{name}`; available: {}",
            NAMES.join(", ")
        )),
    }
}
