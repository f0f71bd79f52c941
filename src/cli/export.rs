//! `emsbench export`: the discretised problem of a cycle as JSON.

use std::path::PathBuf;

use anyhow::Result;

use super::common::{check_soc_step, follow_cycle, load_cycle, load_vehicle, write_file};
use super::temperature::TemperatureArgs;
use emsbench::model::Model;
use emsbench::solver::Problem;

/// Write the discretised problem of a cycle as JSON (emsbench.problem.v1, see
/// docs/problem-format.md) for an external solver, or for `dp --problem`.
#[derive(clap::Args)]
pub struct Args {
    /// Cycle (as for `simulate`).
    #[arg(long, value_name = "NAME|FILE")]
    cycle: String,
    /// Vehicle: a file or a library name (`emsbench vehicles`).
    #[arg(long, value_name = "FILE|NAME")]
    vehicle: Option<PathBuf>,
    /// SoC grid spacing written into the file.
    #[arg(long, default_value_t = 0.001)]
    soc_step: f64,
    /// Engine temperature at the start [K] written into the file's thermal
    /// model, for a car with an [engine.thermal] model (default: the file's
    /// `temp_start_k`; `dp --problem --engine-temp-start` overrides it).
    #[arg(long, value_name = "K")]
    engine_temp_start: Option<f64>,
    /// Ambient temperature [K] written into the file's thermal model
    /// (default: the vehicle file's `ambient_k`).
    #[arg(long, value_name = "K")]
    ambient: Option<f64>,
    /// Output file.
    #[arg(short, long, value_name = "FILE")]
    output: PathBuf,
}

/// Runs `emsbench export`.
pub fn exec(a: &Args) -> Result<()> {
    let mut model = Model::new(load_vehicle(a.vehicle.as_deref())?);
    TemperatureArgs {
        engine_temp_start: a.engine_temp_start,
        ambient: a.ambient,
        ..TemperatureArgs::default()
    }
    .apply(&mut model)?;
    check_soc_step(&model, a.soc_step)?;
    // The trace the car achieves, as `dp --cycle` solves it.
    let cycle = follow_cycle(&model, &load_cycle(&a.cycle)?)?;
    let problem = Problem::build(&model, &cycle, a.soc_step)?;
    let text = serde_json::to_string(&problem.to_file())?;
    write_file(&a.output, text.as_bytes())?;
    eprintln!(
        "wrote {} ({} steps, {:.1} MB)",
        a.output.display(),
        problem.steps.len(),
        text.len() as f64 / 1e6
    );
    Ok(())
}
