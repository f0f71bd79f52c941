//! The optimality-gap report: `report.md` with its tables and PNG charts, written
//! into a run's directory.
//!
//! Sections: the gap to the DP (cycles beyond and within the electric range), the
//! comparison with the rule-based CDCS beside the thesis's figures, the
//! drive-cycle layout (trip2 vs trip3), the trip-distance estimate, the
//! equivalence-factor validation and sweep, per-cycle charts, the engine's
//! operating points, and every case.

pub mod figures;
pub mod suite;
pub mod tables;

use std::fmt::Write as _;
use std::path::Path;

use rayon::prelude::*;

use crate::analysis::losses;
use crate::analysis::SweepResult;
use crate::model::Model;
use crate::plot::{self, PlotError};
use crate::run::{Case, EstimatePoint};
use tables::{Cases, BASELINE, THESIS_SWEEP, THESIS_VS_RULE};

pub use tables::GapAverage;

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

/// Charts live here, relative to the run directory.
const CHART_DIR: &str = "charts";

/// Cycle the single-cycle figures (operating points, machine use) are drawn for:
/// trip1 (the thesis's figure 6.1) if it ran, else the first cycle beyond the
/// electric range, else the first cycle with a DP.
fn featured<'a>(c: &Cases<'a>) -> Option<&'a str> {
    let cycles = c.cycles();
    let active = c.active_cycles();
    cycles
        .iter()
        // trip1 where the engine runs on it (beyond the electric range), else
        // the first cycle that is.
        .find(|&&n| n == "trip1" && c.case(n, "dp").is_some() && active.contains(&n))
        .or_else(|| active.first())
        .or_else(|| cycles.iter().find(|n| c.case(n, "dp").is_some()))
        .or_else(|| cycles.first())
        .copied()
}

/// File-name stem of a cycle spec (`nedc*5` → `nedcx5`, `a+b` → `a-b`).
pub fn file_stem(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '*' => 'x',
            c if c.is_ascii_alphanumeric() || c == '-' || c == '_' => c,
            _ => '-',
        })
        .collect()
}

/// A name as markdown text (`nedc*5` must not start emphasis).
fn md_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if matches!(c, '*' | '_' | '|' | '`' | '[' | ']') {
            out.push('\\');
        }
        out.push(c);
    }
    out
}

/// One chart to draw: its file (relative) and how.
type Job<'a> = (
    String,
    Box<dyn Fn(&Path) -> Result<(), PlotError> + Send + Sync + 'a>,
);

fn f(x: Option<f64>, p: usize) -> String {
    x.filter(|v| v.is_finite())
        .map_or("—".to_string(), |v| format!("{v:.p$}"))
}

fn signed(x: Option<f64>, p: usize) -> String {
    x.filter(|v| v.is_finite())
        .map_or("—".to_string(), |v| format!("{v:+.p$}"))
}

/// A figure of a summary row.
type RowField = fn(&crate::run::Row) -> Option<f64>;

/// Rows of a gap table: the cycle, the DP's `dp_columns` (with their decimals),
/// then every scored strategy's `gap` (signed, `decimals`).
fn gap_rows(
    c: &Cases,
    cycles: &[&str],
    dp_columns: &[(RowField, usize)],
    gap: RowField,
    decimals: usize,
) -> Vec<Vec<String>> {
    cycles
        .iter()
        .map(|cy| {
            let dp = c.row(cy, "dp");
            let mut row = vec![md_escape(cy)];
            row.extend(
                dp_columns
                    .iter()
                    .map(|&(field, p)| f(dp.and_then(field), p)),
            );
            row.extend(
                c.scored()
                    .iter()
                    .map(|s| signed(c.row(cy, s).and_then(gap), decimals)),
            );
            row
        })
        .collect()
}

fn table(out: &mut String, head: &[String], rows: &[Vec<String>]) {
    let line = |cells: &[String]| format!("| {} |\n", cells.join(" | "));
    out.push_str(&line(head));
    out.push_str(&line(&vec!["---".to_string(); head.len()]));
    for r in rows {
        out.push_str(&line(r));
    }
    out.push('\n');
}

fn image(out: &mut String, alt: &str, file: &str) {
    let _ = writeln!(out, "![{alt}]({file})\n");
}

/// What every section of the report reads: the run and its cases, sorted.
struct Shared<'a> {
    r: &'a ReportInput<'a>,
    c: Cases<'a>,
    /// Cycles whose DP ends on the SoC target.
    active: Vec<&'a str>,
    /// Cycles within the electric range.
    inactive: Vec<&'a str>,
    /// The strategies scored against the DP.
    scored: Vec<&'a str>,
    /// The sweep's `s_sustain`, when it ran.
    s_sustain: Option<f64>,
}

impl<'a> Shared<'a> {
    fn new(r: &'a ReportInput<'a>) -> Self {
        let c = Cases::new(r.cases, r.model.vehicle.config.battery.soc_final);
        Shared {
            active: c.active_cycles(),
            inactive: c.inactive_cycles(),
            scored: c.scored(),
            s_sustain: r.sweep.map(|s| s.s_sustain),
            r,
            c,
        }
    }
}

/// A chart's file, relative to the run directory.
fn chart_path(name: &str) -> String {
    format!("{CHART_DIR}/{name}.png")
}

/// Writes `report.md` and its charts into `dir`.
pub fn write(dir: &Path, r: &ReportInput) -> Result<Report, ReportError> {
    let soc_target = r.model.vehicle.config.battery.soc_final;
    let sh = Shared::new(r);
    let c = &sh.c;
    let mut jobs: Vec<Job> = Vec::new();
    let mut md = String::new();

    let _ = writeln!(md, "# emsbench report — run {}\n", r.run_id);
    let ok = r.cases.iter().filter(|c| c.row.status.is_ok()).count();
    let _ =
        writeln!(
        md,
        "`{}`\n\n{} cases ({} ok) on {} cycles × {} strategies in {:.1} s; DP grid {:.3} % SoC \
         (grid tolerance {:.2} %); fuel corrected for ending below SoC {:.2} at s = {} (the \
         vehicle's s_dis).{}\n",
        r.command,
        r.cases.len(),
        ok,
        c.cycles().len(),
        c.strategies().len(),
        r.wall_s,
        100.0 * r.soc_step,
        100.0 * crate::solver::grid_tolerance(r.soc_step),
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
         `(m_corr − m_DP) / m_DP` on corrected fuel; a negative gap larger than the DP's \
         grid tolerance would be a bug. Machine, vehicle and settings: `run.json`; every \
         figure below: `summary.csv`, `trajectories/`.\n\n",
    );

    let averages = section_gap(&mut md, &mut jobs, &sh);
    section_convex(&mut md, &sh);
    section_baseline(&mut md, &sh);
    section_losses(&mut md, &mut jobs, &sh);
    section_pareto(&mut md, &mut jobs, &sh);
    section_layout(&mut md, &sh);
    section_estimate(&mut md, &mut jobs, &sh);
    section_factors(&mut md, &mut jobs, &sh);
    section_machines(&mut md, &mut jobs, &sh);
    section_per_cycle(&mut md, &mut jobs, &sh);
    section_cases(&mut md, &sh);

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

/// The report's section: Gap to the optimum.
fn section_gap<'a>(
    md: &mut String,
    jobs: &mut Vec<Job<'a>>,
    sh: &'a Shared<'a>,
) -> Vec<tables::GapAverage> {
    let c = &sh.c;
    let active = &sh.active;
    let inactive = &sh.inactive;
    let scored = &sh.scored;
    md.push_str("## Gap to the optimum\n\n");
    let averages = tables::gap_averages(c);
    if active.is_empty() {
        md.push_str(
            "No cycle of this run ends on the SoC target under the DP (all are within the \
             electric range, or the DP did not run), so there is no relative gap; see the \
             gap in grams below.\n\n",
        );
    } else {
        let b = &sh.r.model.vehicle.config.battery;
        let _ = writeln!(
            md,
            "{} Gap of the corrected fuel to the DP [%]:\n",
            if b.soc_final >= b.soc_init {
                "A charge-sustaining problem: every cycle must end at or above its start SoC, \
                 so every cycle is scored (the DP ends on the SoC target)."
            } else {
                "Cycles longer than the electric range (the DP ends on the SoC target)."
            }
        );
        let mut head = vec![
            "cycle".into(),
            "km".into(),
            "DP g".into(),
            "DP L/100 km".into(),
        ];
        head.extend(scored.iter().map(|s| format!("{s} %")));
        let dp_columns: [(RowField, usize); 3] = [
            (|r| r.distance_km, 1),
            (|r| r.fuel_corrected_g, 1),
            (|r| r.fuel_l_per_100km, 2),
        ];
        let mut rows = gap_rows(c, active, &dp_columns, |r| r.gap_pct, 2);
        let mut mean_row = vec![
            "**mean**".into(),
            String::new(),
            String::new(),
            String::new(),
        ];
        // A strategy that failed on a cycle is averaged over fewer: say so.
        mean_row.extend(averages.iter().map(|a| {
            let m = format!("**{}**", signed(a.mean_pct, 2));
            if a.cycles == active.len() {
                m
            } else {
                format!("{m} ({} of {})", a.cycles, active.len())
            }
        }));
        let mut max_row = vec!["max".into(), String::new(), String::new(), String::new()];
        max_row.extend(averages.iter().map(|a| signed(a.max_pct, 2)));
        rows.push(mean_row);
        rows.push(max_row);
        table(md, &head, &rows);
        let file = chart_path("gap_pct");
        md.push_str(
            "The grey band is the DP's grid tolerance: a gap inside it (PMP's, mostly) is \
             the optimum to the grid's accuracy; each bar ends in a mark so that one near \
             zero still shows.\n\n",
        );
        image(md, "gap to DP per cycle [%]", &file);
        let bars = figures::gap_bars(
            c,
            active,
            true,
            100.0 * crate::solver::grid_tolerance(sh.r.soc_step),
        );
        jobs.push((file, Box::new(move |p| plot::bar_chart(&bars, p))));
    }
    if !inactive.is_empty() {
        md.push_str(
            "Cycles within the electric range: the DP ends above the target and burns little \
             or no fuel, so the gap is given in grams of corrected fuel:\n\n",
        );
        let mut head = vec!["cycle".into(), "km".into(), "DP g".into()];
        head.extend(scored.iter().map(|s| format!("{s} g")));
        let dp_columns: [(RowField, usize); 2] =
            [(|r| r.distance_km, 1), (|r| r.fuel_corrected_g, 1)];
        let rows = gap_rows(c, inactive, &dp_columns, |r| r.gap_g, 1);
        table(md, &head, &rows);
        let file = chart_path("gap_g");
        md.push_str(
            "In the chart, where one strategy's gaps dwarf the others', its bars are cut at \
             1.3 × the next strategy's largest and carry their value (↑).\n\n",
        );
        image(md, "gap to DP per cycle [g]", &file);
        let bars = figures::gap_bars(c, inactive, false, 0.0);
        jobs.push((file, Box::new(move |p| plot::bar_chart(&bars, p))));
    }
    averages
}

/// The report's section: Convex cross-check.
fn section_convex<'a>(md: &mut String, sh: &'a Shared<'a>) {
    let r = sh.r;
    md.push_str("## Convex cross-check\n\n");
    if r.convex.is_empty() {
        md.push_str(if r.experiments {
            "Not run: it needs the DP and a cycle beyond the electric range.\n\n"
        } else {
            "Not run: the run was started with `--no-experiments`.\n\n"
        });
    } else {
        md.push_str(
            "A second, independent optimum for the continuous decisions: the engine on/off \
             schedule fixed to the DP's, the split solved as a second-order cone programme \
             (clarabel) on each step's candidates' lower convex hull, its solution run on the \
             true model by following its SoC path (`emsbench convex`). *Gap* is its corrected \
             fuel against the DP's; *objective* is the convex model's own optimum (below the \
             DP's by the continuous split: the DP's SoC grid error); *cone slack* the largest \
             slack of the battery-loss cone relative to the step's loss (0 = tight); \
             *tracking* the largest SoC distance of the true-model run from the programme's \
             path.\n\n",
        );
        let e = |x: Option<f64>| {
            x.filter(|v| v.is_finite())
                .map_or("—".into(), |v| format!("{v:.1e}"))
        };
        let head: Vec<String> = [
            "cycle",
            "status",
            "DP g",
            "convex g (true model)",
            "gap %",
            "objective g",
            "cone slack",
            "tracking",
            "iterations",
            "solve s",
        ]
        .map(String::from)
        .to_vec();
        let rows: Vec<Vec<String>> = r
            .convex
            .iter()
            .map(|x| {
                vec![
                    md_escape(&x.cycle),
                    md_escape(&x.status),
                    f(x.dp_fuel_g, 1),
                    f(x.fuel_corrected_g, 1),
                    signed(x.gap_pct, 3),
                    f(x.objective_g, 1),
                    e(x.relaxation_gap),
                    e(x.soc_tracking_max),
                    x.iterations.map_or("—".into(), |n| n.to_string()),
                    f(x.solve_s, 2),
                ]
            })
            .collect();
        table(md, &head, &rows);
        md.push_str(
            "Component maps as convex quadratics (Murgovski et al. 2012), fitted with faer \
             at every step's speeds of the DP's schedule: engine fuel power against engine \
             power (engine-on steps), rear motor and ISG electrical against mechanical power. \
             Largest and RMS error against the maps in W, and the largest relative to the \
             map's scale; *hull fit* is the largest error of a quadratic fitted to a step's \
             hull vertices (the smooth fuel model of `--fuel-model quadratic`), in g per \
             step.\n\n",
        );
        if sh.r.model.powertrain.through_the_road().is_none() {
            md.push_str(
                "The component fits know the through-the-road car's machines only (rear \
                 motor, ISG): on this layout their columns are empty; the programme itself \
                 and the hull fit hold for any layout.\n\n",
            );
        }
        let head: Vec<String> = [
            "cycle",
            "engine max W",
            "engine RMS W",
            "engine max rel",
            "motor max W",
            "motor RMS W",
            "motor max rel",
            "ISG max W",
            "ISG RMS W",
            "ISG max rel",
            "hull fit max g",
        ]
        .map(String::from)
        .to_vec();
        let rows: Vec<Vec<String>> = r
            .convex
            .iter()
            .map(|x| {
                vec![
                    md_escape(&x.cycle),
                    f(x.engine_fit_max_w, 2),
                    f(x.engine_fit_rms_w, 2),
                    e(x.engine_fit_max_rel),
                    f(x.motor_fit_max_w, 2),
                    f(x.motor_fit_rms_w, 2),
                    e(x.motor_fit_max_rel),
                    f(x.isg_fit_max_w, 2),
                    f(x.isg_fit_rms_w, 2),
                    e(x.isg_fit_max_rel),
                    f(x.fit_max_abs_g, 3),
                ]
            })
            .collect();
        table(md, &head, &rows);
    }
}

/// The report's section: Against the rule-based CDCS.
fn section_baseline<'a>(md: &mut String, sh: &'a Shared<'a>) {
    let c = &sh.c;
    let active = &sh.active;
    md.push_str("## Against the rule-based CDCS (thesis Table 6.4)\n\n");
    if active.is_empty() || !c.strategies().contains(&BASELINE) {
        md.push_str("Needs rule-cdcs and at least one cycle beyond the electric range.\n\n");
    } else {
        md.push_str(
            "Change in corrected fuel and in accumulated battery losses `∫R·i² dt` against \
             rule-cdcs, per cycle beyond the electric range, and the thesis's averages beside \
             ours. The thesis's model, car and logged trips differ from this benchmark's \
             (public cycles composed into trips, a published-parameter model), so it is the \
             direction and order of the changes that compare, not the digits. The Ah \
             throughput `∫|i| dt` says how much more the battery is cycled: losses grow \
             with it and with the current's peaks.\n\n",
        );
        let vs = tables::vs_baseline(c);
        let summary_head: Vec<String> = [
            "strategy",
            "mean fuel %",
            "mean losses %",
            "mean Ah throughput %",
            "thesis fuel %",
            "thesis losses %",
        ]
        .map(String::from)
        .to_vec();
        let summary_rows: Vec<Vec<String>> = vs
            .iter()
            .map(|v| {
                let thesis = THESIS_VS_RULE.iter().find(|t| t.0 == v.strategy);
                vec![
                    v.strategy.clone(),
                    format!("**{}**", signed(v.fuel_mean_pct, 1)),
                    format!("**{}**", signed(v.loss_mean_pct, 1)),
                    signed(v.ah_mean_pct, 1),
                    thesis.map_or("—".into(), |t| format!("{:+.1}", t.1)),
                    thesis.map_or("—".into(), |t| format!("{:+.1}", t.2)),
                ]
            })
            .collect();
        table(md, &summary_head, &summary_rows);
        // Say plainly where the battery-loss direction is the thesis's opposite.
        let opposite: Vec<String> = vs
            .iter()
            .filter_map(|v| {
                let t = THESIS_VS_RULE.iter().find(|t| t.0 == v.strategy)?;
                let ours = v.loss_mean_pct?;
                (ours.signum() != t.2.signum()).then(|| {
                    format!(
                        "{} {:+.1} % (thesis {:+.1} %; Ah throughput {} %)",
                        v.strategy,
                        ours,
                        t.2,
                        signed(v.ah_mean_pct, 1)
                    )
                })
            })
            .collect();
        if !opposite.is_empty() {
            let dp_losses = vs
                .iter()
                .find(|v| v.strategy == "dp")
                .and_then(|v| v.loss_mean_pct);
            let fuel_agrees = vs
                .iter()
                .filter(|v| THESIS_VS_RULE.iter().any(|t| t.0 == v.strategy))
                .all(|v| v.fuel_mean_pct.is_some_and(|f| f < 0.0));
            let _ = writeln!(
                md,
                "**The battery-loss direction here is the opposite of the thesis's.** The thesis \
                 found its ECMS cut battery losses against its rule-based CDCS; on this model the \
                 losses rise: {}. These ECMS variants save fuel by cycling the battery more and \
                 harder than this rule-based controller (the Ah-throughput column), and `∫R·i² dt` \
                 grows with the throughput and with the current's peaks{}. The thesis's \
                 direction would need a controller that prices battery loss or wear, or a \
                 rule-based baseline that cycles the battery harder than ECMS.{}\n",
                opposite.join("; "),
                match dp_losses {
                    Some(d) if d > 0.0 => format!(
                        "; the DP, which prices losses only through fuel, raises them too ({d:+.1} %)"
                    ),
                    _ => String::new(),
                },
                if fuel_agrees {
                    " The fuel direction agrees with the thesis's."
                } else {
                    ""
                }
            );
        }
        md.push_str("Per cycle:\n\n");
        let mut per_head = vec!["cycle".to_string()];
        for v in &vs {
            per_head.push(format!("{} fuel %", v.strategy));
            per_head.push(format!("{} losses %", v.strategy));
        }
        let per_rows: Vec<Vec<String>> = active
            .iter()
            .enumerate()
            .map(|(i, cy)| {
                let mut row = vec![md_escape(cy)];
                for v in &vs {
                    row.push(signed(v.fuel_pct[i], 1));
                    row.push(signed(v.loss_pct[i], 1));
                }
                row
            })
            .collect();
        table(md, &per_head, &per_rows);
    }
}

/// The trips of a run whose DP ends on the SoC target, in trip order.
fn active_trips<'a>(sh: &'a Shared<'a>) -> Vec<&'a str> {
    sh.active
        .iter()
        .copied()
        .filter(|c| crate::cycle::trip_names().any(|t| t == *c))
        .collect()
}

/// Battery figures by mode, summed over `cycles`, for strategy `s`.
fn split_over(c: &Cases, cycles: &[&str], s: &str) -> Option<losses::ModeSplit> {
    let mut total = losses::ModeSplit::zero();
    for cy in cycles {
        total.add(&losses::split(c.trajectory(cy, s)?));
    }
    Some(total)
}

/// A table of the battery loss by mode per strategy (and Ah), with the
/// change against rule-cdcs.
fn losses_table(md: &mut String, c: &Cases, cycles: &[&str]) {
    let mut head = vec!["strategy".to_string()];
    head.extend(losses::MODES.iter().map(|m| format!("{} kJ", m.label())));
    head.extend([
        "loss kJ".to_string(),
        "Δ vs rule-cdcs kJ".to_string(),
        "Ah".to_string(),
        "Δ Ah".to_string(),
    ]);
    let base = split_over(c, cycles, BASELINE).map(|b| b.totals());
    let rows: Vec<Vec<String>> = c
        .strategies()
        .iter()
        .filter_map(|s| {
            let m = split_over(c, cycles, s)?;
            let (l, a) = m.totals();
            let mut row = vec![s.to_string()];
            row.extend(m.loss_kj.iter().map(|v| format!("{v:.0}")));
            row.push(format!("{l:.0}"));
            row.push(base.map_or("—".into(), |(bl, _)| format!("{:+.0}", l - bl)));
            row.push(format!("{a:.1}"));
            row.push(base.map_or("—".into(), |(_, ba)| format!("{:+.1}", a - ba)));
            Some(row)
        })
        .collect();
    table(md, &head, &rows);
}

/// The report's section: Where the battery losses come from.
fn section_losses<'a>(md: &mut String, jobs: &mut Vec<Job<'a>>, sh: &'a Shared<'a>) {
    let c = &sh.c;
    let trips = active_trips(sh);
    md.push_str(
        "## Where the battery losses come from

",
    );
    if trips.is_empty() || !c.strategies().contains(&BASELINE) {
        md.push_str(
            "Needs rule-cdcs and trips beyond the electric range.

",
        );
        return;
    }
    md.push_str(
        "Each step's battery loss `R·i²·dt` and charge `|i|·dt` by its operating mode: \
         electric driving below and above 100 km/h (engine off, battery discharging; \
         standstill included), assist (engine on, battery discharging), charging from the \
         engine (engine on, battery charging, not braking) and regeneration (braking, \
         battery charging). Summed over the trips beyond the electric range:\n\n",
    );
    losses_table(md, c, &trips);
    // The explanation, from the numbers: where ECMS's extra loss arises.
    if let Some(base) = split_over(c, &trips, BASELINE) {
        let mut said = Vec::new();
        for s in c
            .scored()
            .iter()
            .filter(|s| s.starts_with("ecms") || **s == "aecms" || **s == "dp")
        {
            let Some(m) = split_over(c, &trips, s) else {
                continue;
            };
            let (l, _) = m.totals();
            let (bl, _) = base.totals();
            let mut d: Vec<(f64, &str)> = losses::MODES
                .iter()
                .enumerate()
                .map(|(i, mode)| (m.loss_kj[i] - base.loss_kj[i], mode.label()))
                .collect();
            d.sort_by(|a, b| b.0.total_cmp(&a.0));
            let charge = |x: &losses::ModeSplit| x.loss_kj[losses::Mode::EngineCharging.index()];
            said.push(format!(
                "{s} {:+.0} kJ ({:+.0} %): most in {} ({:+.0} kJ) and {} ({:+.0} kJ); charging from the engine {:.0} kJ against rule-cdcs's {:.0} kJ",
                l - bl,
                100.0 * (l - bl) / bl.max(1e-9),
                d[0].1,
                d[0].0,
                d[1].1,
                d[1].0,
                charge(&m),
                charge(&base)
            ));
        }
        let (hi, chg) = (
            losses::Mode::ElectricAbove100.index(),
            losses::Mode::EngineCharging.index(),
        );
        let currents: Vec<String> = c
            .scored()
            .iter()
            .filter_map(|s| {
                let m = split_over(c, &trips, s)?;
                (m.time_s[hi] > 0.0).then(|| {
                    format!(
                        "{s} {:.0} A at ≥ 100 km/h against {:.0} A below",
                        m.mean_current_a(losses::Mode::ElectricAbove100),
                        m.mean_current_a(losses::Mode::ElectricBelow100)
                    )
                })
            })
            .collect();
        let _ = writeln!(
            md,
            "Against rule-cdcs: {}.\n\n\
             **Why the direction is the thesis's opposite.** Two modes carry the difference. \
             (1) Electric driving at or above 100 km/h: rule-cdcs has {:.0} kJ there — its \
             logic starts the engine at high speed and power — while the ECMS variants spend a \
             large part of their charge there, where the motor's power and so the current are \
             high (mean |i|: {}) and `R·i²` grows with the square of the current. (2) Charging \
             from the engine ({:.0} kJ for rule-cdcs): ECMS and the DP shift load between \
             engine and battery along the whole trip, and charge made by the engine and spent \
             later passes the resistance twice. Both save fuel — they put the battery's energy \
             where the engine would be least efficient — and both raise the loss and the Ah \
             throughput. In the thesis the ECMS variants lost less than the rule-based CDCS \
             (whose rules also hand the wheels to the engine above 100 km/h). To reproduce that \
             direction here a controller must keep the battery's current low where it spends \
             charge: keep the car's 100 km/h limit on electric driving inside ECMS, or price \
             the loss (`ecms-battery`, or the weighted DP of `emsbench pareto`, whose front \
             shows what that costs in fuel). The thesis does not say whether its ECMS kept the \
             speed limit; ours does not, and that is the largest term.\n",
            said.join("; "),
            base.loss_kj[hi],
            currents.join("; "),
            base.loss_kj[chg]
        );
    }
    // Per-trip tables for the thesis's long trip and the longest.
    for t in ["trip1", "trip4"].iter().filter(|t| trips.contains(t)) {
        let _ = writeln!(md, "**{t}**, battery loss by mode [kJ]:\n");
        losses_table(md, c, &[t]);
    }
    // A stacked bar per trip.
    let palette = crate::plot::PALETTE;
    for t in trips {
        let strategies: Vec<&str> = c
            .strategies()
            .into_iter()
            .filter(|s| c.trajectory(t, s).is_some())
            .collect();
        let splits: Vec<losses::ModeSplit> = strategies
            .iter()
            .filter_map(|s| c.trajectory(t, s).map(losses::split))
            .collect();
        let bars = crate::plot::StackedBars {
            title: format!("{t}: battery loss ∫R·i² dt by operating mode"),
            x_label: "strategy".into(),
            y_label: "battery loss [kJ]".into(),
            groups: strategies.iter().map(|s| s.to_string()).collect(),
            series: losses::MODES
                .iter()
                .enumerate()
                .map(|(i, m)| {
                    (
                        m.label().to_string(),
                        splits.iter().map(|x| x.loss_kj[i]).collect(),
                        palette[i % palette.len()],
                    )
                })
                .collect(),
        };
        let name = format!("losses_{}", file_stem(t));
        image(
            md,
            &format!("{t}: battery loss by mode"),
            &chart_path(&name),
        );
        jobs.push((
            chart_path(&name),
            Box::new(move |p: &Path| crate::plot::stacked_bars(&bars, p)),
        ));
    }
}

/// The report's section: the DP's fuel-against-battery-loss front.
fn section_pareto<'a>(md: &mut String, jobs: &mut Vec<Job<'a>>, sh: &'a Shared<'a>) {
    let fronts = sh.r.pareto;
    if fronts.is_empty() {
        return;
    }
    md.push_str("## Fuel against battery loss: the DP's front\n\n");
    md.push_str(
        "Per cycle beyond the electric range, the DP solves min fuel + w·∫R·i² dt for each \
         loss weight w [g/kJ] (the front), and each strategy's point is measured against it: \
         its corrected fuel above the front's at its own loss [g], and its loss above the \
         front's at its own fuel [kJ] (— where it lies beyond the front's end, as the PMP \
         does within the grid's tolerance). `ecms-battery` prices the loss in its \
         Hamiltonian.\n\n",
    );
    let mut names: Vec<&str> = Vec::new();
    for p in fronts {
        for s in &p.strategies {
            if !names.contains(&s.strategy.as_str()) {
                names.push(&s.strategy);
            }
        }
    }
    let mut head = vec!["cycle".to_string()];
    for n in &names {
        head.push(format!("{n} fuel above g"));
        head.push(format!("{n} loss above kJ"));
    }
    let rows: Vec<Vec<String>> = fronts
        .iter()
        .map(|p| {
            let mut row = vec![md_escape(&p.cycle)];
            for n in &names {
                let s = p.strategies.iter().find(|s| s.strategy == *n);
                row.push(signed(s.and_then(|s| s.fuel_above_front_g), 1));
                row.push(signed(s.and_then(|s| s.battery_above_front), 0));
            }
            row
        })
        .collect();
    table(md, &head, &rows);
    for p in fronts {
        let name = format!("pareto_{}", file_stem(&p.cycle));
        image(
            md,
            &format!("{}: fuel against battery loss", p.cycle),
            &chart_path(&name),
        );
        jobs.push((
            chart_path(&name),
            Box::new(move |path: &Path| crate::analysis::pareto_chart(p, path)),
        ));
    }
}

/// The report's section: Drive-cycle layout.
fn section_layout<'a>(md: &mut String, sh: &'a Shared<'a>) {
    let c = &sh.c;
    md.push_str("## Drive-cycle layout: trip2 (city first) vs trip3 (highway first)\n\n");
    let (a, b) = ("trip2", "trip3");
    if c.row(a, "dp").is_none() || c.row(b, "dp").is_none() {
        md.push_str("Needs trip2 and trip3 (with the DP) in the run.\n\n");
    } else {
        md.push_str(
            "The same segments in the opposite order. The DP sees the whole trip, so its \
             fuel hardly depends on the order; a causal strategy that discharges by distance \
             pays for spending charge in the wrong place.\n\n",
        );
        let head: Vec<String> = [
            "strategy",
            "trip2 g",
            "trip3 g",
            "trip3 − trip2 %",
            "trip2 gap %",
            "trip3 gap %",
            "trip2 losses kJ",
            "trip3 losses kJ",
            "trip2 starts",
            "trip3 starts",
        ]
        .map(String::from)
        .to_vec();
        let rows: Vec<Vec<String>> = c
            .strategies()
            .iter()
            .map(|s| {
                let (ra, rb) = (c.row(a, s), c.row(b, s));
                let g = |r: Option<&crate::run::Row>| r.and_then(|r| r.fuel_corrected_g);
                vec![
                    s.to_string(),
                    f(g(ra), 1),
                    f(g(rb), 1),
                    signed(tables::change_pct(g(rb), g(ra)), 2),
                    signed(ra.and_then(|r| r.gap_pct), 2),
                    signed(rb.and_then(|r| r.gap_pct), 2),
                    f(ra.and_then(|r| r.battery_loss_kj), 0),
                    f(rb.and_then(|r| r.battery_loss_kj), 0),
                    ra.and_then(|r| r.engine_starts)
                        .map_or("—".into(), |n| n.to_string()),
                    rb.and_then(|r| r.engine_starts)
                        .map_or("—".into(), |n| n.to_string()),
                ]
            })
            .collect();
        table(md, &head, &rows);
        // Where each strategy spends its charge on the two trips.
        let (hi, lo, chg) = (
            losses::Mode::ElectricAbove100.index(),
            losses::Mode::ElectricBelow100.index(),
            losses::Mode::EngineCharging.index(),
        );
        md.push_str(
            "Where the charge goes — battery energy discharged electrically below and at or \
             above 100 km/h, charged from the engine [kWh], and the loss of the electric \
             driving at or above 100 km/h [kJ]:\n\n",
        );
        let head: Vec<String> = [
            "strategy",
            "trip2 EV<100 kWh",
            "trip3 EV<100 kWh",
            "trip2 EV≥100 kWh",
            "trip3 EV≥100 kWh",
            "trip2 from engine kWh",
            "trip3 from engine kWh",
            "trip2 EV≥100 loss kJ",
            "trip3 EV≥100 loss kJ",
        ]
        .map(String::from)
        .to_vec();
        let mut layout = Vec::new();
        let rows: Vec<Vec<String>> = c
            .strategies()
            .iter()
            .filter_map(|s| {
                let (ta, tb) = (c.trajectory(a, s)?, c.trajectory(b, s)?);
                let (ma, mb) = (losses::split(ta), losses::split(tb));
                layout.push((s.to_string(), ma.clone(), mb.clone()));
                Some(vec![
                    s.to_string(),
                    format!("{:.2}", ma.energy_kwh[lo]),
                    format!("{:.2}", mb.energy_kwh[lo]),
                    format!("{:.2}", ma.energy_kwh[hi]),
                    format!("{:.2}", mb.energy_kwh[hi]),
                    format!("{:.2}", -ma.energy_kwh[chg]),
                    format!("{:.2}", -mb.energy_kwh[chg]),
                    format!("{:.0}", ma.loss_kj[hi]),
                    format!("{:.0}", mb.loss_kj[hi]),
                ])
            })
            .collect();
        table(md, &head, &rows);
        let find = |s: &str| layout.iter().find(|(n, _, _)| n == s);
        if let (Some((_, ra, rb)), Some((_, ea, eb))) = (find(BASELINE), find("ecms-cdcs")) {
            let _ = writeln!(
                md,
                "**Why the order matters here the other way from the thesis.** rule-cdcs \
                 drives electrically only below 100 km/h, so whichever comes first it spends its \
                 charge on the city segments ({:.2} kWh on trip2, {:.2} on trip3) and the order \
                 hardly moves its fuel. ecms-cdcs depletes with s ≈ 0 wherever the battery can \
                 drive: on trip3 the highway comes first and it spends {:.2} kWh electrically at \
                 or above 100 km/h ({:.2} on trip2), at high current ({:.0} kJ of loss there \
                 against {:.0}), and then meets the city with an empty battery, where the engine \
                 runs at its least efficient loads — +{:.1} % fuel. The thesis's rule-based \
                 controller had the same 100 km/h limit and was still the order-sensitive one; \
                 what made it so (its other rules, its logged trips) the thesis does not let us \
                 reproduce, and its ECMS's robustness would follow if that ECMS kept the speed \
                 limit, which the thesis does not say. Here the rule is speed-limited and \
                 ECMS-CDCS is not, so the sensitivity moves to ECMS-CDCS. \
                 Blended ECMS spreads the charge by distance and loses less to the order ({}).\n",
                ra.energy_kwh[lo],
                rb.energy_kwh[lo],
                eb.energy_kwh[hi],
                ea.energy_kwh[hi],
                eb.loss_kj[hi],
                ea.loss_kj[hi],
                tables::change_pct(
                    c.row(b, "ecms-cdcs").and_then(|r| r.fuel_corrected_g),
                    c.row(a, "ecms-cdcs").and_then(|r| r.fuel_corrected_g)
                )
                .unwrap_or(0.0),
                signed(
                    tables::change_pct(
                        c.row(b, "ecms-blended").and_then(|r| r.fuel_corrected_g),
                        c.row(a, "ecms-blended").and_then(|r| r.fuel_corrected_g)
                    ),
                    1
                ) + " %"
            );
        }
        md.push_str("SoC and fuel along both trips: see the per-cycle charts below.\n\n");
    }
}

/// The report's section: Trip-distance estimate.
fn section_estimate<'a>(md: &mut String, jobs: &mut Vec<Job<'a>>, sh: &'a Shared<'a>) {
    let r = sh.r;
    md.push_str("## Trip-distance estimate\n\n");
    let est = tables::estimate_table(r.estimate);
    if est.rows.is_empty() {
        md.push_str(if r.experiments {
            "Not run: it needs the DP and a cycle beyond the electric range (and is skipped \
             when the run is interrupted).\n\n"
        } else {
            "Not run: the run was started with `--no-experiments`.\n\n"
        });
    } else {
        md.push_str(
            "ecms-blended spreads the charge linearly over the distance it is told the trip \
             will last. Here it is rerun with estimates from −30 % to +30 % of the true \
             distance on every cycle beyond the electric range; the curve is its gap to the \
             DP. Too short an estimate empties the battery early and ends on the engine; too \
             long a one leaves charge unused (which the correction does not refund). The \
             errors are against the true distance: the +0 % column is the true distance, \
             while the gap table's ecms-blended runs with the cycle's own estimate (a \
             trip's is a little short, e.g. trip1's 80 km for 88.1 km: `emsbench cycles`), \
             so the two differ.\n\n",
        );
        let mut head = vec!["cycle".to_string()];
        head.extend(est.errors_pct.iter().map(|e| format!("{e:+.0} %")));
        let mut rows: Vec<Vec<String>> = est
            .rows
            .iter()
            .map(|(cy, gaps)| {
                let mut row = vec![md_escape(cy)];
                row.extend(gaps.iter().map(|g| signed(*g, 2)));
                row
            })
            .collect();
        let mut mean_row = vec!["**mean**".to_string()];
        mean_row.extend(est.mean.iter().map(|g| format!("**{}**", signed(*g, 2))));
        rows.push(mean_row);
        table(md, &head, &rows);
        let file = chart_path("estimate");
        image(md, "gap against the estimate error", &file);
        let chart = figures::estimate_chart(&est);
        jobs.push((file, Box::new(move |p| plot::line_chart(&chart, p))));
    }
}

/// The report's section: Equivalence factor.
fn section_factors<'a>(md: &mut String, jobs: &mut Vec<Job<'a>>, sh: &'a Shared<'a>) {
    let r = sh.r;
    let c = &sh.c;
    let s_sustain = sh.s_sustain;
    md.push_str("## Equivalence-factor validation\n\n");
    let v = tables::factor_validation(c, s_sustain);
    if v.cycles.is_empty() || v.pmp_s0.iter().all(Option::is_none) {
        md.push_str("Needs PMP and at least one cycle beyond the electric range.\n\n");
    } else {
        md.push_str(
            "PMP's s0 is the optimal constant co-state of each trip (as an equivalence \
             factor, `λ = −s·3600·Q·Voc/Q_lhv`). The estimates: the DP's own co-state along \
             its optimal path converted to s (a check of both solvers), the sweep's \
             s_sustain (one number for every trip), and the s(t) the causal ECMS variants \
             actually used — ecms-cdcs only in its charge-sustaining phase, since in charge \
             depletion its s is driven to 0 on purpose. *Spread* is the standard deviation \
             of s(t) within a trip (averaged over trips), *across* that of the per-trip \
             means; *error* is against PMP's s0.\n\n",
        );
        let head: Vec<String> = [
            "estimate",
            "mean s",
            "spread within trip",
            "across trips",
            "mean error %",
            "max |error| %",
        ]
        .map(String::from)
        .to_vec();
        let mut rows = vec![vec![
            "PMP s0 (reference)".to_string(),
            f(tables::mean(v.pmp_s0.iter().copied()), 3),
            "0".into(),
            f(tables::std_dev(v.pmp_s0.iter().copied()), 3),
            "0".into(),
            "0".into(),
        ]];
        rows.extend(v.estimates.iter().map(|e| {
            vec![
                e.name.clone(),
                f(e.mean, 3),
                f(e.spread, 3),
                f(e.across, 3),
                signed(e.error_pct, 1),
                f(e.max_abs_error_pct, 1),
            ]
        }));
        table(md, &head, &rows);
        let mut head = vec!["cycle".to_string(), "PMP s0".to_string()];
        head.extend(v.estimates.iter().map(|e| e.name.clone()));
        let rows: Vec<Vec<String>> = v
            .cycles
            .iter()
            .enumerate()
            .map(|(i, cy)| {
                let mut row = vec![md_escape(cy), f(v.pmp_s0[i], 3)];
                row.extend(v.estimates.iter().map(|e| {
                    e.values[i].map_or("—".into(), |(m, sd)| format!("{m:.3} ± {sd:.3}"))
                }));
                row
            })
            .collect();
        table(md, &head, &rows);
        let file = chart_path("ef_validation");
        image(md, "equivalence-factor estimates", &file);
        let chart = figures::validation_chart(&v);
        jobs.push((file, Box::new(move |p| plot::line_chart(&chart, p))));
    }
    if let Some(sw) = r.sweep {
        let _ = writeln!(
            md,
            "### The sweep ({}, {} constant-s runs from SoC {:.2})\n",
            sw.cycle,
            sw.points.len(),
            sw.soc_start
        );
        md.push_str(
            "Constant-s ECMS runs give (battery energy, fuel energy) points; the slope of \
             the charging runs' line is s_dis, that of the discharging runs' line s_chg, and \
             s_sustain = (s_dis + s_chg)/2 (thesis figure 4.2). The thesis found its values \
             for its own model; ours are the model's.\n\n",
        );
        let head: Vec<String> = ["", "s_dis", "s_chg", "s_sustain"]
            .map(String::from)
            .to_vec();
        let rows = vec![
            vec![
                "this model".into(),
                format!("{:.3}", sw.s_dis),
                format!("{:.3}", sw.s_chg),
                format!("{:.3}", sw.s_sustain),
            ],
            vec![
                "thesis".into(),
                format!("{:.2}", THESIS_SWEEP.0),
                format!("{:.2}", THESIS_SWEEP.1),
                format!("{:.2}", THESIS_SWEEP.2),
            ],
        ];
        table(md, &head, &rows);
        let file = chart_path("sweep");
        image(md, "equivalence-factor sweep", &file);
        let sw = sw.clone();
        jobs.push((
            file,
            Box::new(move |p| crate::analysis::sweep_chart(&sw, p)),
        ));
    }
}

/// The report's section: Engine and machines on the featured cycle.
fn section_machines<'a>(md: &mut String, jobs: &mut Vec<Job<'a>>, sh: &'a Shared<'a>) {
    let r = sh.r;
    let c = &sh.c;
    let line = Some(figures::best_line(r.model));
    if let Some(cy) = featured(c)
        .filter(|cy| !figures::map_panels(c, cy, &None, &r.model.vehicle.engine).is_empty())
    {
        let _ = writeln!(
            md,
            "## How the engine and the motors are used ({})\n",
            md_escape(cy)
        );
        md.push_str(
            "Engine-on operating points of each strategy over the fuel map's brake-efficiency \
             contours with the best-efficiency line (the least-fuel speed and torque at each \
             power; for a series genset, of engine and generator together), and the speed \
             profile coloured by which machine delivers the traction \
             power (thesis figure 6.1: EM where it gives at least twice the engine's power, \
             ICE for the reverse).\n\n",
        );
        let panels = figures::map_panels(c, cy, &line, &r.model.vehicle.engine);
        md.push_str(
            "Distance of each strategy's engine-on points to the engine's own \
             best-efficiency line at equal shaft power: the mean speed distance, and the \
             fuel burnt above what the line's points would burn for the same powers.\n\n\
             | strategy | engine-on steps | mean distance [rpm] | fuel above the line |\n\
             |---|---|---|---|\n",
        );
        for s in c.strategies() {
            let Some(t) = c.trajectory(cy, s) else {
                continue;
            };
            let on: Vec<(f64, f64)> = t
                .points
                .iter()
                .filter(|p| p.engine_on)
                .map(|p| (p.engine_radps, p.engine_torque_nm))
                .collect();
            if let Some((dw, extra)) = r.model.vehicle.engine.distance_to_best_line(&on) {
                let _ = writeln!(
                    md,
                    "| {} | {} | {:.0} | {:+.2} % |",
                    md_escape(s),
                    on.len(),
                    dw / crate::vehicle::RPM,
                    100.0 * extra
                );
            }
        }
        md.push('\n');
        let n = panels.len().max(1);
        let cols = if n > 1 { 2 } else { 1 };
        let grid_rows = n.div_ceil(cols);
        let file = chart_path(&format!("engine_map_{}", file_stem(cy)));
        image(md, "engine operating points", &file);
        let grid = plot::EfficiencyGrid::of(&r.model.vehicle.engine);
        jobs.push((
            file,
            Box::new(move |p| plot::engine_map_panels(&grid, &panels, (grid_rows, cols), p)),
        ));
        let charts = figures::machine_use_panels(c, cy);
        let file = chart_path(&format!("machine_use_{}", file_stem(cy)));
        image(md, "which machine drives", &file);
        jobs.push((
            file,
            Box::new(move |p| plot::panels(&charts, (grid_rows, cols), (800, 450), p)),
        ));
    }
}

/// The report's section: Per cycle.
fn section_per_cycle<'a>(md: &mut String, jobs: &mut Vec<Job<'a>>, sh: &'a Shared<'a>) {
    let r = sh.r;
    let c = &sh.c;
    let s_sustain = sh.s_sustain;
    md.push_str("## Per cycle\n\n");
    md.push_str(
        "SoC, cumulative fuel and accumulated battery losses against distance for every \
         strategy (DP bold, black, drawn beneath the others so that a strategy on its \
         path — PMP most of all — stays visible; the fuel panel's legend names the \
         colours of all three); for cycles beyond the electric range also the \
         equivalence factor along the trip.\n\n",
    );
    for cy in c.cycles() {
        if c.strategies().iter().all(|s| c.trajectory(cy, s).is_none()) {
            continue;
        }
        let _ = writeln!(md, "### {}\n", md_escape(cy));
        let file = chart_path(&format!("cycle_{}", file_stem(cy)));
        image(md, &format!("{}: SoC, fuel, losses", md_escape(cy)), &file);
        let charts = figures::cycle_panels(c, r.model, cy);
        jobs.push((
            file,
            Box::new(move |p| plot::panels(&charts, (3, 1), (1100, 430), p)),
        ));
        if c.target_active(cy) {
            let file = chart_path(&format!("s_{}", file_stem(cy)));
            image(md, &format!("{}: s(t)", md_escape(cy)), &file);
            let chart = figures::factor_chart(c, cy, s_sustain);
            jobs.push((file, Box::new(move |p| plot::line_chart(&chart, p))));
        }
    }
}

/// The report's section: Every case.
fn section_cases<'a>(md: &mut String, sh: &'a Shared<'a>) {
    let r = sh.r;
    md.push_str("## Every case\n\n");
    let head: Vec<String> = [
        "cycle",
        "strategy",
        "status",
        "km",
        "fuel g",
        "L/100 km",
        "corrected g",
        "SoC_N",
        "gap %",
        "gap g",
        "losses kJ",
        "Ah",
        "starts",
        "EV share %",
        "runtime s",
    ]
    .map(String::from)
    .to_vec();
    let rows: Vec<Vec<String>> = r
        .cases
        .iter()
        .map(|c| {
            let w = &c.row;
            vec![
                md_escape(&w.cycle),
                w.strategy.clone(),
                match &w.message {
                    Some(m) => format!("{}: {}", w.status, md_escape(&m.replace('\n', " "))),
                    None => w.status.to_string(),
                },
                f(w.distance_km, 1),
                f(w.fuel_g, 1),
                f(w.fuel_l_per_100km, 2),
                f(w.fuel_corrected_g, 1),
                f(w.soc_final, 3),
                signed(w.gap_pct, 2),
                signed(w.gap_g, 1),
                f(w.battery_loss_kj, 0),
                f(w.ah_throughput, 1),
                w.engine_starts.map_or("—".into(), |n| n.to_string()),
                f(w.ev_share.map(|x| 100.0 * x), 1),
                format!("{:.2}", w.runtime_s),
            ]
        })
        .collect();
    table(md, &head, &rows);
}
