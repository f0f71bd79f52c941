//! Design studies: a vehicle × parameter × cycle × strategy grid from a study
//! file, run on all cores, sharded deterministically (Slurm job arrays), and
//! merged exactly.
//!
//! The unit of work is a *group*: one vehicle variant (a base vehicle with one
//! combination of parameter values) on one cycle, solved once by the DP and run
//! by every strategy on the same candidate tables (`run::run`), so that each
//! strategy's gap is to its own DP. A group's result is one JSON file
//! `cases/<group-hash>.json`, written atomically when the group finishes: a
//! killed run loses only the groups that were running. Its rows are the cases
//! (group × strategy), each with its own hash.
//!
//! A shard `I/N` runs the groups the longest-processing-time rule gives it:
//! groups sorted by their estimated cost (steps × SoC grid points for the DP,
//! plus the shooting's and the strategies' runs), each to the shard with the
//! least cost so far — the same assignment on every machine.
//!
//! The files: `file.rs` (the study file and the study it resolves to),
//! `edit.rs` (dotted-path edits of a vehicle file or the settings), `hash.rs`
//! (the identities of cases, groups and the study), `records.rs` (the files of
//! a study directory), `shard.rs` (the shard assignment), `execute.rs`
//! (running a shard, resuming), `merge.rs` (merging shards, the summary),
//! `report.rs` (the merged study's report); this one holds the error, the
//! format and the merged study's writing.

mod edit;
mod execute;
mod file;
mod hash;
mod merge;
mod records;
mod report;
mod shard;

use std::path::Path;

pub use execute::{run, RunReport};
pub use file::{Axis, Group, Study};
pub use merge::{merge, Merged};
pub use records::{GroupFile, StudyIndex, StudyRow};
pub use report::write_report;
pub use shard::{parse_shard, MAX_SHARDS};

/// The documented study file `emsbench study --template` prints.
pub const TEMPLATE: &str = include_str!("template.toml");

/// The format of a group's result file and of `study.json`.
pub const FORMAT: &str = "emsbench.study.v1";

/// An error of a study, with where it comes from.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct StudyError(pub String);

fn err(message: impl Into<String>) -> StudyError {
    StudyError(message.into())
}

/// Writes the merged study into `out`: summary.csv, summary.json (the rows),
/// report.md with its charts.
pub fn write_merged(
    m: &Merged,
    study: Option<&Study>,
    out: &Path,
) -> Result<Vec<String>, StudyError> {
    std::fs::create_dir_all(out).map_err(|e| err(format!("{}: {e}", out.display())))?;
    let w = |name: &str, bytes: &[u8]| {
        let p = out.join(name);
        crate::io::write_atomic(&p, bytes).map_err(|e| err(format!("{}: {e}", p.display())))
    };
    w("summary.csv", m.summary_csv().as_bytes())?;
    let rows: Vec<&StudyRow> = m.rows().collect();
    w(
        "summary.json",
        serde_json::to_string_pretty(&rows)
            .map_err(|e| err(e.to_string()))?
            .as_bytes(),
    )?;
    write_report(m, study, out)
}
