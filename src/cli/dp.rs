//! `emsbench dp`: the global optimum by dynamic programming.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::common::*;
use super::exit::{Exit2, Infeasible};
use super::progress;
use super::temperature::TemperatureArgs;
use emsbench::model::Model;
use emsbench::sim::trajectory_csv;
use emsbench::solver::{self, DpSettings, Problem};

/// Compute the global optimum by dynamic programming on the SoC grid.
///
/// State: SoC (grid over the vehicle's SoC window) and engine on/off (a start
/// costs fuel). The final constraint SoC_N ≥ SoC_final is handled exactly with a
/// boundary line; the forward pass re-optimises at the true state, and its fuel
/// is the one reported. Exits with status 2 when the problem is infeasible
/// (the JSON then carries `status` and the reason).
#[derive(clap::Args)]
pub struct Args {
    /// Cycle (as for `simulate`). Not with --problem.
    #[arg(long, value_name = "NAME|FILE", required_unless_present = "problem")]
    cycle: Option<String>,
    /// Solve an exported problem file instead of building one from a cycle.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["cycle", "vehicle"])]
    problem: Option<PathBuf>,
    /// Vehicle: a file or a library name (`emsbench vehicles`).
    #[arg(long, value_name = "FILE|NAME")]
    vehicle: Option<PathBuf>,
    /// SoC grid spacing (default 0.001 = 0.1 %, or the problem file's).
    #[arg(long)]
    soc_step: Option<f64>,
    /// Drop the engine on/off state: start fuel is then not part of the
    /// optimisation (it is still charged to the reported fuel).
    #[arg(long)]
    no_engine_state: bool,
    /// Largest allocation of the solve [GB] (default 8.6 GB = 8 GiB); a larger
    /// one is refused with its estimate before anything is allocated.
    #[arg(long, value_name = "GB")]
    max_memory: Option<f64>,
    /// Weighted objective: the price of battery loss, fuel + W·∫R·i² dt
    /// [g of fuel per kJ lost] (default 0: least fuel).
    #[arg(long, value_name = "G_PER_KJ", default_value_t = 0.0)]
    loss_weight: f64,
    /// Weighted objective: the price of charge throughput, + W·∫|i| dt
    /// [g of fuel per Ah] (default 0).
    #[arg(long, value_name = "G_PER_AH", default_value_t = 0.0)]
    wear_weight: f64,
    #[command(flatten)]
    tolerance: ToleranceArgs,
    #[command(flatten)]
    temperature: TemperatureArgs,
    /// Write the metrics and solver figures as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write the optimal trajectory (with the co-state `lambda` and its ECMS
    /// factor `s`) as CSV to FILE.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
}

pub fn exec(a: &Args) -> Result<()> {
    let started = std::time::Instant::now();
    let battery = battery_weights(a.loss_weight, a.wear_weight)?;
    let mut settings = DpSettings {
        soc_step: a.soc_step.unwrap_or(0.001),
        engine_state: !a.no_engine_state,
        max_memory_bytes: max_memory(a.max_memory)?,
        battery,
        tolerance: a.tolerance.get(None)?,
        temperature_step_k: a.temperature.step_k()?,
        ..DpSettings::default()
    };
    let bar;
    // The native path replays the optimum through the simulator for the full
    // trajectory (operating points) and the same metrics as every strategy.
    let (problem, sol, replay) = match (&a.problem, &a.cycle) {
        (Some(path), _) => {
            let text = emsbench::io::read_text(path, emsbench::limits::MAX_PROBLEM_BYTES)
                .with_context(|| format!("cannot read {}", path.display()))?;
            let mut p = Problem::from_json(&text, &path.display().to_string())?;
            if let Some(step) = a.soc_step {
                p.soc.step = step;
            }
            settings.soc_step = p.soc.step;
            a.temperature.apply_to_problem(&mut p, path)?;
            solver::dp::check(&p, &settings)?;
            bar = progress::steps_bar(p.steps.len(), "dp backward");
            let sol = solver::solve_problem(&p, &settings, &|done| bar.set_position(done as u64))?;
            (p, sol, None)
        }
        (None, Some(spec)) => {
            let mut model = Model::new(load_vehicle(a.vehicle.as_deref())?);
            a.temperature.apply(&mut model)?;
            check_soc_step(&model, settings.soc_step)?;
            if model.vehicle.engine.thermal.is_some() {
                eprintln!(
                    "{}",
                    match settings.temperature_step_k {
                        Some(step) => format!(
                            "note: this car has an engine thermal model: the engine temperature \
                             is a DP state (grid step {step} K); the lower bound is the warm \
                             engine's (it holds: a cold engine only burns more), so a cold \
                             start's bracket is wide"
                        ),
                        None => "note: --no-temperature-state: the DP optimises the warm map's \
                                 fuel and its path is replayed through the temperature; the \
                                 bracket runs from the warm engine's lower bound to the replayed \
                                 fuel"
                            .to_string(),
                    }
                );
            }
            let cycle = follow_cycle(&model, &load_cycle(spec)?)?;
            bar = progress::steps_bar(cycle.steps(), "dp backward");
            let progress = |done: usize| bar.set_position(done as u64);
            let (p, r) = solver::dp_on_cycle(&model, &cycle, &settings, &progress, started)?;
            (p, r.solution, r.run)
        }
        (None, None) => anyhow::bail!("give --cycle NAME|FILE or --problem FILE"),
    };
    bar.finish_and_clear();
    let r = solver::DpReport::new(
        &problem,
        &sol,
        replay.as_ref(),
        started.elapsed().as_secs_f64(),
    )
    .context("internal error: the DP's path does not match its problem")?;
    if let Some(p) = &a.json {
        write_json(p, &r)?;
    }
    if let (Some(p), Some(run)) = (&a.csv, &replay) {
        write_file(p, trajectory_csv(&run.trajectory).as_bytes())?;
    } else if let (Some(p), Some(_)) = (&a.csv, &a.problem) {
        anyhow::bail!(
            "--csv needs --cycle: a problem file has no operating points to write ({})",
            p.display()
        );
    }
    let f = opt;
    println!("cycle            {}", r.cycle);
    println!("status           {}", r.status);
    if let Some(reason) = &r.reason {
        println!("reason           {reason}");
    }
    if r.is_optimal() {
        println!("distance         {} km", f(r.distance_km, 3));
        println!(
            "fuel             {} g  ({} L/100 km; forward pass; grid cost-to-go {:.2} g)",
            f(r.fuel_g, 2),
            f(r.fuel_l_per_100km, 3),
            sol.cost_to_go_g
        );
        println!(
            "SoC final        {}  (target ≥ {:.2})",
            f(r.soc_final, 4),
            r.soc_target
        );
        println!("battery loss     {} kJ", f(r.battery_loss_kj, 1));
        println!(
            "engine starts    {}",
            r.engine_starts.map_or("—".into(), |n| n.to_string())
        );
        println!(
            "EV share         {} % of distance",
            f(r.ev_share.map(|x| 100.0 * x), 1)
        );
    }
    match (r.lower_bound_g, &r.lower_bound_note) {
        (Some(l), _) => println!(
            "bracket          optimum ≥ {l:.2} g (proven lower bound): the path is at most {} g ({} %) above it",
            f(r.bracket_g, 2),
            f(r.bracket_pct, 3)
        ),
        (None, Some(why)) => println!("bracket          no lower bound: {why}"),
        (None, None) => {}
    }
    if r.refinements > 0 || r.tolerance_pct.is_some() {
        println!(
            "refinement       {} pass(es) from step {}{}{}",
            r.refinements,
            r.soc_step_base,
            r.band_half_width.map_or(String::new(), |w| format!(
                ", path's grid step {:.3e} in a band of ±{w:.4} SoC",
                r.soc_step
            )),
            match (r.tolerance_pct, r.tolerance_g) {
                (Some(p), Some(g)) => format!(
                    "; tolerance {p} % or {g} g: {}",
                    if r.certified { "met" } else { "NOT met" }
                ),
                _ => String::new(),
            }
        );
    }
    println!(
        "grid             {} SoC points{} × {} engine states, step {}",
        r.soc_points,
        match (r.temperature_points, r.temperature_step_k) {
            (Some(n), Some(dt)) => format!(" × {n} engine temperatures ({dt:.2} K apart)"),
            (Some(n), None) => format!(" × {n} engine temperature"),
            _ => String::new(),
        },
        r.engine_states,
        r.soc_step
    );
    println!(
        "evaluations      {:.3e} in {:.3} s backward = {:.3e} /s; forward {:.3} s",
        r.evaluations as f64, r.backward_s, r.evaluations_per_s, r.forward_s
    );
    if let Some(mb) = r.peak_memory_mb {
        println!(
            "peak memory      {mb:.0} MB ({} bytes per state and stage)",
            r.state_bytes
        );
    }
    if !r.is_optimal() {
        return Err(Infeasible.into());
    }
    warn_bracket(&sol);
    if r.tolerance_pct.is_some() && !r.certified {
        return Err(Exit2(format!(
            "the bracket ({} g, {} %) is still beyond the tolerance after {} refinement(s): what is \
             left is the lower bound's relaxation ({}), not the grid; the path is the best found",
            f(r.bracket_g, 2),
            f(r.bracket_pct, 3),
            r.refinements,
            "the window or the engine's discrete choices bind"
        ))
        .into());
    }
    Ok(())
}
