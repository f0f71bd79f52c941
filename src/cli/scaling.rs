//! `emsbench scaling`: the DP scaling study.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::common::write_file;
use super::progress;

/// The DP scaling study: wall time as steps, SoC points and candidates each
/// double, and 1 thread against all, measured in interleaved rounds with, as
/// the machine's ceiling, as many independent one-thread solves at once (and
/// the hypervisor's steal share). Writes scaling.csv, scaling.md and
/// scaling.png into --out.
#[derive(clap::Args)]
pub struct Args {
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "results/scaling")]
    out: PathBuf,
    /// Solves per point (the median is kept).
    #[arg(long, default_value_t = 3)]
    repeats: usize,
}

/// Runs `emsbench scaling`.
pub fn exec(a: &Args) -> Result<()> {
    let (out, repeats) = (a.out.as_path(), a.repeats);
    use emsbench::bench::scaling;
    anyhow::ensure!(repeats >= 1, "--repeats must be at least 1");
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let settings = scaling::ScalingSettings {
        repeats,
        ..Default::default()
    };
    let bar = progress::steps_bar(scaling::POINTS, "scaling");
    let points = scaling::study(&settings, &|p| {
        bar.inc(1);
        bar.set_message(format!("{} {}", p.factor, p.setting));
    })
    .map_err(anyhow::Error::msg)?;
    bar.finish_and_clear();
    let mut w = csv::Writer::from_writer(Vec::new());
    for p in &points {
        w.serialize(p)?;
    }
    let bytes = w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?;
    write_file(&out.join("scaling.csv"), &bytes)?;
    let table = scaling::table(&points);
    write_file(&out.join("scaling.md"), table.as_bytes())?;
    scaling::chart(&points, &out.join("scaling.png"))?;
    print!("{table}");
    println!("→ {}", out.display());
    Ok(())
}
