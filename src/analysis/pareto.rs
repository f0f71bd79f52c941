//! Fuel against battery use: the DP's Pareto front over a sweep of battery
//! weights, and every strategy's distance to it.
//!
//! Each weight `w` solves `min fuel + w·B` on the same candidate tables, with
//! `B` the battery's internal loss ∫R·i² dt \[kJ\] or its charge throughput
//! ∫|i| dt \[Ah\] ([`crate::vehicle::BatteryWeights`]); the replayed optimum gives
//! one point (corrected fuel, B). A strategy's point is measured against the
//! front two ways: its fuel minus the front's fuel at its own B (how much fuel
//! it wastes for the battery use it has), and its B minus the front's B at its
//! own fuel (how much battery it wastes for the fuel it burns).

use std::path::Path;

use serde::Serialize;

use crate::cycle::DriveCycle;
use crate::model::{CandidateTable, Model};
use crate::plot::{self, Chart, Mark, PlotError};
use crate::sim::{SimOptions, SimResult};
use crate::solver::{self, DpSettings, PmpSettings, Problem};
use crate::strategy::StrategySettings;
use crate::vehicle::BatteryWeights;

/// What the front trades fuel against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// Battery internal loss ∫R·i² dt \[kJ\], priced in g per kJ.
    Loss,
    /// Charge throughput ∫|i| dt \[Ah\], priced in g per Ah.
    Wear,
}

impl std::str::FromStr for Objective {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "loss" => Ok(Objective::Loss),
            "wear" => Ok(Objective::Wear),
            _ => Err(format!("`{s}`: the objective is loss or wear")),
        }
    }
}

impl Objective {
    /// The weights of `w` on this objective.
    pub fn weights(self, w: f64) -> BatteryWeights {
        match self {
            Objective::Loss => BatteryWeights {
                loss_g_per_kj: w,
                wear_g_per_ah: 0.0,
            },
            Objective::Wear => BatteryWeights {
                loss_g_per_kj: 0.0,
                wear_g_per_ah: w,
            },
        }
    }

    /// The battery measure of a run (kJ of loss, or Ah).
    pub fn measure(self, run: &SimResult) -> f64 {
        match self {
            Objective::Loss => run.metrics.battery_loss_kj,
            Objective::Wear => run.metrics.ah_throughput,
        }
    }

    /// The measure's axis label.
    pub fn label(self) -> &'static str {
        match self {
            Objective::Loss => "battery loss ∫R·i² dt [kJ]",
            Objective::Wear => "charge throughput ∫|i| dt [Ah]",
        }
    }

    /// The weight's unit.
    pub fn unit(self) -> &'static str {
        match self {
            Objective::Loss => "g/kJ",
            Objective::Wear => "g/Ah",
        }
    }

    /// The default sweep of weights.
    pub fn default_weights(self) -> Vec<f64> {
        match self {
            Objective::Loss => vec![0.0, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0],
            Objective::Wear => vec![0.0, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0],
        }
    }
}

/// A point of the DP's front.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrontPoint {
    /// The weight.
    pub weight: f64,
    /// Corrected fuel \[g\].
    pub fuel_corrected_g: f64,
    /// Battery loss \[kJ\].
    pub battery_loss_kj: f64,
    /// Charge throughput \[Ah\].
    pub ah_throughput: f64,
    /// Final SoC.
    pub soc_final: f64,
    /// The finest SoC step the DP's path was solved on (a certified solve
    /// refines in a band around its path).
    pub soc_step: f64,
    /// Refinement passes run (`--tolerance`).
    pub refinements: usize,
    /// The proven lower bound on the least fuel \[g\]: at w = 0 only (a
    /// weighted point minimises fuel + w·B, which the bound does not cover).
    pub lower_bound_g: Option<f64>,
    /// Why there is no lower bound (e.g. the weighted objective).
    pub lower_bound_note: Option<String>,
    /// The replayed fuel minus the lower bound \[g\].
    pub bracket_g: Option<f64>,
    /// The same in % of the lower bound.
    pub bracket_pct: Option<f64>,
    /// Whether the bracket is within `--tolerance`.
    pub certified: bool,
}

impl FrontPoint {
    /// Its battery use in `objective`'s measure (kJ of loss, or Ah).
    pub fn measure(&self, objective: Objective) -> f64 {
        match objective {
            Objective::Loss => self.battery_loss_kj,
            Objective::Wear => self.ah_throughput,
        }
    }
}

/// A strategy's point and its distances to the front.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StrategyPoint {
    /// Strategy.
    pub strategy: String,
    /// Corrected fuel \[g\], or the failure.
    pub fuel_corrected_g: Option<f64>,
    /// Battery loss \[kJ\].
    pub battery_loss_kj: Option<f64>,
    /// Charge throughput \[Ah\].
    pub ah_throughput: Option<f64>,
    /// Its fuel minus the front's fuel at its battery measure \[g\] (`None` when
    /// it uses less battery than the front's least).
    pub fuel_above_front_g: Option<f64>,
    /// Its battery measure minus the front's at its fuel (kJ or Ah; `None` when
    /// it burns less than the front's least fuel).
    pub battery_above_front: Option<f64>,
    /// Why it has no point.
    pub message: Option<String>,
}

/// The front and the strategies' points on one cycle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Pareto {
    /// Cycle.
    pub cycle: String,
    /// Vehicle.
    pub vehicle: String,
    /// What fuel is traded against.
    pub objective: Objective,
    /// The DP's points, by weight.
    pub front: Vec<FrontPoint>,
    /// The strategies' points.
    pub strategies: Vec<StrategyPoint>,
}

impl Pareto {
    /// The front and the strategies' points as CSV (`pareto.csv`): one row per
    /// DP point (`kind = front`) and per strategy, empty cells where a figure
    /// is missing.
    pub fn to_csv(&self) -> String {
        let m = match self.objective {
            Objective::Loss => "loss_kj",
            Objective::Wear => "ah",
        };
        let f = |x: Option<f64>| x.map_or(String::new(), |v| v.to_string());
        let mut csv = format!("kind,name,weight,fuel_corrected_g,battery_loss_kj,ah_throughput,fuel_above_front_g,{m}_above_front,lower_bound_g,bracket_g\n");
        for q in &self.front {
            csv.push_str(&format!(
                "front,dp,{},{},{},{},,,{},{}\n",
                q.weight,
                q.fuel_corrected_g,
                q.battery_loss_kj,
                q.ah_throughput,
                f(q.lower_bound_g),
                f(q.bracket_g)
            ));
        }
        for s in &self.strategies {
            csv.push_str(&format!(
                "strategy,{},,{},{},{},{},{},,\n",
                s.strategy,
                f(s.fuel_corrected_g),
                f(s.battery_loss_kj),
                f(s.ah_throughput),
                f(s.fuel_above_front_g),
                f(s.battery_above_front)
            ));
        }
        csv
    }
}

/// Why the front could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum ParetoError {
    /// A weight is negative or not finite.
    #[error("{0}")]
    Weight(String),
    /// A DP of the sweep failed or is infeasible.
    #[error("the DP at weight {weight}: {message}")]
    Dp {
        /// The weight.
        weight: f64,
        /// What went wrong.
        message: String,
    },
}

/// `y` at `x` on the piecewise-linear curve through `pts` (sorted by x); the
/// end value beyond the upper end when `flat_above`, `None` below the lower end
/// (or beyond the upper end otherwise).
fn on_curve(pts: &[(f64, f64)], x: f64, flat_above: bool) -> Option<f64> {
    let (first, last) = (pts.first()?, pts.last()?);
    if x < first.0 {
        return None;
    }
    if x >= last.0 {
        return flat_above.then_some(last.1);
    }
    let i = pts.windows(2).position(|w| x <= w[1].0)?;
    let ((x0, y0), (x1, y1)) = (pts[i], pts[i + 1]);
    Some(if x1 > x0 {
        y0 + (x - x0) / (x1 - x0) * (y1 - y0)
    } else {
        y0.min(y1)
    })
}

/// The front on `cycle` over `weights` and the points of `strategies` (causal
/// ones, `pmp`, `ecms-battery`), all on the same candidate tables.
#[allow(clippy::too_many_arguments)]
pub fn pareto(
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    objective: Objective,
    weights: &[f64],
    strategies: &[String],
    settings: &StrategySettings,
    dp: &DpSettings,
) -> Result<Pareto, ParetoError> {
    use rayon::prelude::*;
    for &w in weights {
        objective
            .weights(w)
            .check("--weights")
            .map_err(ParetoError::Weight)?;
    }
    if weights.is_empty() {
        return Err(ParetoError::Weight(
            "--weights: give at least one weight".into(),
        ));
    }
    let problem = Problem::from_tables(model, cycle, tables, dp.soc_step);
    // One weight after another: each DP uses every core already, and solving
    // them at once would multiply the memory the per-solve limit allows.
    let front: Vec<Result<FrontPoint, ParetoError>> = weights
        .iter()
        .map(|&w| {
            let s = DpSettings {
                battery: objective.weights(w),
                ..dp.clone()
            };
            let err = |message: String| ParetoError::Dp { weight: w, message };
            let r = solver::solve_dp_and_replay(
                &problem,
                model,
                cycle,
                tables,
                &s,
                &|_| {},
                std::time::Instant::now(),
            )
            .map_err(|e| err(e.to_string()))?;
            let run = r
                .run
                .as_ref()
                .ok_or_else(|| err(format!("{:?}", r.solution.status)))?;
            // The bracket as `emsbench dp` states it (from the replayed fuel).
            let report = solver::DpReport::new(&problem, &r.solution, Some(run), 0.0)
                .ok_or_else(|| err("the DP's path does not match its problem".into()))?;
            Ok(FrontPoint {
                weight: w,
                fuel_corrected_g: run.metrics.fuel_corrected_g,
                battery_loss_kj: run.metrics.battery_loss_kj,
                ah_throughput: run.metrics.ah_throughput,
                soc_final: run.metrics.soc_final,
                soc_step: report.soc_step,
                refinements: report.refinements,
                lower_bound_g: report.lower_bound_g,
                lower_bound_note: report.lower_bound_note,
                bracket_g: report.bracket_g,
                bracket_pct: report.bracket_pct,
                certified: report.certified,
            })
        })
        .collect();
    let mut front = front.into_iter().collect::<Result<Vec<_>, _>>()?;
    front.sort_by(|a, b| a.weight.total_cmp(&b.weight));
    let measure = |p: &FrontPoint| p.measure(objective);
    // The front as curves: fuel against the measure (ascending measure), and
    // the measure against fuel (ascending fuel).
    let mut by_measure: Vec<(f64, f64)> = front
        .iter()
        .map(|p| (measure(p), p.fuel_corrected_g))
        .collect();
    by_measure.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut by_fuel: Vec<(f64, f64)> = front
        .iter()
        .map(|p| (p.fuel_corrected_g, measure(p)))
        .collect();
    by_fuel.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let opts = SimOptions::default();
    let points = strategies
        .par_iter()
        .map(|name| {
            let run = if name == "pmp" {
                solver::shoot_pmp(model, cycle, tables, &PmpSettings::default(), &opts)
                    .map(|s| s.run)
                    .map_err(|e| e.to_string())
            } else {
                crate::strategy::build(name, settings, None)
                    .map_err(|e| e.to_string())
                    .and_then(|mut st| {
                        crate::sim::simulate_tables(
                            model,
                            cycle,
                            tables,
                            st.as_mut(),
                            &opts,
                            std::time::Instant::now(),
                        )
                        .map_err(|e| e.to_string())
                    })
            };
            match run {
                Ok(run) => {
                    let (f, b) = (run.metrics.fuel_corrected_g, objective.measure(&run));
                    StrategyPoint {
                        strategy: name.clone(),
                        fuel_corrected_g: Some(f),
                        battery_loss_kj: Some(run.metrics.battery_loss_kj),
                        ah_throughput: Some(run.metrics.ah_throughput),
                        fuel_above_front_g: on_curve(&by_measure, b, true).map(|front| f - front),
                        battery_above_front: on_curve(&by_fuel, f, true).map(|front| b - front),
                        message: None,
                    }
                }
                Err(message) => StrategyPoint {
                    strategy: name.clone(),
                    fuel_corrected_g: None,
                    battery_loss_kj: None,
                    ah_throughput: None,
                    fuel_above_front_g: None,
                    battery_above_front: None,
                    message: Some(message),
                },
            }
        })
        .collect();
    Ok(Pareto {
        cycle: cycle.name().to_string(),
        vehicle: model.vehicle.config.name.clone(),
        objective,
        front,
        strategies: points,
    })
}

/// The front (a line through the DP's points, labelled with their weights in
/// the legend) and each strategy's point.
pub fn pareto_chart(p: &Pareto, path: &Path) -> Result<(), PlotError> {
    let measure = |f: &FrontPoint| f.measure(p.objective);
    let mut c = Chart::new(
        format!(
            "{} on {}: fuel against battery use (DP front over weights)",
            p.vehicle, p.cycle
        ),
        p.objective.label(),
        "corrected fuel [g]",
    );
    let weights: Vec<String> = p.front.iter().map(|f| format!("{}", f.weight)).collect();
    c.add(
        format!(
            "DP front (w = {} {})",
            weights.join(", "),
            p.objective.unit()
        ),
        p.front
            .iter()
            .map(|f| (measure(f), f.fuel_corrected_g))
            .collect(),
        Mark::LinePoints,
    );
    // The DP black, every strategy in its colour of every chart.
    if let Some(front) = c.series.last_mut() {
        front.color = plot::strategy_color("dp");
    }
    for s in &p.strategies {
        let b = match p.objective {
            Objective::Loss => s.battery_loss_kj,
            Objective::Wear => s.ah_throughput,
        };
        match (s.fuel_corrected_g, b) {
            (Some(f), Some(b)) => {
                c.add_strategy(&s.strategy, s.strategy.clone(), vec![(b, f)], Mark::Points)
            }
            // No result: kept in the legend as n/a.
            _ => c.add_strategy(
                &s.strategy,
                format!("{}: n/a", s.strategy),
                Vec::new(),
                Mark::Points,
            ),
        };
    }
    plot::line_chart(&c, path)
}
