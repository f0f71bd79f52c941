//! `emsbench cycles`: the built-in cycles and trips; `cycles generate` and
//! `cycles validate` (their own files) make and check synthetic ones.

use anyhow::Result;

use super::{cycles_generate, cycles_validate};
use emsbench::cycle;

/// List the built-in cycles and trips with duration, distance, the trip-length
/// estimate given to causal strategies (est_km) and speeds; `generate` makes a
/// synthetic cycle like given ones, `validate` checks the generator.
#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    /// Print JSON (a list of objects) instead of a table.
    #[arg(long)]
    json: bool,
    #[command(subcommand)]
    command: Option<Command>,
}

/// The subcommands of `emsbench cycles`.
#[derive(clap::Subcommand)]
enum Command {
    Generate(cycles_generate::Args),
    Validate(cycles_validate::Args),
}

/// Runs `emsbench cycles`.
pub fn exec(a: &Args) -> Result<()> {
    match &a.command {
        Some(Command::Generate(g)) => return cycles_generate::exec(g),
        Some(Command::Validate(v)) => return cycles_validate::exec(v),
        None => {}
    }
    let rows = cycle::catalogue();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!(
        "{:<20} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "name", "duration_s", "dist_km", "est_km", "vmax_kmh", "vmean_kmh"
    );
    for r in &rows {
        println!(
            "{:<20} {:>10.0} {:>10.3} {:>10.1} {:>10.1} {:>10.2}",
            r.name, r.duration_s, r.distance_km, r.estimated_km, r.max_speed_kmh, r.mean_speed_kmh,
        );
    }
    println!(
        "\nest_km: the trip-length estimate a causal strategy is given (ecms-blended's D_tot). For a \
         trip it is the thesis's kind of estimate, a little short of the true distance (trip1: 80 km \
         for 88.1 km, as the thesis estimated 80 km for its 87.2 km trip); for a standard cycle, its \
         distance. `simulate --trip-km KM` overrides it; `run` also reruns ecms-blended with estimates \
         off by −30 … +30 % in 5 % steps (the trip-distance study). `emsbench cycles generate` makes \
         synthetic cycles like these."
    );
    Ok(())
}
