//! Causal strategies on the [`crate::sim::Strategy`] trait, and the registry that
//! builds one by name.

mod ecms;
mod rule_cdcs;

pub use ecms::{
    blended_reference, min_equivalent_fuel, tangent_feedback, Ecms, EcmsMode, EcmsSettings,
    Restriction,
};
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
    /// ECMS variants (blended, CDCS, constant, adaptive).
    pub ecms: EcmsSettings,
}

impl StrategySettings {
    /// Parses a settings file's text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, String> {
        let s: StrategySettings = toml::from_str(text).map_err(|e| format!("{file}: {e}"))?;
        s.rule_cdcs.validate().map_err(|e| format!("{file}: {e}"))?;
        s.ecms.validate().map_err(|e| format!("{file}: {e}"))?;
        Ok(s)
    }
}

/// Names accepted by [`build`] (causal strategies; `pmp` and `dp` need the whole
/// cycle and are run by their solvers).
pub const NAMES: [&str; 5] = [
    "rule-cdcs",
    "ecms-blended",
    "ecms-cdcs",
    "ecms-const",
    "aecms",
];

/// Builds a strategy by name; `s_const` is the factor of `ecms-const`.
pub fn build(
    name: &str,
    settings: &StrategySettings,
    s_const: Option<f64>,
) -> Result<Box<dyn Strategy>, String> {
    let ecms = |mode| Ok(Box::new(Ecms::new(mode, settings.ecms.clone())) as Box<dyn Strategy>);
    match name {
        "rule-cdcs" => Ok(Box::new(RuleCdcs::new(settings.rule_cdcs.clone()))),
        "ecms-blended" => ecms(EcmsMode::Blended),
        "ecms-cdcs" => ecms(EcmsMode::Cdcs),
        "aecms" => ecms(EcmsMode::Adaptive),
        "ecms-const" => match s_const {
            Some(s) if s.is_finite() && s >= 0.0 => ecms(EcmsMode::Const(s)),
            Some(s) => Err(format!("ecms-const: --s must be a non-negative number, got {s}")),
            None => Err("ecms-const needs its equivalence factor: add --s VALUE (for example the `s0` of `emsbench pmp`)".to_string()),
        },
        _ => Err(format!(
            "unknown strategy `{name}`; available: {}, pmp",
            NAMES.join(", ")
        )),
    }
}
