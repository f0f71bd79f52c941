//! The `emsbench` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use emsbench::cycle::{self, DriveCycle};
use emsbench::io::{trajectory_csv, write_atomic};
use emsbench::model::Model;
use emsbench::sim::{self, SimOptions};
use emsbench::strategy::{self, StrategySettings};
use emsbench::vehicle::{Vehicle, VehicleConfig, DEFAULT_VEHICLE_TOML};

/// emsbench: how far is a PHEV energy-management strategy from the optimum?
///
/// Every command runs on one shared vehicle model (the built-in V60-PHEV-like car
/// unless --vehicle is given) and one control discretisation, so results of
/// different strategies are directly comparable.
#[derive(Parser)]
#[command(name = "emsbench", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the built-in cycles and trips with duration, distance and speeds.
    Cycles {
        /// Print JSON (a list of objects) instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Print the built-in vehicle file (TOML, with the source of every number).
    ///
    /// Save it, edit a copy and pass it to other commands with --vehicle FILE.
    Vehicle {
        /// Also write out the generated maps (fuel, motor and ISG losses) as
        /// tables, ready to be replaced with measured data.
        #[arg(long)]
        with_maps: bool,
        /// Print the vehicle read from this file instead (validated).
        #[arg(long, value_name = "FILE")]
        vehicle: Option<PathBuf>,
    },
    /// Print the default strategy settings (TOML) for --settings FILE.
    Settings,
    /// Run a causal strategy over a cycle and print its metrics.
    Simulate(SimulateArgs),
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// A built-in cycle or trip (see `emsbench cycles`), a CSV file with
    /// `time_s,speed_mps[,grade]`, `time_s,speed_kmh[,grade]` or FASTSim's
    /// `time_seconds,speed_meters_per_second,grade`, or a composition such as
    /// `udds+hwfet` or `nedc*8`.
    #[arg(long, value_name = "NAME|FILE")]
    cycle: String,
    /// Strategy: rule-cdcs.
    #[arg(long, default_value = "rule-cdcs")]
    strategy: String,
    /// Vehicle file (TOML; `emsbench vehicle` prints the default).
    #[arg(long, value_name = "FILE")]
    vehicle: Option<PathBuf>,
    /// Strategy settings file (TOML; `emsbench settings` prints the default).
    #[arg(long, value_name = "FILE")]
    settings: Option<PathBuf>,
    /// Trip-distance estimate given to the strategy [km] (default: the cycle's own).
    #[arg(long, value_name = "KM")]
    trip_km: Option<f64>,
    /// Write the metrics as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write the trajectory as CSV to FILE.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
}

fn load_vehicle(path: Option<&Path>) -> Result<Vehicle> {
    Ok(match path {
        Some(p) => Vehicle::load(p)?,
        None => Vehicle::builtin(),
    })
}

fn load_cycle(spec: &str) -> Result<DriveCycle> {
    Ok(cycle::resolve(spec)?)
}

fn cycles(json: bool) -> Result<()> {
    let names: Vec<&str> = cycle::builtin_names()
        .iter()
        .copied()
        .chain(cycle::trip_names())
        .collect();
    let rows: Vec<serde_json::Value> = names
        .iter()
        .map(|&n| {
            let c = cycle::builtin(n).expect("listed names are built in");
            serde_json::json!({
                "name": n,
                "duration_s": c.duration_s(),
                "distance_km": c.distance_m() / 1e3,
                "estimated_km": c.estimated_distance_m / 1e3,
                "max_speed_kmh": c.max_speed_mps() * 3.6,
                "mean_speed_kmh": c.mean_speed_mps() * 3.6,
                "steps": c.steps(),
            })
        })
        .collect();
    if json {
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
            r["name"].as_str().unwrap_or(""),
            r["duration_s"].as_f64().unwrap_or(0.0),
            r["distance_km"].as_f64().unwrap_or(0.0),
            r["estimated_km"].as_f64().unwrap_or(0.0),
            r["max_speed_kmh"].as_f64().unwrap_or(0.0),
            r["mean_speed_kmh"].as_f64().unwrap_or(0.0),
        );
    }
    Ok(())
}

fn simulate(a: &SimulateArgs) -> Result<()> {
    let vehicle = load_vehicle(a.vehicle.as_deref())?;
    let cycle = load_cycle(&a.cycle)?;
    let settings = match &a.settings {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read {}", p.display()))?;
            StrategySettings::from_toml(&text, &p.display().to_string())
                .map_err(anyhow::Error::msg)?
        }
        None => StrategySettings::default(),
    };
    let mut strat = strategy::build(&a.strategy, &settings).map_err(anyhow::Error::msg)?;
    if let Some(km) = a.trip_km {
        anyhow::ensure!(
            km.is_finite() && km > 0.0,
            "--trip-km must be a positive number of kilometres, got {km}"
        );
    }
    let opts = SimOptions {
        estimated_distance_m: a.trip_km.map(|km| km * 1e3),
        ..SimOptions::default()
    };
    let model = Model::new(vehicle);
    let run = sim::simulate(&model, &cycle, strat.as_mut(), &opts)
        .with_context(|| format!("simulating `{}` on `{}`", a.strategy, cycle.name))?;
    let m = &run.metrics;
    println!("cycle            {}", m.cycle);
    println!("strategy         {}", m.strategy);
    println!(
        "distance         {:.3} km in {:.0} s",
        m.distance_km, m.duration_s
    );
    println!(
        "fuel             {:.1} g  ({:.3} L/100 km)",
        m.fuel_g, m.fuel_l_per_100km
    );
    println!(
        "fuel corrected   {:.1} g  (s = {:.2})",
        m.fuel_corrected_g, m.s_correction
    );
    println!(
        "SoC final        {:.4}  (target ≥ {:.2})",
        m.soc_final, m.soc_target
    );
    if let Some(km) = m.charge_depleting_km {
        println!("SoC target at    {km:.2} km");
    }
    println!("battery loss     {:.1} kJ", m.battery_loss_kj);
    println!("Ah throughput    {:.2} Ah", m.ah_throughput);
    println!("engine starts    {}", m.engine_starts);
    println!("EV share         {:.1} % of distance", 100.0 * m.ev_share);
    println!("runtime          {:.4} s", m.runtime_s);
    if let Some(p) = &a.json {
        let text = serde_json::to_string_pretty(m)?;
        write_atomic(p, text.as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    if let Some(p) = &a.csv {
        write_atomic(p, trajectory_csv(&run.trajectory).as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Cycles { json } => cycles(json),
        Command::Vehicle { with_maps, vehicle } => {
            match (vehicle, with_maps) {
                (None, false) => print!("{DEFAULT_VEHICLE_TOML}"),
                (path, _) => {
                    let v = load_vehicle(path.as_deref())?;
                    let cfg: VehicleConfig = if with_maps {
                        v.config_with_maps()
                    } else {
                        v.config.clone()
                    };
                    print!("{}", cfg.to_toml());
                }
            }
            Ok(())
        }
        Command::Settings => {
            print!("{}", toml::to_string(&StrategySettings::default())?);
            Ok(())
        }
        Command::Simulate(a) => simulate(&a),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
