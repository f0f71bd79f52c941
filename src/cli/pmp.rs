//! `emsbench pmp`: the optimal co-state by Pontryagin shooting.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::common::*;
use super::exit::Exit2;
use emsbench::model::Model;
use emsbench::sim::{trajectory_csv, SimOptions};
use emsbench::solver::{self, PmpSettings, PmpStatus};

/// Find the optimal co-state by Pontryagin shooting (constant co-state by
/// default) and run its solution.
///
/// Per step the Hamiltonian (fuel + start fuel + s·P_chem/Q_lhv, plus the
/// engine-state co-state) is minimised over the same candidate table as every
/// other strategy; s0 is bracketed and refined (Illinois regula falsi) until
/// SoC_N meets the target. Where SoC_N(s0) jumps over the target (tied engine
/// phases, as on repeated cycles), the paths of the two ends are spliced and
/// trimmed per step until SoC_N lands. Status: optimal (SoC_N within 1e-4, or 1 Wh of charge where that is more, above
/// the target), inactive (s0 = 0 already ends above the target: the trip is
/// within the electric range); state_constrained (the path rides a SoC limit,
/// where a constant co-state is not the optimum), unreachable, target_missed
/// (SoC_N ends further above the target) and iteration_limit exit with status 2
/// after writing the files.
#[derive(clap::Args)]
pub struct Args {
    /// Cycle (as for `simulate`).
    #[arg(long, value_name = "NAME|FILE")]
    cycle: String,
    /// Vehicle: a file or a library name (`emsbench vehicles`).
    #[arg(long, value_name = "FILE|NAME")]
    vehicle: Option<PathBuf>,
    /// Integrate the SoC-dependent co-state (λ̇ = −∂H/∂SoC) instead of a constant one.
    #[arg(long)]
    dynamic_costate: bool,
    /// Book the start fuel myopically (no engine-state co-state): the pure
    /// Hamiltonian policy that `ecms-const --s s0` reproduces without its heuristics.
    #[arg(long)]
    no_engine_costate: bool,
    /// Weighted Hamiltonian: the price of battery loss [g of fuel per kJ lost]
    /// (default 0: least fuel).
    #[arg(long, value_name = "G_PER_KJ", default_value_t = 0.0)]
    loss_weight: f64,
    /// Weighted Hamiltonian: the price of charge throughput [g of fuel per Ah].
    #[arg(long, value_name = "G_PER_AH", default_value_t = 0.0)]
    wear_weight: f64,
    /// Write the metrics and shooting figures as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write the trajectory (with s and λ) as CSV to FILE.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
}

pub fn exec(a: &Args) -> Result<()> {
    let model = Model::new(load_vehicle(a.vehicle.as_deref())?);
    let cycle = follow_cycle(&model, &load_cycle(&a.cycle)?)?;
    let tables = model.tables(&cycle)?;
    let battery = battery_weights(a.loss_weight, a.wear_weight)?;
    let settings = PmpSettings {
        dynamic_costate: a.dynamic_costate,
        engine_costate: !a.no_engine_costate,
        battery,
        ..PmpSettings::default()
    };
    let sol = solver::shoot_pmp(&model, &cycle, &tables, &settings, &SimOptions::default())
        .with_context(|| format!("PMP shooting on `{}`", cycle.name()))?;
    let m = &sol.run.metrics;
    let out = solver::PmpReport::new(&sol, &settings);
    if let Some(p) = &a.json {
        write_json(p, &out)?;
    }
    if let Some(p) = &a.csv {
        write_file(p, trajectory_csv(&sol.run.trajectory).as_bytes())?;
    }
    println!("cycle            {}", m.cycle);
    println!("status           {}", sol.status.as_str());
    println!(
        "s0               {:.5}  (λ0 = {:.1} g per unit SoC)",
        sol.s0, sol.lambda0
    );
    println!(
        "iterations       {} simulations in {:.3} s{}",
        sol.iterations,
        sol.solve_s,
        sol.switch_step
            .map_or(String::new(), |k| format!(" (paths spliced at step {k})"))
    );
    if !sol.arcs.is_empty() {
        println!(
            "arcs             {} (the battery meets its SoC window: a co-state per arc)",
            sol.arcs.len()
        );
        for arc in &sol.arcs {
            println!(
                "  steps {:>6} … {:<6} s0 {:.5}  ends {}",
                arc.start_step,
                arc.end_step,
                arc.s0,
                match arc.ends_at {
                    Some(l) => format!(
                        "on the {} limit (SoC {:.4}){}",
                        match l {
                            solver::pmp::Limit::Lower => "lower",
                            solver::pmp::Limit::Upper => "upper",
                        },
                        arc.soc_end,
                        if arc.boundary { ", held on it" } else { "" }
                    ),
                    None => format!("at the target (SoC {:.4})", arc.soc_end),
                }
            );
        }
    }
    println!(
        "fuel             {:.2} g  ({:.3} L/100 km), corrected {:.2} g",
        m.fuel_g, m.fuel_l_per_100km, m.fuel_corrected_g
    );
    println!(
        "SoC final        {:.4}  (target ≥ {:.2})",
        m.soc_final, m.soc_target
    );
    println!("battery loss     {:.1} kJ", m.battery_loss_kj);
    println!("engine starts    {}", m.engine_starts);
    match sol.status {
        PmpStatus::Optimal | PmpStatus::Inactive => Ok(()),
        PmpStatus::Unreachable { soc_final } => {
            Err(Exit2(format!("no s0 up to {} reaches the SoC target {:.3}: at that s0 the trip ends at {soc_final:.4}",
                settings.s_max, m.soc_target)).into())
        }
        PmpStatus::TargetMissed { residual } => {
            Err(Exit2(format!("the shooting converged on s0 = {:.6}, but SoC_N ends {residual:.5} above the \
                 target (tolerance {:.0e}): the result is not the optimum; compare with `emsbench dp`",
                sol.s0, sol.soc_tolerance)).into())
        }
        PmpStatus::StateConstrained { steps } => {
            Err(Exit2(format!("the path rides a SoC limit for {steps} steps, where the co-state of the \
                 state-constrained problem jumps: this constant-co-state result is not the \
                 optimum; compare with `emsbench dp`")).into())
        }
        PmpStatus::IterationLimit => {
            Err(Exit2(format!("the shooting used its {} simulations before SoC_N met the target \
                 (SoC_N − target = {:+.5}): the result is not the optimum",
                settings.max_iterations, sol.soc_residual)).into())
        }
    }
}
