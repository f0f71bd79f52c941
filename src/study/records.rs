//! A study directory's files: `study.json` (the index), `cases/<hash>.json`
//! (a finished group and its case rows), read back with their format and
//! hashes checked.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::hash::is_hash;
use super::{err, StudyError, FORMAT};

/// One result row: a case (group × strategy).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyRow {
    /// The case's hash.
    pub case: String,
    /// Base vehicle.
    pub vehicle: String,
    /// Parameter values (path, TOML text).
    pub params: Vec<(String, String)>,
    /// From a `[[case]]` table, not the axes' product.
    pub explicit: bool,
    /// Cycle.
    pub cycle: String,
    /// Strategy.
    pub strategy: String,
    /// How the case ended (`run::CaseStatus` as text).
    pub status: String,
    /// The message of a failed or non-optimal case.
    pub message: Option<String>,
    /// Distance \[km\].
    pub distance_km: Option<f64>,
    /// Fuel \[g\].
    pub fuel_g: Option<f64>,
    /// Fuel [L/100 km].
    pub fuel_l_per_100km: Option<f64>,
    /// Corrected fuel \[g\].
    pub fuel_corrected_g: Option<f64>,
    /// Final SoC.
    pub soc_final: Option<f64>,
    /// Gap to the DP [%].
    pub gap_pct: Option<f64>,
    /// Gap to the DP \[g\].
    pub gap_g: Option<f64>,
    /// The DP's proven lower bound on the variant's optimum \[g\].
    #[serde(default)]
    pub dp_lower_g: Option<f64>,
    /// The most the gap to the optimum can be [%] (against the lower bound).
    #[serde(default)]
    pub gap_max_pct: Option<f64>,
    /// Corrected fuel below the proven lower bound: a defect.
    #[serde(default)]
    pub below_bound: bool,
    /// Battery losses \[kJ\].
    pub battery_loss_kj: Option<f64>,
    /// Ah throughput.
    pub ah_throughput: Option<f64>,
    /// Engine starts.
    pub engine_starts: Option<usize>,
    /// Mean equivalence factor.
    pub s_mean: Option<f64>,
    /// PMP's s0.
    pub s0: Option<f64>,
}

/// A finished group's file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GroupFile {
    /// [`FORMAT`].
    pub format: String,
    /// The study's hash.
    pub study: String,
    /// The group's hash.
    pub group: String,
    /// The shard that ran it (`I/N`), or `all`.
    pub shard: String,
    /// Wall time of the group \[s\] (kept out of the summary).
    pub wall_s: f64,
    /// Its cases.
    pub rows: Vec<StudyRow>,
}

/// `study.json` in a study's output directory.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StudyIndex {
    /// [`FORMAT`].
    pub format: String,
    /// The study's name.
    pub name: String,
    /// Its hash.
    pub hash: String,
    /// Axis paths.
    pub axes: Vec<String>,
    /// Every path a variant sets (the summary's parameter columns).
    pub params: Vec<String>,
    /// The DP's grid spacing.
    pub soc_step: f64,
    /// Every group's hash, in order.
    pub groups: Vec<String>,
}

/// The file of group `hash` in a study directory.
pub(super) fn group_path(dir: &Path, hash: &str) -> PathBuf {
    dir.join("cases").join(format!("{hash}.json"))
}

/// Reads and checks a study index.
pub(super) fn read_index(path: &Path) -> Result<StudyIndex, StudyError> {
    let text = crate::io::read_text(path, crate::limits::MAX_PROBLEM_BYTES)
        .map_err(|e| err(format!("{}: {e}", path.display())))?;
    let i: StudyIndex = serde_json::from_str(&text)
        .map_err(|e| err(format!("{}: not a study index ({e})", path.display())))?;
    if i.format != FORMAT {
        return Err(err(format!(
            "{}: format `{}`, expected `{FORMAT}`",
            path.display(),
            i.format
        )));
    }
    if !is_hash(&i.hash) || !i.groups.iter().all(|g| is_hash(g)) {
        return Err(err(format!(
            "{}: a hash is not 64 hexadecimal digits (the file was edited or is not emsbench's)",
            path.display()
        )));
    }
    Ok(i)
}

/// Reads and checks a group file.
pub(super) fn read_group(path: &Path) -> Result<GroupFile, StudyError> {
    let text = crate::io::read_text(path, crate::limits::MAX_PROBLEM_BYTES)
        .map_err(|e| err(format!("{}: {e}", path.display())))?;
    let g: GroupFile = serde_json::from_str(&text)
        .map_err(|e| err(format!("{}: not a study case file ({e})", path.display())))?;
    if g.format != FORMAT {
        return Err(err(format!(
            "{}: format `{}`, expected `{FORMAT}`",
            path.display(),
            g.format
        )));
    }
    if !is_hash(&g.study) || !is_hash(&g.group) {
        return Err(err(format!(
            "{}: a hash is not 64 hexadecimal digits (the file was edited or is not emsbench's)",
            path.display()
        )));
    }
    Ok(g)
}
