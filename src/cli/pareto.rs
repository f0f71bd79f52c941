//! `emsbench pareto`: the DP's fuel-against-battery front and every strategy's distance to it.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::common::*;
use super::exit::Exit2;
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
///
/// The w = 0 point (least fuel) carries the DP's proven lower bound and its
/// bracket; --tolerance refines it until the bracket is within the
/// tolerance. A weighted point minimises fuel + w·B, which the bound does
/// not cover: it is solved on the uniform grid and says so.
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
    #[command(flatten)]
    tolerance: ToleranceArgs,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "results/pareto")]
    out: PathBuf,
}

pub fn exec(a: &Args) -> Result<()> {
    use emsbench::analysis::Objective;
    let model = Model::new(load_vehicle(a.vehicle.as_deref())?);
    check_soc_step(&model, a.soc_step)?;
    let cycle = follow_cycle(&model, &load_cycle(&a.cycle)?)?;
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
        tolerance: a.tolerance.get(None)?,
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
        "{:>10} {:>12} {:>10} {:>10} {:>8} {:>12} {:>10}",
        format!("w {}", a.objective.unit()),
        "fuel corr g",
        "loss kJ",
        "Ah",
        "SoC_N",
        "lower bnd g",
        "bracket g"
    );
    for q in &p.front {
        println!(
            "{:>10} {:>12.2} {:>10.1} {:>10.2} {:>8.4} {:>12} {:>10}",
            q.weight,
            q.fuel_corrected_g,
            q.battery_loss_kj,
            q.ah_throughput,
            q.soc_final,
            opt(q.lower_bound_g, 2),
            opt(q.bracket_g, 2)
        );
    }
    if p.front.iter().any(|q| q.weight > 0.0) {
        println!("(a weighted point has no lower bound: it minimises fuel + w·B, not fuel)");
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
    // Nothing burns less than the least fuel's proven bound: a strategy below
    // it is a defect of the suite (as in `emsbench run`).
    let bound = p
        .front
        .iter()
        .find(|q| q.weight == 0.0)
        .and_then(|q| q.lower_bound_g);
    let below: Vec<&str> = p
        .strategies
        .iter()
        .filter(|s| matches!((s.fuel_corrected_g, bound), (Some(f), Some(l)) if f < l))
        .map(|s| s.strategy.as_str())
        .collect();
    for s in &below {
        eprintln!(
            "DEFECT: {s} burns less than the DP's proven lower bound ({} g): a bug of the suite",
            opt(bound, 2)
        );
    }
    if !below.is_empty() {
        return Err(Exit2(format!(
            "{} strategy(ies) below the lower bound",
            below.len()
        ))
        .into());
    }
    // With a tolerance the least-fuel point is certified, or the exit says why not.
    if dp.tolerance.is_some() {
        if let Some(q) = p.front.iter().find(|q| q.weight == 0.0 && !q.certified) {
            return Err(Exit2(format!(
                "the w = 0 point's bracket ({} g, {} %) is still beyond the tolerance after {} \
                 refinement(s){}",
                opt(q.bracket_g, 2),
                opt(q.bracket_pct, 3),
                q.refinements,
                q.lower_bound_note
                    .as_deref()
                    .map_or(String::new(), |n| format!(": {n}"))
            ))
            .into());
        }
    }
    Ok(())
}
