//! `emsbench simulate`: one strategy over one cycle.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::common::*;
use emsbench::model::Model;
use emsbench::sim::{self, trajectory_csv, SimOptions};
use emsbench::solver::{self, PmpSettings};
use emsbench::strategy;

/// Run a causal strategy over a cycle and print its metrics.
#[derive(clap::Args)]
pub struct Args {
    /// A built-in cycle or trip (see `emsbench cycles`), a CSV file with
    /// `time_s,speed_mps[,grade]`, `time_s,speed_kmh[,grade]` or FASTSim's
    /// `time_seconds,speed_meters_per_second,grade`, or a composition such as
    /// `udds+hwfet` or `nedc*8`.
    #[arg(long, value_name = "NAME|FILE")]
    cycle: String,
    /// Strategy: rule-cdcs, ecms-blended, ecms-cdcs, ecms-const (needs --s), aecms,
    /// ecms-battery (blended ECMS pricing battery loss: [ecms]
    /// battery_loss_g_per_kj), fastsim-rgwdb (FASTSim 3's own controller, on a
    /// vehicle imported with `--kind fastsim`), or pmp (the Pontryagin solution
    /// found by shooting, run as a trajectory).
    #[arg(long, default_value = "rule-cdcs")]
    strategy: String,
    /// Equivalence factor of `ecms-const`.
    #[arg(long, value_name = "VALUE")]
    s: Option<f64>,
    /// Vehicle: a file (TOML; `emsbench vehicle` prints the default) or a library name.
    #[arg(long, value_name = "FILE|NAME")]
    vehicle: Option<PathBuf>,
    /// Strategy settings file (TOML; `emsbench settings` prints the default).
    #[arg(long, value_name = "FILE")]
    settings: Option<PathBuf>,
    /// Trip-distance estimate given to the strategy [km] (default: the cycle's own).
    #[arg(long, value_name = "KM")]
    trip_km: Option<f64>,
    /// The engine's temperature at the start [K] for a vehicle with an
    /// `[engine.thermal]` model (default: the file's `temp_start_k`; 363 is a
    /// hot start). Refused for a vehicle without one.
    #[arg(long, value_name = "K")]
    engine_temp_start: Option<f64>,
    /// The SoC at the start (default: the vehicle's `battery.soc_init`), within
    /// the battery's window; the target stays `battery.soc_final`. Against
    /// FASTSim: its balanced start SoC.
    #[arg(long, value_name = "SOC")]
    soc_init: Option<f64>,
    /// Write the metrics as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write the trajectory as CSV to FILE.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
}

pub fn exec(a: &Args) -> Result<()> {
    let vehicle = load_vehicle(a.vehicle.as_deref())?;
    let cycle = load_cycle(&a.cycle)?;
    let settings = load_settings(a.settings.as_deref())?;
    if let Some(km) = a.trip_km {
        anyhow::ensure!(
            km.is_finite() && km > 0.0 && km <= 1e6,
            "--trip-km must be a positive number of kilometres up to 1e6, got {km}"
        );
    }
    anyhow::ensure!(
        a.s.is_none() || a.strategy == "ecms-const",
        "--s is the factor of ecms-const; `{}` takes its factors from --settings",
        a.strategy
    );
    if let Some(t) = a.engine_temp_start {
        anyhow::ensure!(
            vehicle.engine.thermal.is_some(),
            "--engine-temp-start needs a vehicle with an [engine.thermal] model; `{}` has none (its engine is warm throughout)",
            vehicle.config.name
        );
        anyhow::ensure!(
            t.is_finite() && (150.0..=1000.0).contains(&t),
            "--engine-temp-start is a temperature in kelvin between 150 and 1000, got {t}"
        );
    }
    if let Some(soc) = a.soc_init {
        let b = &vehicle.config.battery;
        anyhow::ensure!(
            soc.is_finite() && (b.soc_min..=b.soc_max).contains(&soc),
            "--soc-init must lie in the battery's window {} … {}, got {soc}",
            b.soc_min,
            b.soc_max
        );
    }
    let opts = SimOptions {
        estimated_distance_m: a.trip_km.map(|km| km * 1e3),
        engine_temp_start_k: a.engine_temp_start,
        soc_init: a.soc_init,
        ..SimOptions::default()
    };
    let model = Model::new(vehicle);
    let cycle = model.follow(&cycle)?;
    let run = if a.strategy == "pmp" {
        let tables = model.tables(&cycle)?;
        let sol = solver::shoot_pmp(&model, &cycle, &tables, &PmpSettings::default(), &opts)
            .with_context(|| format!("PMP shooting on `{}`", cycle.name()))?;
        println!(
            "pmp              s0 = {:.4}, status {}, {} iterations",
            sol.s0,
            sol.status.as_str(),
            sol.iterations
        );
        sol.run
    } else {
        let mut strat = strategy::build(&a.strategy, &settings, a.s).map_err(anyhow::Error::msg)?;
        sim::simulate(&model, &cycle, strat.as_mut(), &opts)
            .with_context(|| format!("simulating `{}` on `{}`", a.strategy, cycle.name()))?
    };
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
    if let Some(t) = &m.trace_miss {
        println!(
            "trace missed     {:.3} km short of {:.3} km ({} steps from t = {:.0} s, up to {:.1} km/h below the trace)",
            t.distance_deficit_km,
            t.target_distance_km,
            t.steps_missed,
            t.first_missed_time_s,
            t.max_speed_shortfall_kmh
        );
    }
    println!("runtime          {:.4} s", m.runtime_s);
    if let Some(p) = &a.json {
        write_json(p, m)?;
    }
    if let Some(p) = &a.csv {
        write_file(p, trajectory_csv(&run.trajectory).as_bytes())?;
    }
    Ok(())
}
