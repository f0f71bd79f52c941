//! `emsbench pareto`: the DP's fuel-against-battery front and every strategy's distance to it.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::common::*;
use emsbench::model::Model;
use emsbench::solver::{self, DpSettings};

/// Fuel against battery use: the DP's Pareto front over a sweep of battery
/// weights, and every strategy's distance to it.
///
/// Each weight w solves min fuel + w·B on the same candidate tables, B the
/// battery's internal loss ∫R·i² dt [kJ] (--objective loss, w in g/kJ) or
/// its charge throughput ∫|i| dt [Ah] (--objective wear, w in g/Ah). Each
/// strategy's point is measured against the front: its fuel minus the
/// front's at its own B, and its B minus the front's at its own fuel.
/// Writes pareto.json, pareto.csv and pareto.png into --out.
#[derive(clap::Args)]
pub struct Args {
    /// Cycle (as for `simulate`).
    #[arg(long, value_name = "NAME|FILE")]
    cycle: String,
    /// Vehicle: a file or a library name (`emsbench vehicles`).
    #[arg(long, value_name = "FILE|NAME")]
    vehicle: Option<PathBuf>,
    /// What fuel is traded against: loss (∫R·i² dt) or wear (∫|i| dt).
    #[arg(long, default_value = "loss", value_name = "loss|wear",
          value_parser = |s: &str| s.parse::<emsbench::analysis::Objective>())]
    objective: emsbench::analysis::Objective,
    /// Weights of the sweep, comma-separated (g/kJ for loss, g/Ah for wear;
    /// default 0,0.02,0.05,0.1,0.2,0.5,1,2 g/kJ or 0,0.2,0.5,1,2,5,10,20 g/Ah).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    weights: Option<Vec<f64>>,
    /// Strategies placed beside the front, comma-separated.
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        default_value = "pmp,ecms-blended,ecms-cdcs,aecms,ecms-battery,rule-cdcs"
    )]
    strategies: Vec<String>,
    /// Strategy settings file (ecms.battery_loss_g_per_kj prices ecms-battery's loss).
    #[arg(long, value_name = "FILE")]
    settings: Option<PathBuf>,
    /// DP grid spacing.
    #[arg(long, default_value_t = 0.001)]
    soc_step: f64,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "results/pareto")]
    out: PathBuf,
}

pub fn exec(a: &Args) -> Result<()> {
    use emsbench::analysis::Objective;
    let model = Model::new(load_vehicle(a.vehicle.as_deref())?);
    check_soc_step(&model, a.soc_step)?;
    let cycle = load_cycle(&a.cycle)?;
    let settings = load_settings(a.settings.as_deref())?;
    let registry = emsbench::run::Registry::builtin();
    registry
        .check(&a.strategies)
        .map_err(|e| anyhow::anyhow!("--strategies: {e}"))?;
    anyhow::ensure!(
        !a.strategies.iter().any(|s| s == "dp"),
        "--strategies: the DP is the front; list the strategies to place beside it"
    );
    let weights = a
        .weights
        .clone()
        .unwrap_or_else(|| a.objective.default_weights());
    let dp = DpSettings {
        soc_step: a.soc_step,
        ..DpSettings::default()
    };
    let b = &model.vehicle.config.battery;
    solver::dp::check_memory_for(&a.cycle, cycle.steps(), b.soc_max - b.soc_min, &dp)?;
    let tables = model.tables(&cycle)?;
    let p = emsbench::analysis::pareto(
        &model,
        &cycle,
        &tables,
        a.objective,
        &weights,
        &a.strategies,
        &settings,
        &dp,
    )?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    write_json(&a.out.join("pareto.json"), &p)?;
    write_file(&a.out.join("pareto.csv"), p.to_csv().as_bytes())?;
    let unit = match a.objective {
        Objective::Loss => "kJ",
        Objective::Wear => "Ah",
    };
    emsbench::analysis::pareto_chart(&p, &a.out.join("pareto.png"))?;
    println!(
        "{} on {}: the DP's front, fuel against {:?}",
        p.vehicle, p.cycle, a.objective
    );
    println!(
        "{:>10} {:>12} {:>10} {:>10} {:>8}",
        format!("w {}", a.objective.unit()),
        "fuel corr g",
        "loss kJ",
        "Ah",
        "SoC_N"
    );
    for q in &p.front {
        println!(
            "{:>10} {:>12.2} {:>10.1} {:>10.2} {:>8.4}",
            q.weight, q.fuel_corrected_g, q.battery_loss_kj, q.ah_throughput, q.soc_final
        );
    }
    println!(
        "{:<14} {:>12} {:>10} {:>10} {:>16} {:>16}",
        "strategy",
        "fuel corr g",
        "loss kJ",
        "Ah",
        "fuel above g",
        format!("{unit} above")
    );
    let g = opt;
    for s in &p.strategies {
        println!(
            "{:<14} {:>12} {:>10} {:>10} {:>16} {:>16}{}",
            s.strategy,
            g(s.fuel_corrected_g, 2),
            g(s.battery_loss_kj, 1),
            g(s.ah_throughput, 2),
            g(s.fuel_above_front_g, 2),
            g(s.battery_above_front, 2),
            s.message
                .as_deref()
                .map_or(String::new(), |m| format!("  ({m})"))
        );
    }
    println!("→ {}", a.out.join("pareto.png").display());
    Ok(())
}
