//! The convex cross-check: the continuous power split on a fixed engine on/off
//! schedule as a second-order cone programme ([`socp`], clarabel) on each
//! step's candidates' lower convex hull (or a convex quadratic fitted to it), its
//! solution evaluated on the true model (a forward simulation that follows the
//! programme's SoC path with the candidates of the scheduled engine state), and
//! the component maps' convex quadratic fits ([`fit`], faer) with their errors.

pub mod fit;
pub mod socp;

pub use socp::ConvexError;

use serde::Serialize;

use crate::cycle::DriveCycle;
use crate::model::{CandidateTable, Model, StepData};
use crate::powertrain::through_the_road;
use crate::sim::{self, SimOptions, SimResult, StepContext, Strategy, TripInfo};
use crate::solver::DpSolution;
use fit::FitErrors;
use socp::{hull_candidates, ConvexInput, ConvexSolution, ConvexStatus, FuelModel};

/// Follows the programme's SoC path: per step, among the battery-feasible
/// candidates of the scheduled engine state that lie on the step's lower convex
/// hull (the efficient ones), the one that lands nearest the programme's next
/// SoC (so the grid's rounding does not accumulate); the least-fuel feasible
/// candidate if none is.
struct Follower {
    schedule: Vec<bool>,
    soc: Vec<f64>,
    hull: Vec<Vec<usize>>,
}

impl Strategy for Follower {
    fn name(&self) -> &str {
        "convex"
    }
    fn reset(&mut self, _trip: &TripInfo) {}
    fn decide(&mut self, ctx: &StepContext) -> Option<usize> {
        let (k, t) = (ctx.k, ctx.table);
        let target = self.soc.get(k + 1).copied()?;
        self.hull[k]
            .iter()
            .copied()
            .filter(|&c| t.engine_on[c] == self.schedule[k])
            .filter_map(|c| {
                ctx.battery(c)
                    .ok()
                    .map(|b| (c, (b.soc_next - target).abs()))
            })
            .min_by(|a, b| {
                a.1.total_cmp(&b.1)
                    .then(t.fuel_g[a.0].total_cmp(&t.fuel_g[b.0]))
            })
            .map(|(c, _)| c)
            .or_else(|| sim::least_fuel_feasible(ctx))
    }
}

/// Errors of the component maps' convex quadratic fits (engine fuel power
/// against engine power, rear motor and ISG electrical against mechanical
/// power) at the speeds of the schedule's steps, as in Murgovski et al. 2012.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ComponentFits {
    /// The engine, at each engine-on step's speed.
    pub engine: FitErrors,
    /// The rear motor, at each step's motor speed (at rest: no fit).
    pub motor: FitErrors,
    /// The ISG, at each engine-on step's ISG speed.
    pub isg: FitErrors,
}

impl ComponentFits {
    /// Fits every component at the speeds of the steps (engine and ISG only
    /// where the schedule runs the engine); `None` for a layout other than
    /// through-the-road, whose machines the fits do not know.
    pub fn of(model: &Model, tables: &[CandidateTable], engine_on: &[bool]) -> Option<Self> {
        let v = &model.vehicle;
        let p = model.powertrain.through_the_road()?;
        let steps: Vec<(&through_the_road::Step, bool)> = tables
            .iter()
            .zip(engine_on)
            .filter_map(|(t, &on)| match &t.step {
                StepData::ThroughTheRoad(s) => Some((s, on)),
                #[allow(unreachable_patterns)]
                _ => None,
            })
            .collect();
        let engine: Vec<_> = steps
            .iter()
            .filter(|(_, on)| *on)
            .filter_map(|(s, _)| fit::engine_fit(&v.engine, s.engine_radps))
            .collect();
        let isg: Vec<_> = steps
            .iter()
            .filter(|(_, on)| *on)
            .filter_map(|(s, _)| fit::machine_fit(&p.isg, s.isg_radps()))
            .collect();
        let motor: Vec<_> = steps
            .iter()
            .filter_map(|(s, _)| fit::machine_fit(&p.motor, s.em_radps()))
            .collect();
        Some(ComponentFits {
            engine: FitErrors::of(&engine),
            motor: FitErrors::of(&motor),
            isg: FitErrors::of(&isg),
        })
    }
}

/// The cross-check's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CrossCheck {
    /// The programme's status.
    pub status: ConvexStatus,
    /// clarabel's own status word.
    pub solver_status: String,
    /// The engine schedule's source (`dp`, `rule-cdcs`).
    pub schedule: String,
    /// The per-step fuel model (`hull` or `quadratic`).
    pub fuel_model: FuelModel,
    /// Fuel of the solution on the true model (forward simulation) \[g\].
    pub fuel_g: f64,
    /// Its fuel corrected for the final SoC \[g\].
    pub fuel_corrected_g: f64,
    /// Final SoC on the true model.
    pub soc_final: f64,
    /// The convex model's fuel, start fuel of the schedule included \[g\].
    pub objective_g: f64,
    /// The schedule's own fuel (its source's run, corrected for the final SoC;
    /// the DP's fuel for the DP) \[g\].
    pub schedule_fuel_g: f64,
    /// Largest slack of the loss cone at the solver's point, relative to the
    /// step's loss.
    pub relaxation_gap: f64,
    /// Largest SoC change made by polishing to the tight point.
    pub polish_soc_shift: f64,
    /// Largest bound violation of the polished point (0: feasible).
    pub polish_violation: f64,
    /// Largest SoC distance of the true-model run from the programme's path.
    pub soc_tracking_max: f64,
    /// Largest error of a step's quadratic against its hull's vertices \[g\].
    pub fit_max_abs_g: f64,
    /// RMS over steps of those fits' RMS error \[g\].
    pub fit_rms_g: f64,
    /// The component maps' quadratic fits at the schedule's speeds (for the
    /// through-the-road layout, whose machines they know).
    pub component_fits: Option<ComponentFits>,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Solve time \[s\].
    pub solve_s: f64,
}

/// The engine schedule and reference the programme is built on.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// Where it comes from (`dp`, a strategy's name).
    pub source: String,
    /// Engine on/off per step.
    pub engine_on: Vec<bool>,
    /// SoC per sample 0..=N.
    pub soc: Vec<f64>,
    /// Terminal power per step \[W\].
    pub power_w: Vec<f64>,
    /// The source's fuel corrected for the final SoC \[g\] (for the DP, its fuel:
    /// it ends on the target).
    pub fuel_g: f64,
}

impl Schedule {
    /// The schedule of a DP solution.
    pub fn from_dp(dp: &DpSolution, tables: &[CandidateTable]) -> Result<Self, ConvexError> {
        if dp.path.len() != tables.len() || dp.soc.len() != tables.len() + 1 {
            return Err(ConvexError::Length {
                what: "DP solution",
                got: dp.path.len(),
                expected: tables.len(),
            });
        }
        Ok(Schedule {
            source: "dp".into(),
            engine_on: dp.engine_on.clone(),
            soc: dp.soc.clone(),
            power_w: (0..tables.len())
                .map(|k| tables[k].power_w[dp.path[k]])
                .collect(),
            fuel_g: dp.fuel_g,
        })
    }

    /// The schedule of a recorded run (the DP's replayed trajectory, or a
    /// strategy's), with its fuel.
    pub fn from_run(
        source: &str,
        t: &sim::Trajectory,
        fuel_g: f64,
        tables: &[CandidateTable],
    ) -> Result<Self, ConvexError> {
        let n = tables.len();
        if t.samples.len() != n + 1 {
            return Err(ConvexError::Length {
                what: "trajectory",
                got: t.samples.len().saturating_sub(1),
                expected: n,
            });
        }
        Ok(Schedule {
            source: source.into(),
            engine_on: t.samples[..n].iter().map(|x| x.engine_on).collect(),
            soc: t.samples.iter().map(|x| x.soc).collect(),
            power_w: (0..n)
                .map(|k| tables[k].power_w[t.samples[k].candidate])
                .collect(),
            fuel_g,
        })
    }
}

/// Runs the cross-check on an engine schedule with the given fuel model.
pub fn cross_check(
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    schedule: &Schedule,
    fuel_model: FuelModel,
) -> Result<(CrossCheck, ConvexSolution, SimResult), ConvexError> {
    let n = tables.len();
    let sch = schedule;
    if sch.engine_on.len() != n || sch.soc.len() != n + 1 || sch.power_w.len() != n {
        return Err(ConvexError::Length {
            what: "schedule",
            got: sch.engine_on.len(),
            expected: n,
        });
    }
    let cfg = &model.vehicle.config.battery;
    let input = ConvexInput {
        tables,
        engine_on: &sch.engine_on,
        soc_ref: &sch.soc,
        power_ref_w: &sch.power_w,
        battery: &model.vehicle.battery,
        soc_init: cfg.soc_init,
        soc_final: cfg.soc_final,
        fuel_model,
    };
    let (sol, models) = socp::solve(&input)?;
    let starts = sch
        .engine_on
        .iter()
        .scan(false, |prev, &on| {
            let s = on && !*prev;
            *prev = on;
            Some(s)
        })
        .filter(|&s| s)
        .count();
    let start_g = starts as f64 * model.vehicle.engine.start_fuel_g;
    let mut follower = Follower {
        schedule: sch.engine_on.clone(),
        soc: sol.soc.clone(),
        hull: (0..n)
            .map(|k| hull_candidates(&tables[k], sch.engine_on[k]))
            .collect(),
    };
    let run = sim::simulate_tables(
        model,
        cycle,
        tables,
        &mut follower,
        &SimOptions::default(),
        std::time::Instant::now(),
    )?;
    let errs = FitErrors::of(models.iter().map(|m| &m.fuel));
    let soc_tracking_max = run
        .trajectory
        .samples
        .iter()
        .zip(&sol.soc)
        .map(|(a, &b)| (a.soc - b).abs())
        .fold(0.0, f64::max);
    Ok((
        CrossCheck {
            status: sol.status,
            solver_status: sol.solver_status.clone(),
            schedule: sch.source.clone(),
            fuel_model,
            fuel_g: run.metrics.fuel_g,
            fuel_corrected_g: run.metrics.fuel_corrected_g,
            soc_final: run.metrics.soc_final,
            objective_g: sol.objective_g + start_g,
            schedule_fuel_g: sch.fuel_g,
            relaxation_gap: sol.relaxation_gap,
            polish_soc_shift: sol.polish_soc_shift,
            polish_violation: sol.polish_violation,
            soc_tracking_max,
            fit_max_abs_g: errs.max_abs_w,
            fit_rms_g: errs.rms_w,
            component_fits: ComponentFits::of(model, tables, &sch.engine_on),
            iterations: sol.iterations,
            solve_s: sol.solve_s,
        },
        sol,
        run,
    ))
}
