//! A strategy of one's own in a run: a thermostat controller, registered beside
//! the suite's methods, run with the DP and blended ECMS on the same candidate
//! tables, and written with its report as `emsbench run` writes one.
//!
//! ```sh
//! cargo run --release --example user_strategy                  # trip7 and us06*3 → results/user-strategy/<stamp>/
//! cargo run --release --example user_strategy -- DIR           # into DIR (new or empty)
//! cargo run --release --example user_strategy -- --quick DIR   # trip7 alone, a coarser DP grid (CI)
//! ```

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::{Instant, SystemTime};

use emsbench::model::{Mode, Model};
use emsbench::results::{self, RunMeta, TrajectoryFormat};
use emsbench::run::{self, Registry, RunSpec};
use emsbench::sim::{least_fuel_feasible, StepContext, Strategy, TripInfo};
use emsbench::strategy::StrategySettings;
use emsbench::vehicle::Vehicle;

/// Electric driving until SoC falls to `on_above` over the target, then the
/// engine on, charging at about `charge_w`, until SoC is `off_above` over it:
/// the simplest charge-sustaining rule there is.
struct Thermostat {
    on_above: f64,
    off_above: f64,
    charge_w: f64,
    soc_target: f64,
    charging: bool,
}

impl Default for Thermostat {
    fn default() -> Self {
        Thermostat {
            on_above: 0.01,
            off_above: 0.05,
            charge_w: 8000.0,
            soc_target: 0.0,
            charging: false,
        }
    }
}

impl Strategy for Thermostat {
    fn name(&self) -> &str {
        "thermostat"
    }

    fn reset(&mut self, trip: &TripInfo) {
        self.soc_target = trip.soc_final;
        self.charging = false;
    }

    fn decide(&mut self, ctx: &StepContext) -> Option<usize> {
        if ctx.soc <= self.soc_target + self.on_above {
            self.charging = true;
        } else if ctx.soc >= self.soc_target + self.off_above {
            self.charging = false;
        }
        let t = ctx.table;
        let feasible = |&i: &usize| ctx.battery(i).is_ok();
        let least_fuel = |a: &usize, b: &usize| {
            ctx.fuel_with_start_g(*a)
                .total_cmp(&ctx.fuel_with_start_g(*b))
        };
        let choice = match (t.mode, self.charging) {
            // Braking and standing still: the least fuel (regeneration, engine off).
            (Mode::Braking | Mode::Standstill, _) => None,
            // Charging: the engine on, the battery power nearest −charge_w.
            (Mode::Traction, true) => (0..t.len())
                .filter(|&i| t.engine_on[i])
                .filter(feasible)
                .min_by(|&a, &b| {
                    let off = |i: usize| (t.power_w[i] + self.charge_w).abs();
                    off(a).total_cmp(&off(b)).then(least_fuel(&a, &b))
                }),
            // Otherwise electric, where the motor can drive alone.
            (Mode::Traction, false) => (0..t.len())
                .filter(|&i| !t.engine_on[i])
                .filter(feasible)
                .min_by(least_fuel),
        };
        // Where the rule has no candidate (the motor cannot drive alone, the
        // engine cannot charge), the least fuel the battery allows.
        choice.or_else(|| least_fuel_feasible(ctx))
    }
}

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
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|a| a == "--quick");
    let stamp = results::utc_stamp(SystemTime::now());
    let dir = match args.iter().find(|a| !a.starts_with("--")) {
        Some(d) => PathBuf::from(d),
        None => results::new_run_dir(&PathBuf::from("results/user-strategy"), &stamp),
    };

    let mut registry = Registry::builtin();
    registry.register("thermostat", |_settings: &StrategySettings| {
        Ok(Box::new(Thermostat::default()) as _)
    })?;
    let cycles: &[&str] = if quick {
        &["trip7"]
    } else {
        &["trip7", "us06*3"]
    };
    let spec = RunSpec {
        cycles: cycles.iter().map(|c| c.to_string()).collect(),
        strategies: ["dp", "thermostat", "ecms-blended"]
            .map(String::from)
            .to_vec(),
        soc_step: if quick { 0.002 } else { 0.001 },
        temperature_step_k: Some(emsbench::solver::dp::TEMP_STEP_K),
        tolerance: Some(emsbench::solver::Tolerance::RUN),
        settings: StrategySettings::default(),
        estimate_errors_pct: Vec::new(),
        convex: false,
        max_memory_bytes: emsbench::limits::DEFAULT_MAX_MEMORY_BYTES,
        registry,
        sweep: None,
        pareto: Vec::new(),
    };
    let model = Model::new(Vehicle::builtin());

    results::prepare_dir(&dir)?;
    let started = Instant::now();
    let stop = AtomicBool::new(false);
    // Each trajectory is written as its case finishes (from worker threads).
    let on_case = |c: &run::Case| {
        if let Err(e) = results::write_trajectory_as(&dir, c, TrajectoryFormat::Gzip) {
            eprintln!("{e}");
        }
    };
    let output = run::run(&model, &spec, &stop, &on_case, &|_| {});
    let meta = RunMeta {
        run_id: dir
            .file_name()
            .map_or("user-strategy".into(), |n| n.to_string_lossy().into_owned()),
        started_utc: stamp,
        command: std::env::args().collect(),
        cases_wall_s: started.elapsed().as_secs_f64(),
        wall_s: started.elapsed().as_secs_f64(),
        interrupted: false,
        experiments: false,
    };
    results::write_results(&dir, &model, &spec, &output, &meta)?;

    println!(
        "{:<10} {:<13} {:>10} {:>9} {:>8}",
        "cycle", "strategy", "fuel [g]", "SoC end", "gap"
    );
    for r in output.cases.iter().map(|c| &c.row) {
        let gap = r.gap_pct.map_or("—".into(), |g| format!("{g:+.2} %"));
        match r.fuel_corrected_g.zip(r.soc_final) {
            Some((f, soc)) => println!(
                "{:<10} {:<13} {f:>10.1} {soc:>9.3} {gap:>8}",
                r.cycle, r.strategy
            ),
            None => println!(
                "{:<10} {:<13} {}: {}",
                r.cycle,
                r.strategy,
                r.status,
                r.message.as_deref().unwrap_or("")
            ),
        }
    }
    if let Some(bad) = output.cases.iter().find(|c| !c.row.status.is_ok()) {
        return Err(format!(
            "{} on {}: {}",
            bad.row.strategy, bad.row.cycle, bad.row.status
        )
        .into());
    }
    println!("report: {}", dir.join("report.md").display());
    Ok(())
}
