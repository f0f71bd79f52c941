//! `emsbench vehicles`: the vehicle library.

use anyhow::Result;

use emsbench::analysis;
use emsbench::vehicle::library;

/// List the vehicle library: name, layout, test mass, battery energy and,
/// for plug-ins, the electric range on repeated WLTC 3b (least-fuel
/// control, engine off wherever the motor can drive).
#[derive(clap::Args)]
pub struct Args {
    /// Print JSON (a list of objects) instead of a table.
    #[arg(long)]
    json: bool,
}

/// Runs `emsbench vehicles`.
pub fn exec(a: &Args) -> Result<()> {
    let mut rows = Vec::new();
    for e in &library::LIBRARY {
        let v = e.vehicle()?;
        rows.push(analysis::library_row(e.name, &v)?);
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!(
        "{:<28} {:<17} {:>8} {:>9} {:>9}  problem",
        "name", "kind", "mass kg", "battery", "EV range"
    );
    for r in &rows {
        println!(
            "{:<28} {:<17} {:>8.0} {:>6.1} kWh {:>9}  {}",
            r.name,
            r.kind,
            r.mass_kg,
            r.battery_kwh,
            r.electric_range_km
                .map_or("—".to_string(), |km| format!("{km:.1} km")),
            r.problem
        );
    }
    println!(
        "\nEV range: distance until SoC reaches the target on repeated WLTC 3b under least-fuel control \
         (ecms-const with s = 0: the engine only where the motor cannot drive). Use a name with --vehicle."
    );
    Ok(())
}
