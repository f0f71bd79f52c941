//! Running a study (a shard of it, or all) into a directory: each group (a
//! vehicle variant on a cycle, the DP and every strategy on the same tables)
//! written atomically as it finishes; `--resume` skips the finished ones.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use crate::run::{Registry, Row, RunSpec};

use super::file::{Group, Study};
use super::hash::case_hash;
use super::records::{group_path, read_group, read_index, GroupFile, StudyRow};
use super::{err, StudyError, FORMAT};

/// What `run` did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    /// Groups of this shard.
    pub groups: usize,
    /// Of them, found finished in the directory and skipped (`--resume`).
    pub skipped: usize,
    /// Of them, run and written now.
    pub written: usize,
    /// Cases with a failure status.
    pub failed: usize,
    /// Wall time \[s\].
    pub wall_s: f64,
}

/// Runs the groups of a shard (all of them without one) into `dir`, each
/// group's file written atomically as it finishes; `resume` skips groups whose
/// file is there already with the study's hash. `on_group(done, total)` after
/// each.
pub fn run(
    study: &Study,
    dir: &Path,
    shard: Option<(usize, usize)>,
    resume: bool,
    stop: &AtomicBool,
    on_group: &(dyn Fn(&Group, &GroupFile) + Sync),
) -> Result<RunReport, StudyError> {
    use rayon::prelude::*;
    let started = std::time::Instant::now();
    std::fs::create_dir_all(dir.join("cases"))
        .map_err(|e| err(format!("{}: cannot create: {e}", dir.display())))?;
    let index_path = dir.join("study.json");
    if index_path.exists() {
        let other = read_index(&index_path)?;
        if other.hash != study.hash {
            return Err(err(format!(
                "{} holds study `{}` ({}), not this one (`{}`, {}): use another --out",
                dir.display(),
                other.name,
                &other.hash[..12],
                study.name,
                &study.hash[..12]
            )));
        }
    } else {
        let text = serde_json::to_string_pretty(&study.index()).map_err(|e| err(e.to_string()))?;
        crate::io::write_atomic(&index_path, text.as_bytes())
            .map_err(|e| err(format!("{}: {e}", index_path.display())))?;
    }
    let mine: Vec<&Group> = match shard {
        Some((i, n)) => study.shard(i, n),
        None => study.groups.iter().collect(),
    };
    let shard_label = shard.map_or("all".to_string(), |(i, n)| format!("{i}/{n}"));
    let mut todo = Vec::new();
    let mut skipped = 0;
    let mut failed_before = 0;
    for g in &mine {
        let p = group_path(dir, &g.hash);
        if p.exists() {
            let done = read_group(&p)?;
            if done.study != study.hash {
                return Err(err(format!(
                    "{}: from another study ({}): use another --out",
                    p.display(),
                    &done.study[..12]
                )));
            }
            if !resume {
                return Err(err(format!(
                    "{} holds finished cases of this shard ({}); --resume skips them, or use another --out",
                    dir.display(),
                    p.display()
                )));
            }
            skipped += 1;
            failed_before += done
                .rows
                .iter()
                .filter(|r| {
                    serde_json::from_value::<crate::run::CaseStatus>(serde_json::Value::String(
                        r.status.clone(),
                    ))
                    .map_or(true, |st| st.is_failure())
                })
                .count();
        } else {
            todo.push(*g);
        }
    }
    let failed = std::sync::atomic::AtomicUsize::new(failed_before);
    let written = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<Result<(), StudyError>> = todo
        .par_iter()
        .map(|g| {
            if stop.load(std::sync::atomic::Ordering::SeqCst) {
                return Ok(());
            }
            let (file, outcome) = run_group(study, g, &shard_label, stop);
            // An interrupted group is not finished: no file, so --resume runs it.
            let Some(n) = outcome else {
                return Ok(());
            };
            failed.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
            let text = serde_json::to_string_pretty(&file).map_err(|e| err(e.to_string()))?;
            let p = group_path(dir, &g.hash);
            crate::io::write_atomic(&p, text.as_bytes())
                .map_err(|e| err(format!("{}: {e}", p.display())))?;
            written.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            on_group(g, &file);
            Ok(())
        })
        .collect();
    results.into_iter().collect::<Result<(), _>>()?;
    Ok(RunReport {
        groups: mine.len(),
        skipped,
        written: written.into_inner(),
        failed: failed.into_inner(),
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// A group's file and its failed cases (as `emsbench run` counts them), or
/// `None` for the count when the group was interrupted.
fn run_group(
    study: &Study,
    g: &Group,
    shard: &str,
    stop: &AtomicBool,
) -> (GroupFile, Option<usize>) {
    let started = std::time::Instant::now();
    let spec = RunSpec {
        cycles: vec![g.cycle_spec.clone()],
        strategies: study.strategies.clone(),
        soc_step: study.soc_step,
        temperature_step_k: Some(crate::solver::dp::TEMP_STEP_K),
        tolerance: study.tolerance,
        settings: (*g.settings).clone(),
        estimate_errors_pct: Vec::new(),
        convex: false,
        max_memory_bytes: crate::limits::DEFAULT_MAX_MEMORY_BYTES,
        registry: Registry::builtin(),
        sweep: None,
        pareto: Vec::new(),
    };
    let output = crate::run::run(&g.model, &spec, stop, &|_| {}, &|_| {});
    let rows = output.cases.iter().map(|c| row(g, &c.row)).collect();
    let interrupted = output
        .cases
        .iter()
        .any(|c| c.row.status == crate::run::CaseStatus::Skipped);
    let failed = output
        .cases
        .iter()
        .filter(|c| c.row.status.is_failure())
        .count();
    let file = GroupFile {
        format: FORMAT.into(),
        study: study.hash.clone(),
        group: g.hash.clone(),
        shard: shard.to_string(),
        wall_s: started.elapsed().as_secs_f64(),
        rows,
    };
    (file, (!interrupted).then_some(failed))
}

fn row(g: &Group, r: &Row) -> StudyRow {
    StudyRow {
        case: case_hash(&g.hash, &r.strategy),
        vehicle: g.vehicle.clone(),
        params: g.params.clone(),
        explicit: g.explicit,
        cycle: g.cycle.clone(),
        strategy: r.strategy.clone(),
        status: r.status.as_str().to_string(),
        message: r.message.clone(),
        distance_km: r.distance_km,
        fuel_g: r.fuel_g,
        fuel_l_per_100km: r.fuel_l_per_100km,
        fuel_corrected_g: r.fuel_corrected_g,
        soc_final: r.soc_final,
        gap_pct: r.gap_pct,
        gap_g: r.gap_g,
        dp_lower_g: r.dp_lower_g,
        gap_max_pct: r.gap_max_pct,
        below_bound: r.below_bound,
        battery_loss_kj: r.battery_loss_kj,
        ah_throughput: r.ah_throughput,
        engine_starts: r.engine_starts,
        s_mean: r.s_mean,
        s0: r.s0,
    }
}
