//! A study's identities: a case's hash is a SHA-256 of its resolved inputs
//! (the vehicle file after the edits, its factors, the settings, the cycle's
//! samples, the SoC step, the strategies, the format and the version), stable
//! across machines, Rust versions and runs.

use sha2::{Digest, Sha256};

use crate::cycle::DriveCycle;
use crate::vehicle::Factors;

use super::FORMAT;

/// The SHA-256 in hex of `parts`, each preceded by its length.
fn sha256(parts: &[&[u8]]) -> String {
    let mut h = Sha256::new();
    for p in parts {
        h.update((p.len() as u64).to_le_bytes());
        h.update(p);
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// The digest of a cycle's name, samples and estimated distance.
pub(super) fn cycle_digest(c: &DriveCycle) -> String {
    let mut bytes = Vec::with_capacity(24 * c.time_s().len());
    for ((t, v), g) in c.time_s().iter().zip(c.speed_mps()).zip(c.grade()) {
        bytes.extend(t.to_bits().to_le_bytes());
        bytes.extend(v.to_bits().to_le_bytes());
        bytes.extend(g.to_bits().to_le_bytes());
    }
    bytes.extend(c.estimated_distance_m().to_bits().to_le_bytes());
    sha256(&[c.name().as_bytes(), &bytes])
}

fn factors_text(f: Option<Factors>) -> String {
    f.map_or("none".into(), |f| {
        format!("{:?} {:?} {:?}", f.s_dis, f.s_chg, f.s_sustain)
    })
}

/// The hash of a group (a vehicle variant on a cycle): its resolved vehicle
/// file, the factors it runs with, the resolved settings, the cycle's digest
/// ([`cycle_digest`]), the DP's grid spacing and tolerance, and the
/// strategies.
pub(super) fn group_hash(
    vehicle_toml: &str,
    factors: Option<Factors>,
    settings_toml: &str,
    cycle_digest: &str,
    soc_step: f64,
    tolerance: Option<crate::solver::Tolerance>,
    strategies: &[String],
) -> String {
    let tolerance = tolerance.map_or("none".to_string(), |t| {
        format!("{:016x} {:016x}", t.pct.to_bits(), t.g.to_bits())
    });
    let version = env!("CARGO_PKG_VERSION");
    sha256(&[
        FORMAT.as_bytes(),
        version.as_bytes(),
        vehicle_toml.as_bytes(),
        factors_text(factors).as_bytes(),
        settings_toml.as_bytes(),
        cycle_digest.as_bytes(),
        &soc_step.to_bits().to_le_bytes(),
        tolerance.as_bytes(),
        strategies.join(",").as_bytes(),
    ])
}

/// The hash of a case: its group's hash and the strategy.
pub(super) fn case_hash(group: &str, strategy: &str) -> String {
    sha256(&[group.as_bytes(), strategy.as_bytes()])
}

/// The hash of a study: its name and every case's hash, in order.
pub(super) fn study_hash(name: &str, case_hashes: &[String]) -> String {
    let mut parts: Vec<&[u8]> = vec![FORMAT.as_bytes(), name.as_bytes()];
    parts.extend(case_hashes.iter().map(|h| h.as_bytes()));
    sha256(&parts)
}

/// A SHA-256 in hex, as every hash of a study is.
pub(super) fn is_hash(h: &str) -> bool {
    h.len() == 64 && h.bytes().all(|b| b.is_ascii_hexdigit())
}
