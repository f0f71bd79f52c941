//! `emsbench cycles validate`: the generator's statistics against its sources'.

use std::path::PathBuf;

use anyhow::Result;

use super::common::write_file;
use emsbench::cycle::synth;

/// Check the cycle generator: for each source cycle, cycles generated from
/// it alone (as long as it) for seeds 1..=N, their mean speed, share of idle,
/// RMS acceleration, relative positive acceleration (RPA) and the
/// total-variation distance of their speed–acceleration frequency
/// distribution (SAFD) to the source's. Prints a Markdown table (the one in
/// docs/cycle-generator-validation.md).
#[derive(clap::Args)]
pub struct Args {
    /// The source cycles, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = synth::VALIDATION_SOURCES.map(String::from))]
    like: Vec<String>,
    /// Seeds 1..=N per source.
    #[arg(long, default_value_t = 10)]
    seeds: u64,
    /// Also write the table to FILE.
    #[arg(short = 'o', long = "out", value_name = "FILE")]
    out: Option<PathBuf>,
}

/// Runs `emsbench cycles validate`.
pub fn exec(a: &Args) -> Result<()> {
    anyhow::ensure!(a.seeds >= 1, "--seeds {}: give at least 1", a.seeds);
    let seeds: Vec<u64> = (1..=a.seeds).collect();
    let rows = synth::validate(&a.like, &seeds)?;
    let mut md = String::from(
        "| source | seed | duration s | mean speed km/h | idle % | RMS accel m/s² | RPA m/s² | SAFD distance |\n|---|---|---|---|---|---|---|---|\n",
    );
    for r in &rows {
        md.push_str(&format!(
            "| {} | {} | {:.0} | {:.2} | {:.1} | {:.3} | {:.3} | {:.3} |\n",
            r.source,
            r.seed.map_or("source".to_string(), |s| s.to_string()),
            r.duration_s,
            3.6 * r.stats.mean_speed_mps,
            100.0 * r.stats.idle_share,
            r.stats.rms_accel_mps2,
            r.stats.rpa_mps2,
            r.safd_distance
        ));
    }
    md.push_str(&summary(&rows));
    print!("{md}");
    if let Some(p) = &a.out {
        write_file(p, md.as_bytes())?;
    }
    Ok(())
}

/// Per source: its row, the mean over the seeds and their range.
fn summary(rows: &[synth::ValidationRow]) -> String {
    let figures = |r: &synth::ValidationRow| {
        [
            3.6 * r.stats.mean_speed_mps,
            100.0 * r.stats.idle_share,
            r.stats.rms_accel_mps2,
            r.stats.rpa_mps2,
            r.safd_distance,
        ]
    };
    let mut md = String::from(
        "\nPer source: the mean over the seeds and their range (min–max).\n\n| source | | mean speed km/h | idle % | RMS accel m/s² | RPA m/s² | SAFD distance |\n|---|---|---|---|---|---|---|\n",
    );
    let decimals = [2, 1, 3, 3, 3];
    let mut i = 0;
    while i < rows.len() {
        let src = &rows[i];
        let gen: Vec<[f64; 5]> = rows[i + 1..]
            .iter()
            .take_while(|r| r.seed.is_some())
            .map(figures)
            .collect();
        i += 1 + gen.len();
        let s = figures(src);
        let cell = |j: usize, x: f64| format!("{x:.p$}", p = decimals[j]);
        md.push_str(&format!(
            "| {} | source | {} | — |\n",
            src.source,
            (0..4)
                .map(|j| cell(j, s[j]))
                .collect::<Vec<_>>()
                .join(" | ")
        ));
        let n = gen.len().max(1) as f64;
        let mean = |j: usize| gen.iter().map(|g| g[j]).sum::<f64>() / n;
        let lo = |j: usize| gen.iter().map(|g| g[j]).fold(f64::INFINITY, f64::min);
        let hi = |j: usize| gen.iter().map(|g| g[j]).fold(f64::NEG_INFINITY, f64::max);
        md.push_str(&format!(
            "| {} | mean of {} | {} |\n| {} | min–max | {} |\n",
            src.source,
            gen.len(),
            (0..5)
                .map(|j| cell(j, mean(j)))
                .collect::<Vec<_>>()
                .join(" | "),
            src.source,
            (0..5)
                .map(|j| format!("{}–{}", cell(j, lo(j)), cell(j, hi(j))))
                .collect::<Vec<_>>()
                .join(" | ")
        ));
    }
    md
}
