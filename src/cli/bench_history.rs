//! `emsbench bench-history`: criterion's results into the nightly history.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::common::write_json;
use super::exit::Regressed;

/// Collect criterion's results of a benchmark run into the nightly history
/// (used by scripts/nightly.sh): DIR/<date>-<commit>.json, rows appended to
/// DIR/history.csv, DIR/trend.png. Exits with status 3 naming every
/// benchmark whose median is more than --tolerance slower than in the
/// previous run on the same machine and mode.
#[derive(clap::Args)]
pub struct Args {
    /// Criterion's output directory.
    #[arg(long, value_name = "DIR", default_value = "target/criterion")]
    criterion: PathBuf,
    /// History directory.
    #[arg(long, value_name = "DIR", default_value = "results/bench")]
    out: PathBuf,
    /// Only results written at or after this time (Unix seconds): the start
    /// of the benchmark run.
    #[arg(long, value_name = "EPOCH_S")]
    since: u64,
    /// Commit measured.
    #[arg(long, default_value = "unknown")]
    commit: String,
    /// `full` or `quick`; runs are only compared within a mode.
    #[arg(long, default_value = "full")]
    mode: String,
    /// Allowed slow-down before a benchmark counts as a regression.
    #[arg(long, default_value_t = 0.10)]
    tolerance: f64,
}

/// Runs `emsbench bench-history`.
pub fn exec(a: &Args) -> Result<()> {
    let (criterion, out, since, commit, mode, tolerance) = (
        a.criterion.as_path(),
        a.out.as_path(),
        a.since,
        a.commit.as_str(),
        a.mode.as_str(),
        a.tolerance,
    );
    use emsbench::bench::history::{self, HistoryRow, Machine};
    anyhow::ensure!(
        mode == "full" || mode == "quick",
        "--mode must be `full` or `quick`, got `{mode}`"
    );
    anyhow::ensure!(
        tolerance.is_finite() && tolerance >= 0.0,
        "--tolerance must be a non-negative fraction (0.10 = 10 %), got {tolerance}"
    );
    // The commit names a file of the history: no path, no hidden name.
    anyhow::ensure!(
        !commit.is_empty()
            && commit.len() <= 64
            && !commit.starts_with('.')
            && commit
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-')),
        "--commit must be a commit id or tag of letters, digits, `.`, `_` and `-` (at most 64), got `{commit}`"
    );
    let since = std::time::UNIX_EPOCH
        .checked_add(std::time::Duration::from_secs(since))
        .with_context(|| {
            format!("--since {since}: not a time this system can represent (seconds since 1970)")
        })?;
    let results = history::collect(criterion, since)?;
    let machine = Machine::this();
    let date = emsbench::results::utc_stamp(std::time::SystemTime::now());
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let run_file = out.join(format!("{date}-{commit}.json"));
    let doc = serde_json::json!({
        "format": "emsbench.bench.v1",
        "date": date,
        "commit": commit,
        "mode": mode,
        "machine": machine,
        "emsbench_version": env!("CARGO_PKG_VERSION"),
        "benchmarks": results,
    });
    write_json(&run_file, &doc)?;
    let history_path = out.join("history.csv");
    let mut rows = history::read_history(&history_path)?;
    let current: Vec<HistoryRow> = results
        .iter()
        .map(|r| HistoryRow {
            date: date.clone(),
            commit: commit.to_string(),
            machine: machine.key(),
            mode: mode.to_string(),
            benchmark: r.benchmark.clone(),
            median_s: r.median_s,
            throughput_per_s: r.throughput_per_s,
        })
        .collect();
    let slower = history::regressions(&rows, &current, tolerance);
    rows.extend(current.iter().cloned());
    history::write_history(&history_path, &rows)?;
    history::trend_chart(&rows, &machine.key(), mode, &out.join("trend.png"))?;
    println!(
        "{:<48} {:>12} {:>14}",
        "benchmark", "median", "throughput/s"
    );
    for r in &results {
        println!(
            "{:<48} {:>12} {:>14}",
            r.benchmark,
            history::human_s(r.median_s),
            r.throughput_per_s
                .map_or("—".to_string(), |t| format!("{t:.4e}"))
        );
    }
    println!(
        "→ {}, {} (+{} rows), {}",
        run_file.display(),
        history_path.display(),
        current.len(),
        out.join("trend.png").display()
    );
    if !slower.is_empty() {
        for r in &slower {
            eprintln!(
                "regression: {} is {:.1} % slower ({}, was {} in {})",
                r.benchmark,
                r.slower_pct(),
                history::human_s(r.current_s),
                history::human_s(r.previous_s),
                r.previous_run
            );
        }
        return Err(Regressed(slower.len(), 100.0 * tolerance).into());
    }
    Ok(())
}
