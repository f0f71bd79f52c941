//! The `[factors]` section: the vehicle's equivalence factors.

use serde::{Deserialize, Serialize};

use super::validator::Validator;
use crate::error::VehicleError;

/// The `[factors]` section: the vehicle's equivalence factors, from its sweep on
/// NEDC (`emsbench sweep --cycle nedc --vehicle FILE`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FactorsConfig {
    /// What putting charge back costs in fuel per joule of chemical energy: the
    /// price of the final-SoC correction of every strategy.
    pub s_dis: f64,
    /// What charge saves in fuel while discharging: `s0` of the blended, CDCS
    /// (depleting) and adaptive ECMS.
    pub s_chg: f64,
    /// `(s_dis + s_chg)/2`: `s0` of charge-sustaining ECMS.
    pub s_sustain: f64,
}

impl FactorsConfig {
    /// Zero factors, for runs that are never scored (a sweep's, a range run's):
    /// their corrected fuel is not read.
    pub const UNPRICED: FactorsConfig = FactorsConfig {
        s_dis: 0.0,
        s_chg: 0.0,
        s_sustain: 0.0,
    };

    /// Each factor within its accepted range.
    pub(super) fn validate(&self, v: &Validator) -> Result<(), VehicleError> {
        v.range("factors.s_dis", self.s_dis, 0.01, 50.0)?;
        v.range("factors.s_chg", self.s_chg, 0.01, 50.0)?;
        v.range("factors.s_sustain", self.s_sustain, 0.01, 50.0)?;
        Ok(())
    }
}
