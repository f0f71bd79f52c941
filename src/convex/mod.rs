//! The convex cross-check: the continuous power split on a fixed engine on/off
//! schedule as a second-order cone programme ([`socp`], clarabel), with convex
//! quadratic models fitted by least squares ([`fit`], faer), and its solution
//! evaluated on the true model (a forward simulation that follows the
//! programme's battery power with the candidates of the scheduled engine state).

pub mod fit;
pub mod socp;

use serde::Serialize;

use crate::cycle::DriveCycle;
use crate::model::{CandidateTable, Model};
use crate::sim::{self, SimOptions, SimResult, StepContext, Strategy, TripInfo};
use crate::solver::DpSolution;
use socp::{hull_candidates, ConvexInput, ConvexSolution, ConvexStatus};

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

/// The cross-check's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CrossCheck {
    /// The programme's status.
    pub status: ConvexStatus,
    /// Fuel of the solution on the true model (forward simulation) [g].
    pub fuel_g: f64,
    /// Its fuel corrected for the final SoC [g].
    pub fuel_corrected_g: f64,
    /// Final SoC on the true model.
    pub soc_final: f64,
    /// The convex model's fuel, start fuel of the schedule included [g].
    pub objective_g: f64,
    /// The DP's fuel on the same schedule [g].
    pub dp_fuel_g: f64,
    /// Largest relative slack of the loss cone.
    pub relaxation_gap: f64,
    /// Largest error of a step's quadratic against its hull [g].
    pub fit_max_abs_g: f64,
    /// RMS over steps of the fits' RMS error [g].
    pub fit_rms_g: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Solve time [s].
    pub solve_s: f64,
}

/// The engine schedule and reference the programme is built on (the DP's).
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// Engine on/off per step.
    pub engine_on: Vec<bool>,
    /// SoC per sample 0..=N.
    pub soc: Vec<f64>,
    /// Terminal power per step [W].
    pub power_w: Vec<f64>,
    /// The reference's fuel [g].
    pub fuel_g: f64,
}

impl Schedule {
    /// The schedule of a DP solution.
    pub fn from_dp(dp: &DpSolution, tables: &[CandidateTable]) -> Result<Self, String> {
        if dp.path.len() != tables.len() || dp.soc.len() != tables.len() + 1 {
            return Err("the DP solution does not cover the cycle (was it optimal?)".into());
        }
        Ok(Schedule {
            engine_on: dp.engine_on.clone(),
            soc: dp.soc.clone(),
            power_w: (0..tables.len())
                .map(|k| tables[k].power_w[dp.path[k]])
                .collect(),
            fuel_g: dp.fuel_g,
        })
    }

    /// The schedule of a recorded run (e.g. the DP's replayed trajectory).
    pub fn from_run(
        t: &sim::Trajectory,
        fuel_g: f64,
        tables: &[CandidateTable],
    ) -> Result<Self, String> {
        let n = tables.len();
        if t.samples.len() != n + 1 {
            return Err("the trajectory does not cover the cycle".into());
        }
        Ok(Schedule {
            engine_on: t.samples[..n].iter().map(|x| x.engine_on).collect(),
            soc: t.samples.iter().map(|x| x.soc).collect(),
            power_w: (0..n)
                .map(|k| tables[k].power_w[t.samples[k].candidate])
                .collect(),
            fuel_g,
        })
    }
}

/// Runs the cross-check on an engine schedule (the DP's).
pub fn cross_check(
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    dp: &Schedule,
) -> Result<(CrossCheck, ConvexSolution, SimResult), String> {
    let n = tables.len();
    if dp.engine_on.len() != n || dp.soc.len() != n + 1 || dp.power_w.len() != n {
        return Err("the schedule does not cover the cycle".into());
    }
    let power_ref = dp.power_w.clone();
    let cfg = &model.vehicle.config.battery;
    let input = ConvexInput {
        tables,
        engine_on: &dp.engine_on,
        soc_ref: &dp.soc,
        power_ref_w: &power_ref,
        battery: &model.vehicle.battery,
        soc_init: cfg.soc_init,
        soc_final: cfg.soc_final,
    };
    let (sol, models) = socp::solve(&input).map_err(|e| e.to_string())?;
    let starts = dp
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
        schedule: dp.engine_on.clone(),
        soc: sol.soc.clone(),
        hull: (0..n)
            .map(|k| hull_candidates(&tables[k], dp.engine_on[k]))
            .collect(),
    };
    let run = sim::simulate_tables(
        model,
        cycle,
        tables,
        &mut follower,
        &SimOptions::default(),
        std::time::Instant::now(),
    )
    .map_err(|e| e.to_string())?;
    let fits = models.iter().map(|m| &m.fuel);
    let errs = fit::FitErrors::of(fits);
    Ok((
        CrossCheck {
            status: sol.status,
            fuel_g: run.metrics.fuel_g,
            fuel_corrected_g: run.metrics.fuel_corrected_g,
            soc_final: run.metrics.soc_final,
            objective_g: sol.objective_g + start_g,
            dp_fuel_g: dp.fuel_g,
            relaxation_gap: sol.relaxation_gap,
            fit_max_abs_g: errs.max_abs_w,
            fit_rms_g: errs.rms_w,
            iterations: sol.iterations,
            solve_s: sol.solve_s,
        },
        sol,
        run,
    ))
}
