//! The nightly benchmark history: criterion's results collected into one JSON per
//! run and rows of `history.csv`, compared with the previous run on the same
//! machine, and drawn as a trend chart.

use std::path::{Path, PathBuf};
use std::time::SystemTime;

use serde::{Deserialize, Serialize};

use crate::plot::{self, Chart, Mark, PlotError};

/// A nightly-history step failed.
#[derive(Debug, thiserror::Error)]
pub enum HistoryError {
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// No benchmark result was found.
    #[error(
        "no criterion results newer than the start of this run under {0} (did `cargo bench` run?)"
    )]
    Empty(String),
    /// The trend chart failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
}

fn file_err(path: &Path, e: impl std::fmt::Display) -> HistoryError {
    HistoryError::File {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// One benchmark's result in one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BenchResult {
    /// Criterion's full id (`group/function/value`).
    pub benchmark: String,
    /// Median time per iteration \[s\].
    pub median_s: f64,
    /// Elements per second at the median (evaluations, steps, cases …), if the
    /// benchmark declares a throughput.
    pub throughput_per_s: Option<f64>,
}

#[derive(Deserialize)]
struct CriterionBenchmark {
    full_id: String,
    throughput: Option<CriterionThroughput>,
}

#[derive(Deserialize)]
enum CriterionThroughput {
    Elements(u64),
    Bytes(u64),
    BytesDecimal(u64),
    ElementsAndBytes { elements: u64 },
}

#[derive(Deserialize)]
struct Estimate {
    point_estimate: f64,
}

#[derive(Deserialize)]
struct CriterionEstimates {
    median: Estimate,
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, HistoryError> {
    let text = std::fs::read_to_string(path).map_err(|e| file_err(path, e))?;
    serde_json::from_str(&text).map_err(|e| file_err(path, e))
}

/// Every `…/new/benchmark.json` below `dir`.
fn result_dirs(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        if path.is_dir() {
            if path.file_name().is_some_and(|n| n == "new") && path.join("benchmark.json").exists()
            {
                out.push(path);
            } else {
                result_dirs(&path, out)?;
            }
        }
    }
    Ok(())
}

/// Criterion's results under `dir` written at or after `since`, sorted by id.
pub fn collect(dir: &Path, since: SystemTime) -> Result<Vec<BenchResult>, HistoryError> {
    let mut dirs = Vec::new();
    result_dirs(dir, &mut dirs).map_err(|e| file_err(dir, e))?;
    let mut results = Vec::new();
    for d in dirs {
        let est_path = d.join("estimates.json");
        let fresh = std::fs::metadata(&est_path)
            .and_then(|m| m.modified())
            .is_ok_and(|t| t >= since);
        if !fresh {
            continue;
        }
        let b: CriterionBenchmark = read_json(&d.join("benchmark.json"))?;
        let e: CriterionEstimates = read_json(&est_path)?;
        let median_s = e.median.point_estimate * 1e-9;
        let elements = match b.throughput {
            Some(CriterionThroughput::Elements(n))
            | Some(CriterionThroughput::ElementsAndBytes { elements: n, .. }) => Some(n),
            Some(CriterionThroughput::Bytes(n)) | Some(CriterionThroughput::BytesDecimal(n)) => {
                Some(n)
            }
            None => None,
        };
        results.push(BenchResult {
            benchmark: b.full_id,
            median_s,
            throughput_per_s: elements
                .filter(|_| median_s > 0.0)
                .map(|n| n as f64 / median_s),
        });
    }
    if results.is_empty() {
        return Err(HistoryError::Empty(dir.display().to_string()));
    }
    results.sort_by(|a, b| a.benchmark.cmp(&b.benchmark));
    Ok(results)
}

/// The machine a run was measured on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    /// CPU model.
    pub cpu: String,
    /// Logical cores.
    pub cores: usize,
}

impl Machine {
    /// This machine (CPU model from `/proc/cpuinfo` where there is one).
    pub fn this() -> Self {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|c| {
                c.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split(':').nth(1))
                    .map(|s| s.trim().to_string())
            })
            .unwrap_or_else(|| std::env::consts::ARCH.to_string());
        Machine {
            cpu,
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        }
    }

    /// The key runs are compared under.
    pub fn key(&self) -> String {
        format!("{} ({} cores)", self.cpu, self.cores)
    }
}

/// One row of `history.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistoryRow {
    /// UTC date and time of the run (`YYYYMMDDTHHMMSSZ`).
    pub date: String,
    /// Commit.
    pub commit: String,
    /// Machine (CPU model and cores).
    pub machine: String,
    /// `full` or `quick` (short measurement times; only compared with `quick`).
    pub mode: String,
    /// Benchmark id.
    pub benchmark: String,
    /// Median time per iteration \[s\].
    pub median_s: f64,
    /// Elements per second at the median.
    pub throughput_per_s: Option<f64>,
}

/// Reads `history.csv` (empty if it does not exist yet).
pub fn read_history(path: &Path) -> Result<Vec<HistoryRow>, HistoryError> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let mut r = csv::Reader::from_path(path).map_err(|e| file_err(path, e))?;
    r.deserialize()
        .enumerate()
        .map(|(i, row)| row.map_err(|e| file_err(path, format!("row {}: {e}", i + 2))))
        .collect()
}

/// Writes `history.csv` atomically.
pub fn write_history(path: &Path, rows: &[HistoryRow]) -> Result<(), HistoryError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| file_err(path, e))?;
    }
    let bytes = w.into_inner().map_err(|e| file_err(path, e))?;
    crate::io::write_atomic(path, &bytes).map_err(|e| file_err(path, e))
}

/// A benchmark slower than in the previous comparable run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Regression {
    /// Benchmark id.
    pub benchmark: String,
    /// The previous run (date and commit).
    pub previous_run: String,
    /// Previous median \[s\].
    pub previous_s: f64,
    /// This run's median \[s\].
    pub current_s: f64,
}

/// A duration with a readable unit (`1.23 s`, `4.56 ms`, `7.89 µs`).
pub fn human_s(s: f64) -> String {
    if s >= 1.0 {
        format!("{s:.3} s")
    } else if s >= 1e-3 {
        format!("{:.3} ms", s * 1e3)
    } else if s >= 1e-6 {
        format!("{:.3} µs", s * 1e6)
    } else {
        format!("{:.1} ns", s * 1e9)
    }
}

impl Regression {
    /// How much slower [%].
    pub fn slower_pct(&self) -> f64 {
        100.0 * (self.current_s / self.previous_s - 1.0)
    }
}

/// Benchmarks whose median is more than `tolerance` (0.10 = 10 %) slower than in
/// the previous run on the same machine and mode. `history` holds the earlier
/// rows only.
pub fn regressions(
    history: &[HistoryRow],
    current: &[HistoryRow],
    tolerance: f64,
) -> Vec<Regression> {
    current
        .iter()
        .filter_map(|c| {
            let prev = history.iter().rev().find(|h| {
                h.machine == c.machine && h.mode == c.mode && h.benchmark == c.benchmark
            })?;
            (c.median_s > prev.median_s * (1.0 + tolerance)).then(|| Regression {
                benchmark: c.benchmark.clone(),
                previous_run: format!("{} {}", prev.date, prev.commit),
                previous_s: prev.median_s,
                current_s: c.median_s,
            })
        })
        .collect()
}

/// Runs the trend chart shows (the latest).
pub const TREND_RUNS: usize = 10;

/// The trend chart: per benchmark, throughput (or 1/median) relative to the first
/// shown run of this machine and mode, over the last [`TREND_RUNS`] runs; one
/// panel per criterion group.
pub fn trend_chart(
    rows: &[HistoryRow],
    machine: &str,
    mode: &str,
    path: &Path,
) -> Result<(), HistoryError> {
    let rows: Vec<&HistoryRow> = rows
        .iter()
        .filter(|r| r.machine == machine && r.mode == mode)
        .collect();
    let mut runs: Vec<(String, String)> = Vec::new();
    for r in &rows {
        let key = (r.date.clone(), r.commit.clone());
        if !runs.contains(&key) {
            runs.push(key);
        }
    }
    // The latest runs only, so that the x labels stay readable.
    if runs.len() > TREND_RUNS {
        runs.drain(..runs.len() - TREND_RUNS);
    }
    let mut benches: Vec<&str> = rows.iter().map(|r| r.benchmark.as_str()).collect();
    benches.sort_unstable();
    benches.dedup();
    // One panel per criterion group, so that no colour repeats within a panel.
    let group = |b: &str| b.split('/').next().unwrap_or(b).to_string();
    let mut groups: Vec<String> = benches.iter().map(|b| group(b)).collect();
    groups.dedup();
    let names: Vec<String> = runs
        .iter()
        .map(|(d, c)| {
            // 20261213T151501Z → 1213 15:15
            let stamp = match (d.get(4..8), d.get(9..11), d.get(11..13)) {
                (Some(md), Some(h), Some(m)) => format!("{md} {h}:{m}"),
                _ => d.clone(),
            };
            format!("{stamp} {}", c.get(..7).unwrap_or(c))
        })
        .collect();
    let speed = |r: &HistoryRow| r.throughput_per_s.unwrap_or(1.0 / r.median_s);
    let mark = if runs.len() < 2 {
        Mark::Points
    } else {
        Mark::LinePoints
    };
    let mut charts = Vec::new();
    for g in &groups {
        let mut chart = Chart::new(
            format!("{g}: throughput relative to the first {mode} run shown"),
            "Run (date, commit)",
            "Throughput / first run's [-]",
        );
        chart.x_names = Some(names.clone());
        let (mut lo, mut hi) = (0.8_f64, 1.2_f64);
        for &b in benches.iter().filter(|b| group(b) == *g) {
            let mine: Vec<&&HistoryRow> = rows
                .iter()
                .filter(|r| {
                    r.benchmark == b && runs.iter().any(|(d, c)| (d, c) == (&r.date, &r.commit))
                })
                .collect();
            let Some(first) = mine.first() else { continue };
            let base = speed(first);
            let pts: Vec<(f64, f64)> = runs
                .iter()
                .enumerate()
                .filter_map(|(i, run)| {
                    let r = mine
                        .iter()
                        .find(|r| (&r.date, &r.commit) == (&run.0, &run.1))?;
                    Some((i as f64, speed(r) / base))
                })
                .collect();
            for p in &pts {
                lo = lo.min(p.1);
                hi = hi.max(p.1);
            }
            let name = b
                .strip_prefix(g.as_str())
                .unwrap_or(b)
                .trim_start_matches('/');
            chart.add(name, pts, mark);
        }
        let pad = 0.05 * (hi - lo);
        chart.y_range = Some((lo - pad, hi + 3.0 * pad));
        chart.legend = Some(plotters::prelude::SeriesLabelPosition::LowerLeft);
        charts.push(chart);
    }
    let cols = if charts.len() > 1 { 2 } else { 1 };
    let rows_n = charts.len().div_ceil(cols).max(1);
    plot::panels(&charts, (rows_n, cols), (900, 520), path)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(date: &str, bench: &str, median_s: f64) -> HistoryRow {
        HistoryRow {
            date: date.into(),
            commit: "abc".into(),
            machine: "m".into(),
            mode: "full".into(),
            benchmark: bench.into(),
            median_s,
            throughput_per_s: Some(1.0 / median_s),
        }
    }

    #[test]
    fn a_regression_is_against_the_latest_comparable_run() {
        let history = vec![row("1", "a", 1.0), row("2", "a", 2.0), row("2", "b", 1.0)];
        // a: 2.1 vs the latest 2.0 is within 10 %; b: 1.2 vs 1.0 is not.
        let current = vec![row("3", "a", 2.1), row("3", "b", 1.2), row("3", "c", 9.0)];
        let r = regressions(&history, &current, 0.10);
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].benchmark, "b");
        assert!((r[0].slower_pct() - 20.0).abs() < 1e-9);
        // Another machine or mode is never compared.
        let mut other = current.clone();
        other.iter_mut().for_each(|r| r.mode = "quick".into());
        assert!(regressions(&history, &other, 0.10).is_empty());
    }

    #[test]
    fn collect_reads_criterion_output_and_skips_stale_results() {
        let dir = tempfile::tempdir().unwrap();
        let write = |id: &str, median_ns: f64| {
            let d = dir.path().join(id).join("new");
            std::fs::create_dir_all(&d).unwrap();
            let b = format!(
                r#"{{"group_id":"g","function_id":"f","value_str":null,"throughput":{{"Elements":1000}},"full_id":"{id}","directory_name":"{id}","title":"{id}"}}"#
            );
            std::fs::write(d.join("benchmark.json"), b).unwrap();
            let e = format!(
                r#"{{"mean":{{"point_estimate":1.0}},"median":{{"point_estimate":{median_ns}}}}}"#
            );
            std::fs::write(d.join("estimates.json"), e).unwrap();
        };
        write("old", 1.0);
        std::thread::sleep(std::time::Duration::from_millis(20));
        let since = SystemTime::now();
        std::thread::sleep(std::time::Duration::from_millis(20));
        write("g_new", 2e6);
        let r = collect(dir.path(), since).unwrap();
        assert_eq!(r.len(), 1, "{r:?}");
        assert_eq!(r[0].benchmark, "g_new");
        assert!((r[0].median_s - 2e-3).abs() < 1e-15);
        assert!((r[0].throughput_per_s.unwrap() - 5e5).abs() < 1e-6);
        let future = SystemTime::now() + std::time::Duration::from_secs(3600);
        assert!(matches!(
            collect(dir.path(), future),
            Err(HistoryError::Empty(_))
        ));
    }
}
