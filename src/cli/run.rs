//! `emsbench run`: every vehicle × cycle × strategy against the DP, with the report.

use std::path::PathBuf;

use anyhow::Result;

use super::common::*;
use super::exit::*;
use super::progress;
use super::temperature::TemperatureArgs;
use emsbench::vehicle::library;

/// The benchmark: every cycle × strategy, scored against the DP optimum.
///
/// By default every trip and standard cycle × {dp, pmp, ecms-blended,
/// ecms-cdcs, aecms, rule-cdcs} on every vehicle of the library (`emsbench
/// vehicles`), one vehicle after another, cycles in parallel. Writes
/// results/<run-id>/: report.md (a cross-vehicle table of mean gaps and the
/// DP's L/100 km, then each vehicle's report), summary.csv and summary.json
/// (every vehicle's rows, a `vehicle` column first), run.json, and a folder
/// per vehicle with its own report.md (gap tables, the comparison with
/// rule-cdcs, trip2 vs trip3, the trip-distance estimate study, the
/// equivalence-factor validation and sweep, per-cycle charts), charts/*.png,
/// summary.*, trajectories/, estimate.csv, sweep.json and run.json; points
/// results/latest at it. With --vehicle, one vehicle and its files at the top.
/// On a charge-sustaining hybrid ecms-blended and ecms-cdcs are the same
/// controller: it runs once, as ecms-cdcs. A case that fails is a row with
/// its status and message, the others go on, and the exit status is 2 (a
/// PMP result that ends target_missed or state_constrained, and a car that
/// cannot move on a cycle — status cannot_follow, with the step and the
/// shortfall — are said, as notes and in the report, but do not fail the
/// run). Where the car cannot meet a cycle's trace it falls behind, as
/// FASTSim does: every strategy and the DP drive that one achieved trace and
/// the rows say the distance deficit. Ctrl-C stops starting new cases, writes
/// the finished ones and the report, and exits with 130 (a second Ctrl-C
/// quits at once).
#[derive(clap::Args)]
pub struct Args {
    /// Output directory (default results/<run-id>); must not hold a run already.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Cycles, comma-separated (default: every trip and standard cycle).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    cycles: Option<Vec<String>>,
    /// Strategies, comma-separated (default: dp,pmp,ecms-blended,ecms-cdcs,aecms,rule-cdcs).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    strategies: Option<Vec<String>>,
    /// One vehicle (a file or a library name): its results at the top of the
    /// output directory. Without it (and without --vehicles) the whole library
    /// runs.
    #[arg(long, value_name = "FILE|NAME", conflicts_with = "vehicles")]
    vehicle: Option<PathBuf>,
    /// Vehicles, comma-separated (files or library names; default: the whole
    /// library, `emsbench vehicles`): a folder per vehicle, one report with a
    /// cross-vehicle table up front.
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    vehicles: Option<Vec<PathBuf>>,
    /// Strategy settings file.
    #[arg(long, value_name = "FILE")]
    settings: Option<PathBuf>,
    /// DP grid spacing of the first, uniform pass (the certified DP then
    /// refines in a band around its path).
    #[arg(long, default_value_t = 0.001)]
    soc_step: f64,
    /// Every case's DP reports its bracket (its path's fuel against a proven
    /// lower bound on the optimum); with --tolerance it is refined until the
    /// bracket is within it (e.g. --tolerance 0.3 --tolerance-g 2), so a gap
    /// measures the strategy, not the grid.
    #[command(flatten)]
    tolerance: ToleranceArgs,
    #[command(flatten)]
    temperature: TemperatureArgs,
    /// Largest allocation of one DP solve [GB] (default 8.6 GB = 8 GiB).
    #[arg(long, value_name = "GB")]
    max_memory: Option<f64>,
    /// Skip the report's extra experiments (the trip-distance estimate study and
    /// the equivalence-factor sweep); the gap tables and charts stay.
    #[arg(long)]
    no_experiments: bool,
    /// Add the DP's fuel-against-battery-loss front (8 loss weights, a DP each)
    /// on every cycle beyond the electric range, with every strategy's distance
    /// to it, as a report section (about 12 s per trip on 2 cores; use with
    /// --cycles, e.g. trip1,…,trip8).
    #[arg(long)]
    pareto: bool,
    /// How to store the trajectories: gz (gzip-compressed CSV, `.csv.gz`: about
    /// 40 % of the size; zcat, pandas and polars read it as it is), csv, or none
    /// (the report's charts are drawn from memory either way).
    #[arg(long, default_value = "gz", value_name = "gz|csv|none",
          value_parser = |s: &str| s.parse::<emsbench::results::TrajectoryFormat>())]
    trajectories: emsbench::results::TrajectoryFormat,
}

pub fn exec(a: &Args) -> Result<()> {
    let started = std::time::Instant::now();
    let stamp = emsbench::results::utc_stamp(std::time::SystemTime::now());
    let default_out = a.out.is_none();
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| emsbench::suite::default_out(&stamp));
    // One vehicle (--vehicle) keeps the one-vehicle layout; --vehicles, or the
    // default (the whole library), a folder per vehicle and a joint report.
    let suite = a.vehicle.is_none();
    let req = emsbench::suite::Request {
        out: out.clone(),
        vehicles: match (&a.vehicle, &a.vehicles) {
            (Some(v), _) => vec![v.clone()],
            (None, Some(list)) => list.clone(),
            (None, None) => library::LIBRARY
                .iter()
                .map(|e| PathBuf::from(e.name))
                .collect(),
        },
        single: !suite,
        cycles: a
            .cycles
            .clone()
            .unwrap_or_else(emsbench::run::default_cycles),
        strategies: a.strategies.clone().unwrap_or_else(|| {
            emsbench::run::DEFAULT_STRATEGIES
                .iter()
                .map(|s| s.to_string())
                .collect()
        }),
        settings: load_settings(a.settings.as_deref())?,
        soc_step: a.soc_step,
        temperature_step_k: a.temperature.step_k()?,
        engine_temp_start_k: a
            .temperature
            .check()
            .map(|()| a.temperature.engine_temp_start)?,
        ambient_k: a.temperature.ambient,
        tolerance: a.tolerance.get(None)?,
        max_memory_bytes: max_memory(a.max_memory)?,
        experiments: !a.no_experiments,
        trajectories: a.trajectories,
        pareto: a.pareto,
        stamp: stamp.clone(),
        command: std::env::args().collect(),
    };
    let planned = emsbench::suite::plan(&req, &|n| eprintln!("{}", note_line(&n)))?;
    let stop = progress::stop_on_ctrl_c(
        "interrupted: finishing the running cases, then writing the summary (Ctrl-C again to quit now)",
    );
    let total: usize = planned.iter().map(emsbench::suite::Planned::cases).sum();
    let bar = progress::bar(
        total,
        "run [{bar:40}] {pos}/{len} cases ({elapsed}, eta {eta}) {msg}",
    );
    let finished = emsbench::suite::execute(&req, planned, &stop, &progress::BarProgress(&bar))?;
    bar.finish_and_clear();
    let sv = finished.suite_vehicles();
    if default_out {
        emsbench::results::link_latest(&out);
    }
    let mut failed: Vec<(String, &emsbench::run::Row)> = Vec::new();
    let charts: usize = finished
        .vehicles
        .iter()
        .map(|(_, _, r)| r.charts.len())
        .sum();
    let cases: usize = finished
        .vehicles
        .iter()
        .map(|(_, o, _)| o.cases.len())
        .sum();
    let mut findings: Vec<(String, &emsbench::run::Row)> = Vec::new();
    for (p, o, _) in &finished.vehicles {
        for c in &o.cases {
            if c.row.status.is_failure() {
                failed.push((p.name.clone(), &c.row));
            } else if !c.row.status.is_ok() {
                findings.push((p.name.clone(), &c.row));
            }
        }
    }
    let below_n: usize = finished
        .vehicles
        .iter()
        .map(|(_, o, _)| o.cases.iter().filter(|c| c.row.below_bound).count())
        .sum();
    println!(
        "{cases} cases ({} failed, {} not optimal{}), {charts} charts in {:.1} s → {}",
        failed.len(),
        findings.len(),
        if below_n > 0 {
            format!(", {below_n} below the DP's lower bound: DEFECT")
        } else {
            String::new()
        },
        started.elapsed().as_secs_f64(),
        out.join("report.md").display()
    );
    let min = emsbench::report::score::MIN_DP_FUEL_G;
    if suite {
        println!(
            "gap to DP of the total corrected fuel over the scored cycles (mean of the per-cycle gaps beside it where it differs; scored: the DP ends on the SoC target and burns ≥ {min:.0} g):"
        );
        for r in emsbench::report::suite::rows(&sv) {
            let gaps: Vec<String> = r
                .scores
                .iter()
                .map(|(s, sc)| {
                    let of = if sc.cycles < r.cycles {
                        format!(" ({} of {})", sc.cycles, r.cycles)
                    } else {
                        String::new()
                    };
                    format!("{s} {}{of}", emsbench::report::score::cell(sc))
                })
                .collect();
            println!(
                "  {:<28} {:<17} DP {:>5} L/100 km ({} cycle{})  {}",
                r.vehicle,
                r.kind,
                r.dp_l_per_100km.map_or("—".into(), |v| format!("{v:.2}")),
                r.cycles,
                if r.cycles == 1 { "" } else { "s" },
                gaps.join(", ")
            );
        }
        println!("(k of n): the strategy has a result on k of the n scored cycles; report.md says which and why");
    } else if let Some((p, o, report)) = finished.vehicles.first() {
        // As in the report: the gap in % where the cycle is scored (the DP ends
        // on the SoC target and burns the minimum), in grams elsewhere.
        let soc_target = p.model.vehicle.config.battery.soc_final;
        let cases = emsbench::report::cases::Cases::new(&o.cases, soc_target);
        let pct = cases.pct_cycles();
        println!(
            "{:<22} {:<14} {:>10} {:>11} {:>8}  status",
            "cycle", "strategy", "corr g", "gap to DP", "SoC_N"
        );
        for c in &o.cases {
            let r = &c.row;
            let f = opt;
            let gap = if pct.contains(&r.cycle.as_str()) {
                r.gap_pct.map_or("—".to_string(), |g| format!("{g:+.2} %"))
            } else {
                r.gap_g.map_or("—".to_string(), |g| format!("{g:+.1} g"))
            };
            println!(
                "{:<22} {:<14} {:>10} {:>11} {:>8}  {}{}",
                r.cycle,
                r.strategy,
                f(r.fuel_corrected_g, 1),
                gap,
                f(r.soc_final, 3),
                r.status,
                if r.below_bound {
                    "  DEFECT: below the DP's lower bound"
                } else {
                    ""
                }
            );
        }
        println!("gap to DP: in % where the DP ends on the SoC target and burns ≥ {min:.0} g, in g elsewhere (as in the report)");
        if !report.gap_averages.is_empty() && !pct.is_empty() {
            println!(
                "gap to DP over the {} cycle{} scored in %: total (of the summed corrected fuel), mean of the per-cycle gaps:",
                pct.len(),
                if pct.len() == 1 { "" } else { "s" }
            );
            for g in &report.gap_averages {
                let v = |x: Option<f64>| x.map_or("—".to_string(), |v| format!("{v:+.2} %"));
                let of = if g.cycles < pct.len() {
                    format!("  ({} of {})", g.cycles, pct.len())
                } else {
                    String::new()
                };
                println!(
                    "  {:<14} total {:>9}  mean {:>9}{of}",
                    g.strategy,
                    v(g.total_pct),
                    v(g.mean_pct)
                );
            }
        }
    }
    anyhow::ensure!(
        finished.write_errors.is_empty(),
        "could not write: {}",
        finished.write_errors.join("; ")
    );
    if finished.interrupted {
        return Err(Interrupted.into());
    }
    // Findings (not optimal, cannot follow): one line per kind (status) with
    // its count; every one of them, with its message, is in the report
    // (*Every case*, and n/a in the gap tables).
    let mut kinds: Vec<(emsbench::run::CaseStatus, Vec<String>, usize)> = Vec::new();
    for (v, r) in &findings {
        let what = if suite {
            format!("{v}: {}", r.cycle)
        } else {
            r.cycle.clone()
        };
        // A cycle the car cannot follow: once, with the step and the shortfall
        // (the same for every strategy on it).
        let what = if r.status == emsbench::run::CaseStatus::CannotFollow {
            format!(
                "{what} ({})",
                r.message.as_deref().unwrap_or("cannot follow")
            )
        } else {
            format!("{what} / {}", r.strategy)
        };
        match kinds.iter_mut().find(|(k, _, _)| *k == r.status) {
            Some((_, list, n)) => {
                *n += 1;
                if !list.contains(&what) {
                    list.push(what);
                }
            }
            None => kinds.push((r.status, vec![what], 1)),
        }
    }
    for (kind, list, n) in &kinds {
        const SHOWN: usize = 4;
        let more = list.len().saturating_sub(SHOWN);
        let why = match kind {
            emsbench::run::CaseStatus::CannotFollow => {
                " (the car cannot follow the cycle: every strategy's case on it)"
            }
            emsbench::run::CaseStatus::TargetMissed => " (PMP ended off its SoC tolerance)",
            emsbench::run::CaseStatus::StateConstrained => {
                " (PMP's path rides a SoC limit: a constant co-state is not the optimum)"
            }
            _ => "",
        };
        eprintln!(
            "note: {kind}{why}: {n} case{} — {}{}; each with its message in {}",
            if *n == 1 { "" } else { "s" },
            list[..list.len().min(SHOWN)].join(", "),
            if more > 0 {
                format!(", … {more} more")
            } else {
                String::new()
            },
            out.join("report.md").display()
        );
    }
    // Trace misses: once per vehicle and cycle (every strategy and the DP ran
    // on the same achieved trace, so the note is the same on each row).
    let mut missed: Vec<String> = Vec::new();
    for (p, o, _) in &finished.vehicles {
        for c in &o.cases {
            let Some(m) = c.row.message.as_deref() else {
                continue;
            };
            let Some(note) = m.strip_prefix(emsbench::run::TRACE_MISS_PREFIX) else {
                continue;
            };
            let note = note.split("; ").next().unwrap_or(note).trim();
            let what = if suite {
                format!("{}: {} ({note})", p.name, c.row.cycle)
            } else {
                format!("{} ({note})", c.row.cycle)
            };
            if !missed.contains(&what) {
                missed.push(what);
            }
        }
    }
    if !missed.is_empty() {
        eprintln!(
            "note: trace missed (the car fell behind the trace where no control meets it; every strategy and the DP drove the same achieved trace): {}",
            missed.join(", ")
        );
    }
    if !failed.is_empty() {
        for (v, r) in &failed {
            let v = if suite {
                format!("{v}: ")
            } else {
                String::new()
            };
            eprintln!(
                "{v}{} / {}: {}: {}",
                r.cycle,
                r.strategy,
                r.status,
                r.message.as_deref().unwrap_or("")
            );
        }
        return Err(CasesFailed(failed.len()).into());
    }
    // A strategy below the proven lower bound cannot be: the bound or the one
    // model is wrong. Said last, so it is what the terminal shows.
    let below: Vec<String> = finished
        .vehicles
        .iter()
        .flat_map(|(p, o, _)| o.cases.iter().map(move |c| (p, &c.row)))
        .filter(|(_, r)| r.below_bound)
        .map(|(p, r)| {
            format!(
                "{}{} / {}: corrected fuel {:.2} g below the DP's proven lower bound {:.2} g",
                if suite {
                    format!("{}: ", p.name)
                } else {
                    String::new()
                },
                r.cycle,
                r.strategy,
                r.fuel_corrected_g.unwrap_or(f64::NAN),
                r.dp_lower_g.unwrap_or(f64::NAN)
            )
        })
        .collect();
    if !below.is_empty() {
        for b in &below {
            eprintln!("DEFECT: {b}");
        }
        return Err(Exit2(format!(
            "{} case(s) below the DP's proven lower bound (listed above): a defect of the bound or of the model; please report it with run.json",
            below.len()
        ))
        .into());
    }
    Ok(())
}
