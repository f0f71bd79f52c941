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
    /// The parameters the factors were derived for: the [`Fingerprint`] of the
    /// vehicle file without its name and `[factors]`. A file whose parameters
    /// have changed since (an edited copy of a library car) is warned about,
    /// since its factors then price another car's charge.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub derived_for: Option<Fingerprint>,
}

/// A short SHA-256 of a vehicle's parameters (the first 16 hex digits),
/// written as a string in the vehicle file (`derived_for = "…"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fingerprint(pub [u8; 8]);

impl std::fmt::Display for Fingerprint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for b in self.0 {
            write!(f, "{b:02x}")?;
        }
        Ok(())
    }
}

impl std::str::FromStr for Fingerprint {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}` is not 16 hexadecimal digits");
        if s.len() != 16 || !s.is_ascii() {
            return Err(bad());
        }
        let mut out = [0u8; 8];
        for (i, b) in out.iter_mut().enumerate() {
            *b = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
        }
        Ok(Fingerprint(out))
    }
}

impl Serialize for Fingerprint {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_string())
    }
}

impl<'de> Deserialize<'de> for Fingerprint {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// The fingerprint of a vehicle's parameters: SHA-256 of its file as the
/// parser reads it (every section and field, comments and layout ignored),
/// without its `name` and its `[factors]`.
pub fn fingerprint(config: &super::VehicleConfig) -> Fingerprint {
    use sha2::{Digest, Sha256};
    let mut c = config.clone();
    c.name = String::new();
    c.factors = None;
    let digest = Sha256::digest(c.to_toml().as_bytes());
    let mut out = [0u8; 8];
    out.copy_from_slice(&digest[..8]);
    Fingerprint(out)
}

impl FactorsConfig {
    /// Zero factors, for runs that are never scored (a sweep's, a range run's):
    /// their corrected fuel is not read.
    pub const UNPRICED: FactorsConfig = FactorsConfig {
        s_dis: 0.0,
        s_chg: 0.0,
        s_sustain: 0.0,
        derived_for: None,
    };

    /// Each factor within its accepted range.
    pub(super) fn validate(&self, v: &Validator) -> Result<(), VehicleError> {
        v.range("factors.s_dis", self.s_dis, 0.01, 50.0)?;
        v.range("factors.s_chg", self.s_chg, 0.01, 50.0)?;
        v.range("factors.s_sustain", self.s_sustain, 0.01, 50.0)?;
        Ok(())
    }
}
