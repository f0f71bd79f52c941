//! The library in twenty lines: the DP optimum and blended ECMS on one cycle
//! of the built-in car, on the same model, and the gap between them.
//!
//! ```sh
//! cargo run --release --example dp_ecms_gap            # NEDC
//! cargo run --release --example dp_ecms_gap -- trip2   # any cycle: a name, a CSV file, `udds+hwfet`
//! ```

use std::time::Instant;

use emsbench::model::Model;
use emsbench::solver::{dp_on_cycle, DpSettings};
use emsbench::strategy::{self, StrategySettings};
use emsbench::{cycle, sim, vehicle::Vehicle};

fn main() -> std::process::ExitCode {
    match run_example() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run_example() -> Result<(), Box<dyn std::error::Error>> {
    let spec = std::env::args().nth(1).unwrap_or_else(|| "nedc".into());
    let cycle = cycle::resolve(&spec)?;
    let model = Model::new(Vehicle::builtin());

    // The global optimum on a 0.1 % SoC grid, replayed through the simulator.
    let (_, dp) = dp_on_cycle(
        &model,
        &cycle,
        &DpSettings::default(),
        &|_| {},
        Instant::now(),
    )?;
    let dp = dp
        .run
        .ok_or("the DP found no feasible path on this cycle")?
        .metrics;

    // A causal strategy on the same model: blended ECMS.
    let mut ecms = strategy::build("ecms-blended", &StrategySettings::default(), None)?;
    let ecms = sim::simulate(&model, &cycle, ecms.as_mut(), &sim::SimOptions::default())?.metrics;

    println!(
        "{} ({:.1} km) on {}",
        spec, dp.distance_km, model.vehicle.config.name
    );
    for m in [&dp, &ecms] {
        println!(
            "  {:<13} {:8.1} g corrected fuel  (final SoC {:.3})",
            m.strategy, m.fuel_corrected_g, m.soc_final
        );
    }
    let gap_g = ecms.fuel_corrected_g - dp.fuel_corrected_g;
    if dp.fuel_corrected_g > 0.0 {
        println!(
            "  gap {gap_g:+.1} g ({:+.2} %)",
            100.0 * gap_g / dp.fuel_corrected_g
        );
    } else {
        println!(
            "  gap {gap_g:+.1} g (the DP burns no fuel: the cycle is within the electric range)"
        );
    }
    Ok(())
}
