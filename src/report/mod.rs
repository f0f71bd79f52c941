//! The optimality-gap report: `report.md` with its tables and PNG charts, written
//! into a run's directory.
//!
//! Sections, in order, one file each in [`sections`] (its tables, its charts and
//! its text): the gap to the DP (cycles beyond and within the electric range), the
//! convex cross-check, the comparison with the rule-based CDCS beside the
//! thesis's figures, where the battery losses come from, the fuel-against-loss
//! front, the drive-cycle layout (trip2 vs trip3), the trip-distance estimate,
//! the equivalence-factor validation and sweep, the engine's operating points,
//! the cold start (a car with an engine thermal model), per-cycle charts, and
//! every case. This file orders them and writes the
//! document; what several sections read is shared, never recomputed: the run's
//! [`cases`], the context every section gets, markdown cells and statistics.

pub mod cases;
mod context;
mod markdown;
pub mod score;
pub mod sections;
mod stats;
pub mod suite;

use std::fmt::Write as _;
use std::path::Path;

use rayon::prelude::*;

use crate::analysis::SweepResult;
use crate::model::Model;
use crate::plot::PlotError;
use crate::run::{Case, EstimatePoint};
use context::{Doc, Shared};
use markdown::md_escape;

pub use markdown::file_stem;
pub use sections::gap::GapAverage;

/// What the report is made from.
#[derive(Debug, Clone, Copy)]
pub struct ReportInput<'a> {
    /// Run id (the directory name).
    pub run_id: &'a str,
    /// The command line.
    pub command: &'a str,
    /// Wall time of the cases \[s\].
    pub wall_s: f64,
    /// Whether the run was interrupted.
    pub interrupted: bool,
    /// Whether the experiments (estimate study, sweep) were asked for.
    pub experiments: bool,
    /// DP grid spacing.
    pub soc_step: f64,
    /// The DP's engine-temperature spacing \[K\] (a car with a thermal
    /// model; `None`: the one-state DP).
    pub temperature_step_k: Option<f64>,
    /// The model every case ran on.
    pub model: &'a Model,
    /// The cases.
    pub cases: &'a [Case],
    /// The trip-distance experiment.
    pub estimate: &'a [EstimatePoint],
    /// The convex cross-check.
    pub convex: &'a [crate::run::ConvexRow],
    /// The equivalence-factor sweep, if it ran.
    pub sweep: Option<&'a SweepResult>,
    /// The fuel-against-battery-loss fronts (`run --pareto`).
    pub pareto: &'a [crate::analysis::Pareto],
    /// The cold-start experiment's hot cases (a car with an engine thermal
    /// model; empty where it did not run).
    pub hot: &'a [Case],
    /// Their start temperature \[K\].
    pub hot_start_k: Option<f64>,
}

/// What was written.
#[derive(Debug, Clone)]
pub struct Report {
    /// The charts, relative to the run directory.
    pub charts: Vec<String>,
    /// Average gaps over the cycles beyond the electric range.
    pub gap_averages: Vec<GapAverage>,
    /// Charts that could not be drawn, with the reason (`report.md` is written
    /// regardless and says so).
    pub failed_charts: Vec<String>,
}

/// A report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A chart failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// The markdown could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
}

/// Writes `report.md` and its charts into `dir`.
pub fn write(dir: &Path, r: &ReportInput) -> Result<Report, ReportError> {
    let soc_target = r.model.vehicle.config.battery.soc_final;
    let sh = Shared::new(r);
    let c = &sh.c;
    let mut doc = Doc::default();
    let md = &mut doc.md;

    let _ = writeln!(md, "# emsbench report — `{}`\n", r.run_id);
    let ok = r.cases.iter().filter(|c| c.row.status.is_ok()).count();
    let _ =
        writeln!(
        md,
        "`{}`\n\n{} cases ({} ok) on {} cycles × {} strategies in {:.1} s; DP grid {:.3} % SoC, \
         {}; fuel corrected for ending below SoC {:.2} at s = {} (the \
         vehicle's s_dis).{}\n",
        r.command,
        r.cases.len(),
        ok,
        c.cycles().len(),
        c.strategies().len(),
        r.wall_s,
        100.0 * r.soc_step,
        bracket_text(c),
        soc_target,
        r.model
            .vehicle
            .factors
            .map_or("— (no factors)".to_string(), |f| format!("{:.3}", f.s_dis)),
        if r.interrupted {
            "\n\n**This run was interrupted: cases marked `skipped` did not run.**"
        } else {
            ""
        }
    );
    md.push_str(
        "Every strategy and the DP run on the same vehicle model and the same per-step \
         candidate table, so a gap measures the strategy alone. The gap is \
         `(m_corr − m_DP) / m_DP` on corrected fuel. Each DP result is certified: beside its \
         path's fuel (an achievable upper bound of the optimum) it carries a proven lower \
         bound, so the optimum lies in the bracket between them; a strategy below the lower \
         bound is a defect: it is listed under **DEFECT** before the gap tables, marked in \
         them, and the run exits with status 2. Machine, vehicle and settings: `run.json`; every \
         figure below: `summary.csv`, `trajectories/`.\n\n",
    );
    if let Some(t) = &r.model.vehicle.engine.thermal {
        // Say what the reference is on such a car.
        let _ = writeln!(
            md,
            "**This car has an engine thermal model** (`[engine.thermal]`, start {:.1} K, \
             ambient {:.1} K): the simulator carries the engine's temperature and divides each \
             step's fuel by its efficiency coefficient, for every strategy. {}\n",
            t.temp_start_k,
            t.ambient_k,
            match r.temperature_step_k {
                Some(step) => format!(
                    "The DP carries the temperature as a state beside SoC and the engine's on/off \
                     (a grid {step} K apart, the simulator's thermal model; \
                     docs/multistate-dp.md), so its row is this car's optimum on its grids. Its \
                     lower bound is the warm engine's — proven, since a cold engine only burns \
                     more, but far below a cold start's optimum: such a case's bracket is wide \
                     and says only that no strategy may burn less."
                ),
                None => "The DP ran without the temperature state (`--no-temperature-state`): it \
                         optimises the warm map's fuel and its path is replayed through the \
                         temperature, so here the DP row is a good feasible path, not the optimum \
                         of the car — a strategy may end a little below it. Its lower bound, \
                         proven for the warm engine, still holds."
                    .to_string(),
            }
        );
    }

    let averages = sections::gap::write(&mut doc, &sh);
    sections::convex::write(&mut doc, &sh);
    sections::baseline::write(&mut doc, &sh);
    sections::losses::write(&mut doc, &sh);
    sections::pareto::write(&mut doc, &sh);
    sections::layout::write(&mut doc, &sh);
    sections::estimate::write(&mut doc, &sh);
    sections::factors::write(&mut doc, &sh);
    sections::engine_use::write(&mut doc, &sh);
    sections::cold_start::write(&mut doc, &sh);
    sections::per_cycle::write(&mut doc, &sh);
    sections::cases::write(&mut doc, &sh);

    // Every chart at once, in parallel, once the text is written.
    let Doc { mut md, jobs } = doc;
    let results: Vec<Result<String, PlotError>> = jobs
        .par_iter()
        .map(|(file, draw)| draw(&dir.join(file)).map(|()| file.clone()))
        .collect();
    let (mut charts, mut failed_charts) = (Vec::new(), Vec::new());
    for r in results {
        match r {
            Ok(file) => charts.push(file),
            Err(e) => failed_charts.push(e.to_string()),
        }
    }
    if !failed_charts.is_empty() {
        md.push_str("## Charts that could not be drawn\n\n");
        for e in &failed_charts {
            let _ = writeln!(md, "- {}", md_escape(e));
        }
        md.push('\n');
    }
    let path = dir.join("report.md");
    crate::io::write_atomic(&path, md.as_bytes()).map_err(|source| ReportError::Io {
        path: path.display().to_string(),
        source,
    })?;
    Ok(Report {
        charts,
        gap_averages: averages,
        failed_charts,
    })
}

/// The DP's certification over the run: the largest bracket, and how many
/// cycles carry one.
fn bracket_text(c: &cases::Cases) -> String {
    let cycles = c.cycles();
    let with: Vec<f64> = cycles.iter().filter_map(|cy| c.bracket_pct(cy)).collect();
    let dp = cycles
        .iter()
        .filter(|cy| c.row(cy, "dp").is_some_and(|r| r.status.is_ok()))
        .count();
    match with.iter().copied().max_by(f64::total_cmp) {
        Some(b) => format!(
            "each DP's optimum bracketed by a proven lower bound ({} of {dp} cycles; largest bracket {b:.2} %)",
            with.len()
        ),
        None => "no DP lower bound (none proven)".to_string(),
    }
}
