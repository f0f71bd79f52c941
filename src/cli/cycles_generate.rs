//! `emsbench cycles generate`: a synthetic cycle like given ones.

use std::path::PathBuf;

use anyhow::Result;

use super::common::write_file;
use emsbench::cycle::{stats, synth};

/// Generate a synthetic drive cycle like the given ones: a Markov chain over
/// speed × acceleration fitted on them (docs/cycle-generator.md), sampled
/// from a seed. The same seed gives the same file bit for bit on every
/// machine. The cycle starts at rest, keeps the sources' acceleration, jerk
/// and speed bounds, and after --minutes brakes to a stop. Writes
/// `time_s,speed_mps` at 1 Hz.
#[derive(clap::Args)]
pub struct Args {
    /// The seed of the draw.
    #[arg(long)]
    seed: u64,
    /// The cycles to fit on, comma-separated (built-in names, CSV files,
    /// compositions), e.g. `udds,artemis-urban`.
    #[arg(long, value_delimiter = ',', required = true, value_name = "CYCLES")]
    like: Vec<String>,
    /// Duration before the final stop [min].
    #[arg(long, default_value_t = 30.0)]
    minutes: f64,
    /// The CSV file to write.
    #[arg(short = 'o', long = "out", value_name = "FILE")]
    out: PathBuf,
}

/// Runs `emsbench cycles generate`.
pub fn exec(a: &Args) -> Result<()> {
    let c = synth::generate(&a.like, a.seed, a.minutes)?;
    let mut csv = String::from("time_s,speed_mps\n");
    for (t, v) in c.time_s().iter().zip(c.speed_mps()) {
        // Shortest round-trip form: the file reloads to the same bits.
        csv.push_str(&format!("{t},{v}\n"));
    }
    write_file(&a.out, csv.as_bytes())?;
    let s = stats::stats(&c);
    println!(
        "{}: {} ({:.0} s, {:.3} km, mean {:.1} km/h, max {:.1} km/h, idle {:.1} %, RMS accel {:.3} m/s², RPA {:.3} m/s²)",
        a.out.display(),
        c.name(),
        c.duration_s(),
        c.distance_m() / 1e3,
        3.6 * s.mean_speed_mps,
        3.6 * c.max_speed_mps(),
        100.0 * s.idle_share,
        s.rms_accel_mps2,
        s.rpa_mps2
    );
    Ok(())
}
