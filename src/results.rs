//! A run's results directory: the summary, the run record, the experiments'
//! tables, the trajectories and the report, each file written atomically.
//!
//! The top layer of the library: it reads the run ([`crate::run`]) and renders
//! the report ([`crate::report`]); the command line only calls it.
//!
//! ```text
//! DIR/summary.json, summary.csv   one row per cycle × strategy
//! DIR/run.json                    command, version, machine, vehicle and settings
//! DIR/sweep.json                  the equivalence-factor sweep, when it ran
//! DIR/convex.csv, estimate.csv    the convex cross-check, the trip-distance study
//! DIR/hot.csv                     the cold-start experiment's hot runs (a thermal car)
//! DIR/trajectories/C__S.csv       one per case that ran ([`write_trajectory`])
//! DIR/report.md, charts/          the report
//! ```

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::io::write_atomic;
use crate::model::Model;
use crate::report::{self, Report, ReportError, ReportInput};
use crate::run::{Case, RunOutput, RunSpec};
use crate::sim::trajectory_csv;

/// A results file could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ResultsError {
    /// A file could not be written.
    #[error("cannot write {}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A table could not be serialised.
    #[error("cannot serialise {what}: {message}")]
    Serialise {
        /// The file.
        what: String,
        /// The serialiser's message.
        message: String,
    },
    /// The report could not be written.
    #[error("cannot write the report: {0}")]
    Report(#[from] ReportError),
    /// The directory holds a run already.
    #[error("{} already holds a run; pass another --out or remove it (runs are never mixed)", .dir.display())]
    Occupied {
        /// The directory.
        dir: PathBuf,
    },
}

/// What the run record says about how the run was made.
#[derive(Debug, Clone)]
pub struct RunMeta {
    /// Run id (the directory's name).
    pub run_id: String,
    /// Start time, `YYYYMMDDTHHMMSSZ`.
    pub started_utc: String,
    /// The command line, word by word.
    pub command: Vec<String>,
    /// Wall time of the cases \[s\].
    pub cases_wall_s: f64,
    /// Wall time until the results were written \[s\].
    pub wall_s: f64,
    /// Whether the run was interrupted.
    pub interrupted: bool,
    /// Whether the report's extra experiments were asked for.
    pub experiments: bool,
}

/// How a run stores its trajectories.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TrajectoryFormat {
    /// Plain CSV (`.csv`).
    Csv,
    /// Gzip-compressed CSV (`.csv.gz`, about 40 % of the size; `zcat`,
    /// pandas and polars read it as it is).
    #[default]
    Gzip,
    /// None written (the charts and tables are drawn from memory).
    None,
}

impl std::str::FromStr for TrajectoryFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "csv" => Ok(TrajectoryFormat::Csv),
            "gz" => Ok(TrajectoryFormat::Gzip),
            "none" => Ok(TrajectoryFormat::None),
            _ => Err(format!(
                "`{s}`: the trajectory formats are csv, gz and none"
            )),
        }
    }
}

/// The path of a case's trajectory CSV in `dir`.
pub fn trajectory_path(dir: &Path, cycle: &str, strategy: &str) -> PathBuf {
    dir.join("trajectories")
        .join(format!("{}__{strategy}.csv", report::file_stem(cycle)))
}

/// Writes a finished case's trajectory as CSV (a case that did not run has none).
pub fn write_trajectory(dir: &Path, case: &Case) -> Result<(), ResultsError> {
    write_trajectory_as(dir, case, TrajectoryFormat::Csv)
}

/// Writes a finished case's trajectory in `format`: the same bytes of CSV, plain
/// or gzip-compressed (deterministic: no time stamp in the gzip header).
pub fn write_trajectory_as(
    dir: &Path,
    case: &Case,
    format: TrajectoryFormat,
) -> Result<(), ResultsError> {
    let Some(t) = &case.trajectory else {
        return Ok(());
    };
    let csv_path = trajectory_path(dir, &case.row.cycle, &case.row.strategy);
    let (path, bytes) = match format {
        TrajectoryFormat::None => return Ok(()),
        TrajectoryFormat::Csv => (csv_path, trajectory_csv(t).into_bytes()),
        TrajectoryFormat::Gzip => {
            use std::io::Write;
            let mut path = csv_path.into_os_string();
            path.push(".gz");
            let path = PathBuf::from(path);
            let mut z = flate2::GzBuilder::new()
                .mtime(0)
                .write(Vec::new(), flate2::Compression::fast());
            let gz = z
                .write_all(trajectory_csv(t).as_bytes())
                .and_then(|()| z.finish())
                .map_err(|source| ResultsError::Io {
                    path: path.clone(),
                    source,
                })?;
            (path, gz)
        }
    };
    write_atomic(&path, &bytes).map_err(|source| ResultsError::Io { path, source })
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), ResultsError> {
    let path = dir.join(name);
    write_atomic(&path, bytes).map_err(|source| ResultsError::Io { path, source })
}

fn json(dir: &Path, name: &str, value: &impl Serialize) -> Result<(), ResultsError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| ResultsError::Serialise {
        what: name.to_string(),
        message: e.to_string(),
    })?;
    write(dir, name, text.as_bytes())
}

fn csv_table<T: Serialize>(dir: &Path, name: &str, rows: &[T]) -> Result<(), ResultsError> {
    let err = |e: &dyn std::fmt::Display| ResultsError::Serialise {
        what: name.to_string(),
        message: e.to_string(),
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| err(&e))?;
    }
    let bytes = w.into_inner().map_err(|e| err(&e))?;
    write(dir, name, &bytes)
}

/// Writes every results file of a finished run but the trajectories (written
/// as cases finish, [`write_trajectory`]) into `dir`, and the report.
pub fn write_results(
    dir: &Path,
    model: &Model,
    spec: &RunSpec,
    output: &RunOutput,
    meta: &RunMeta,
) -> Result<Report, ResultsError> {
    let rows: Vec<&crate::run::Row> = output.cases.iter().map(|c| &c.row).collect();
    json(dir, "summary.json", &rows)?;
    csv_table(dir, "summary.csv", &rows)?;
    let settings_toml = toml::to_string(&spec.settings).map_err(|e| ResultsError::Serialise {
        what: "run.json".into(),
        message: e.to_string(),
    })?;
    let run_json = serde_json::json!({
        "format": "emsbench.run.v1",
        "run_id": meta.run_id,
        "started_utc": meta.started_utc,
        "emsbench_version": env!("CARGO_PKG_VERSION"),
        "command": meta.command,
        "cycles": spec.cycles,
        "strategies": spec.strategies,
        "soc_step": spec.soc_step,
        "interrupted": meta.interrupted,
        "wall_s": meta.wall_s,
        "machine": {
            "cpu": std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|c| {
                c.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split(':').nth(1))
                    .map(|s| s.trim().to_string())
            }),
            "threads": rayon::current_num_threads(),
            "os": std::env::consts::OS,
            "arch": std::env::consts::ARCH,
        },
        "vehicle_toml": model.vehicle.config.to_toml(),
        "settings_toml": settings_toml,
    });
    json(dir, "run.json", &run_json)?;
    if let Some(sweep) = &output.sweep {
        json(dir, "sweep.json", sweep)?;
    }
    if !output.convex.is_empty() {
        csv_table(dir, "convex.csv", &output.convex)?;
    }
    if !output.estimate.is_empty() {
        csv_table(dir, "estimate.csv", &output.estimate)?;
    }
    if !output.hot.is_empty() {
        let hot: Vec<&crate::run::Row> = output.hot.iter().map(|c| &c.row).collect();
        csv_table(dir, "hot.csv", &hot)?;
    }
    let command = meta.command.join(" ");
    Ok(report::write(
        dir,
        &ReportInput {
            run_id: &meta.run_id,
            command: &command,
            wall_s: meta.cases_wall_s,
            experiments: meta.experiments,
            interrupted: meta.interrupted,
            soc_step: spec.soc_step,
            temperature_step_k: spec.temperature_step_k,
            model,
            cases: &output.cases,
            estimate: &output.estimate,
            convex: &output.convex,
            sweep: output.sweep.as_ref(),
            pareto: &output.pareto,
            hot: &output.hot,
            hot_start_k: output.hot_start_k,
        },
    )?)
}

/// The summary of a run over several vehicles: `summary.csv` and `summary.json`
/// in `dir` with every vehicle's rows, a `vehicle` column first, and `run.json`
/// naming the vehicles and their folders.
pub fn write_suite_summary(
    dir: &Path,
    vehicles: &[(&str, &RunOutput)],
    meta: &RunMeta,
) -> Result<(), ResultsError> {
    #[derive(Serialize)]
    struct Tagged<'a> {
        vehicle: &'a str,
        #[serde(flatten)]
        row: &'a crate::run::Row,
    }
    let rows: Vec<Tagged> = vehicles
        .iter()
        .flat_map(|(name, o)| {
            o.cases.iter().map(move |c| Tagged {
                vehicle: name,
                row: &c.row,
            })
        })
        .collect();
    json(dir, "summary.json", &rows)?;
    // The CSV: the vehicle, then each row's own columns (as in a vehicle's
    // summary.csv).
    let err = |e: &dyn std::fmt::Display| ResultsError::Serialise {
        what: "summary.csv".into(),
        message: e.to_string(),
    };
    let mut out: Vec<u8> = Vec::new();
    let mut header = false;
    for (name, o) in vehicles {
        let mut w = csv::Writer::from_writer(Vec::new());
        for c in &o.cases {
            w.serialize(&c.row).map_err(|e| err(&e))?;
        }
        let bytes = w.into_inner().map_err(|e| err(&e))?;
        let text = String::from_utf8_lossy(&bytes);
        for (j, line) in text.lines().enumerate() {
            if j == 0 {
                if !header {
                    out.extend_from_slice(format!("vehicle,{line}\n").as_bytes());
                    header = true;
                }
            } else {
                out.extend_from_slice(format!("{name},{line}\n").as_bytes());
            }
        }
    }
    write(dir, "summary.csv", &out)?;
    let run_json = serde_json::json!({
        "format": "emsbench.suite.v1",
        "run_id": meta.run_id,
        "started_utc": meta.started_utc,
        "emsbench_version": env!("CARGO_PKG_VERSION"),
        "command": meta.command,
        "interrupted": meta.interrupted,
        "wall_s": meta.wall_s,
        "vehicles": vehicles.iter().map(|(n, _)| n).collect::<Vec<_>>(),
    });
    json(dir, "run.json", &run_json)
}

/// UTC date and time of `t` as `YYYYMMDDTHHMMSSZ` (civil-from-days, Hinnant).
pub fn utc_stamp(t: std::time::SystemTime) -> String {
    let secs = t
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// A fresh run directory under `base`: `base/STAMP`, or `base/STAMP-2`, … when
/// that exists.
pub fn new_run_dir(base: &Path, stamp: &str) -> PathBuf {
    let mut d = base.join(stamp);
    let mut n = 2;
    while d.exists() {
        d = base.join(format!("{stamp}-{n}"));
        n += 1;
    }
    d
}

/// Makes `dir` (and its `trajectories/`) for a new run; a directory that holds
/// a run already is refused (runs are never mixed).
pub fn prepare_dir(dir: &Path) -> Result<(), ResultsError> {
    if dir.join("run.json").exists() || dir.join("summary.json").exists() {
        return Err(ResultsError::Occupied {
            dir: dir.to_path_buf(),
        });
    }
    let traj = dir.join("trajectories");
    std::fs::create_dir_all(&traj).map_err(|source| ResultsError::Io { path: traj, source })
}

/// Points `latest` beside `dir` at it (a relative symbolic link; Unix), replacing
/// the previous one. Best effort: a file system without links keeps the run.
pub fn link_latest(dir: &Path) {
    let (Some(parent), Some(name)) = (dir.parent(), dir.file_name()) else {
        return;
    };
    let latest = parent.join("latest");
    let _ = std::fs::remove_file(&latest);
    #[cfg(unix)]
    let _ = std::os::unix::fs::symlink(name, &latest);
    #[cfg(not(unix))]
    let _ = name;
}
