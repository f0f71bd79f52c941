//! `emsbench convex`: the convex cross-check on a fixed engine schedule.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::common::*;
use super::exit::Exit2;
use emsbench::convex::socp::FuelModel;
use emsbench::model::Model;
use emsbench::sim::{self, trajectory_csv, SimOptions};
use emsbench::solver::{self, DpSettings, DpStatus, Problem};
use emsbench::strategy;

/// The convex cross-check: the continuous power split on a fixed engine
/// on/off schedule (the DP's by default) as a second-order cone programme
/// (clarabel).
///
/// Per step the candidates of the scheduled engine state give (battery power,
/// fuel) pairs; their lower convex hull (piecewise linear, or a convex
/// quadratic fitted to it with faer: --fuel-model) is the step's fuel model.
/// The battery loss is a cone, tight at the optimum (`relaxation_gap` at the
/// solver's point; the solution is then polished to the tight point). The
/// solution is evaluated on the true model by following its SoC path with
/// the candidates, so `fuel_g` compares with the DP's. The component maps'
/// convex quadratic fits (engine, rear motor, ISG) at the schedule's speeds
/// are reported with their errors. Exits with status 2 when the programme is
/// infeasible.
#[derive(clap::Args)]
pub struct Args {
    /// Cycle (as for `simulate`).
    #[arg(long, value_name = "NAME|FILE")]
    cycle: String,
    /// Vehicle: a file or a library name (`emsbench vehicles`).
    #[arg(long, value_name = "FILE|NAME")]
    vehicle: Option<PathBuf>,
    /// SoC grid spacing of the DP (the schedule, and the figure compared with).
    #[arg(long, default_value_t = 0.001)]
    soc_step: f64,
    /// Largest allocation of the DP solve [GB] (default 8.6 GB = 8 GiB).
    #[arg(long, value_name = "GB")]
    max_memory: Option<f64>,
    /// Engine on/off schedule: `dp`, or a causal strategy's run (rule-cdcs,
    /// ecms-blended, ecms-cdcs, aecms).
    #[arg(long, default_value = "dp", value_name = "dp|STRATEGY")]
    schedule: String,
    /// Strategy settings (TOML) for a strategy's schedule.
    #[arg(long, value_name = "FILE")]
    settings: Option<PathBuf>,
    /// Per-step fuel model: the candidates' lower convex hull (exact), or a
    /// convex quadratic fitted to it.
    #[arg(long, default_value = "hull", value_name = "hull|quadratic",
          value_parser = |s: &str| s.parse::<FuelModel>())]
    fuel_model: FuelModel,
    /// Write the figures as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write the true-model trajectory of the solution as CSV to FILE.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
}

pub fn exec(a: &Args) -> Result<()> {
    use emsbench::convex::{cross_check, CrossCheck, Schedule};
    anyhow::ensure!(
        a.schedule == "dp"
            || (strategy::NAMES.contains(&a.schedule.as_str()) && a.schedule != "ecms-const"),
        "--schedule must be dp, rule-cdcs, ecms-blended, ecms-cdcs or aecms, got `{}`",
        a.schedule
    );
    let model = Model::new(load_vehicle(a.vehicle.as_deref())?);
    check_soc_step(&model, a.soc_step)?;
    let cycle = follow_cycle(&model, &load_cycle(&a.cycle)?)?;
    let settings = load_settings(a.settings.as_deref())?;
    let tables = model.tables_within(&cycle, max_memory(a.max_memory)?)?;
    let p = Problem::from_tables(&model, &cycle, &tables, a.soc_step);
    let dp_settings = DpSettings {
        soc_step: a.soc_step,
        max_memory_bytes: max_memory(a.max_memory)?,
        ..DpSettings::default()
    };
    let dp = solver::solve_dp(&p, &dp_settings, &|_| {})?;
    if let DpStatus::Infeasible { step, reason, .. } = &dp.status {
        return Err(Exit2(format!("the DP is infeasible at step {step}: {reason}")).into());
    }
    let schedule = if a.schedule == "dp" {
        Schedule::from_dp(&dp, &tables).map_err(anyhow::Error::msg)?
    } else {
        let mut strat =
            strategy::build(&a.schedule, &settings, None).map_err(anyhow::Error::msg)?;
        let run = sim::simulate_tables(
            &model,
            &cycle,
            &tables,
            strat.as_mut(),
            &SimOptions::default(),
            std::time::Instant::now(),
        )
        .with_context(|| format!("simulating `{}` on `{}`", a.schedule, cycle.name()))?;
        Schedule::from_run(
            &a.schedule,
            &run.trajectory,
            run.metrics.fuel_corrected_g,
            &tables,
        )
        .map_err(anyhow::Error::msg)?
    };
    let (cc, _sol, run) = cross_check(&model, &cycle, &tables, &schedule, a.fuel_model)
        .map_err(|e| anyhow::anyhow!("convex cross-check on `{}`: {e}", cycle.name()))?;
    // The gap where the DP burns fuel at all (else the DP's fuel is the figure).
    let gap = (dp.fuel_g > 0.0).then(|| 100.0 * (cc.fuel_corrected_g - dp.fuel_g) / dp.fuel_g);
    println!("cycle            {}", cycle.name());
    println!(
        "schedule         {} ({:.2} g), fuel model {}",
        cc.schedule,
        cc.schedule_fuel_g,
        cc.fuel_model.as_str()
    );
    println!(
        "status           {} (clarabel: {})",
        cc.status.as_str(),
        cc.solver_status
    );
    println!(
        "fuel (true)      {:.2} g, corrected {:.2} g  (DP {:.2} g{})",
        cc.fuel_g,
        cc.fuel_corrected_g,
        dp.fuel_g,
        gap.map_or(String::new(), |g| format!(": {g:+.3} %"))
    );
    println!(
        "objective        {:.2} g  (the convex model's fuel, starts included)",
        cc.objective_g
    );
    println!(
        "SoC final        {:.4}  (true model; tracks the programme's path within {:.1e})",
        cc.soc_final, cc.soc_tracking_max
    );
    println!(
        "relaxation gap   {:.2e}  (largest slack of the loss cone at the solver's point, relative to the step's loss)",
        cc.relaxation_gap
    );
    println!(
        "polished         SoC moved by {:.1e}, bounds violated by {:.1e}",
        cc.polish_soc_shift, cc.polish_violation
    );
    println!(
        "hull fit         max {:.4} g, RMS {:.5} g per step  (quadratic vs hull vertices)",
        cc.fit_max_abs_g, cc.fit_rms_g
    );
    let fits = cc.component_fits.iter().flat_map(|c| {
        [
            ("engine", c.engine),
            ("rear motor", c.motor),
            ("ISG", c.isg),
        ]
    });
    for (name, e) in fits {
        println!(
            "{name:<16} {} fits: max {:.1} W ({:.2} %), RMS {:.1} W{}",
            e.fits,
            e.max_abs_w,
            100.0 * e.max_rel,
            e.rms_w,
            if e.convexified > 0 {
                format!(", {} made linear", e.convexified)
            } else {
                String::new()
            }
        );
    }
    println!(
        "solve            {:.3} s, {} iterations",
        cc.solve_s, cc.iterations
    );
    if let Some(path) = &a.json {
        #[derive(serde::Serialize)]
        struct Out<'a> {
            cycle: &'a str,
            dp_fuel_g: f64,
            gap_pct: Option<f64>,
            #[serde(flatten)]
            check: &'a CrossCheck,
        }
        let out = Out {
            cycle: cycle.name(),
            dp_fuel_g: dp.fuel_g,
            gap_pct: gap,
            check: &cc,
        };
        write_json(path, &out)?;
    }
    if let Some(path) = &a.csv {
        write_file(path, trajectory_csv(&run.trajectory).as_bytes())?;
    }
    match cc.status {
        emsbench::convex::socp::ConvexStatus::Solved => Ok(()),
        emsbench::convex::socp::ConvexStatus::Infeasible => Err(Exit2(format!(
            "the convex programme is infeasible on the {} schedule (it cannot meet the SoC target or window)",
            cc.schedule
        ))
        .into()),
        emsbench::convex::socp::ConvexStatus::NumericalError => Err(Exit2(format!(
            "clarabel ended without a solution ({}) on the {} schedule: the figures above are not an optimum",
            cc.solver_status, cc.schedule
        ))
        .into()),
    }
}
