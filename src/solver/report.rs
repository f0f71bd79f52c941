//! The DP's result as one typed record: what `emsbench dp --json` writes.

use serde::Serialize;

use super::{DpSolution, DpStatus, Problem};
use crate::sim::SimResult;

/// The DP's figures: the replayed optimum's metrics where there is an optimum
/// and a vehicle (the same metrics as every strategy), else the path's own sums
/// on the problem; the solver's figures always. A figure that does not exist (no
/// optimum) is `None` (`null` in JSON), never a zero.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DpReport {
    /// Cycle name.
    pub cycle: String,
    /// `dp`.
    pub strategy: String,
    /// Distance \[km\].
    pub distance_km: Option<f64>,
    /// Duration \[s\] (with a vehicle).
    pub duration_s: Option<f64>,
    /// Fuel including start fuel \[g\].
    pub fuel_g: Option<f64>,
    /// Fuel \[L/100 km\].
    pub fuel_l_per_100km: Option<f64>,
    /// Fuel corrected for ending below the target \[g\] (the DP ends on or above
    /// it: its fuel).
    pub fuel_corrected_g: Option<f64>,
    /// Equivalence factor of the correction (with a vehicle).
    pub s_correction: Option<f64>,
    /// Mean of the DP's co-state as an equivalence factor (with a vehicle).
    pub s_mean: Option<f64>,
    /// Final SoC.
    pub soc_final: Option<f64>,
    /// The SoC target.
    pub soc_target: f64,
    /// `∫ R·i² dt` \[kJ\].
    pub battery_loss_kj: Option<f64>,
    /// `∫ |i| dt / 3600` \[Ah\].
    pub ah_throughput: Option<f64>,
    /// Engine starts.
    pub engine_starts: Option<usize>,
    /// Share of the distance driven with the engine off.
    pub ev_share: Option<f64>,
    /// Distance at which the SoC first reached the target \[km\] (with a vehicle).
    pub charge_depleting_km: Option<f64>,
    /// `optimal` or `infeasible`.
    pub status: &'static str,
    /// Why it is infeasible, with the step and time.
    pub reason: Option<String>,
    /// The step where it fails.
    pub infeasible_step: Option<usize>,
    /// Grid spacing of the path reported (the finest pass of a refinement).
    pub soc_step: f64,
    /// Grid spacing of the first, uniform pass.
    pub soc_step_base: f64,
    /// Half-width of the last refinement's band around the path (SoC), when
    /// the path is a refinement's.
    pub band_half_width: Option<f64>,
    /// Refinement passes run.
    pub refinements: usize,
    /// The proven lower bound on the optimum of the continuous-SoC problem
    /// \[g\]; `None` when none is proven (`lower_bound_note` says why).
    pub lower_bound_g: Option<f64>,
    /// Why no lower bound is reported.
    pub lower_bound_note: Option<String>,
    /// `fuel_g − lower_bound_g` \[g\]: how far above the optimum the path can be.
    pub bracket_g: Option<f64>,
    /// `100·bracket_g/lower_bound_g` \[%\].
    pub bracket_pct: Option<f64>,
    /// The tolerance asked for (`--tolerance`), % and g.
    pub tolerance_pct: Option<f64>,
    /// The tolerance's absolute floor \[g\].
    pub tolerance_g: Option<f64>,
    /// Whether the bracket is within the tolerance.
    pub certified: bool,
    /// The price of chemical energy of the bound's dual \[g/J\].
    pub bound_price_g_per_j: Option<f64>,
    /// Wall time of the bound \[s\].
    pub bound_s: Option<f64>,
    /// The DP kernel that ran (`portable`, `avx2`, `avx512`, `neon`; see
    /// [`crate::solver::dp::Kernel`]): every one gives the same bits.
    pub simd: &'static str,
    /// SoC grid points.
    pub soc_points: usize,
    /// Engine-temperature grid points of an n-state solve (a car with an
    /// engine thermal model), `None` for the one-state DP.
    pub temperature_points: Option<usize>,
    /// Their spacing \[K\].
    pub temperature_step_k: Option<f64>,
    /// Engine states carried (1 or 2).
    pub engine_states: usize,
    /// Steps × SoC points × engine states × candidates.
    pub evaluations: u64,
    /// Evaluations per second of the backward pass.
    pub evaluations_per_s: f64,
    /// Backward pass \[s\].
    pub backward_s: f64,
    /// Forward pass \[s\].
    pub forward_s: f64,
    /// Bytes per state and stage of the cost-to-go history.
    pub state_bytes: usize,
    /// Stages where the pruning rule held.
    pub pruned_stages: usize,
    /// The grid's cost-to-go at the initial state \[g\] (`None` when infinite).
    pub cost_to_go_g: Option<f64>,
    /// Peak resident memory of the process \[MB\] (Linux).
    pub peak_memory_mb: Option<f64>,
    /// Wall time \[s\].
    pub runtime_s: f64,
}

/// Peak resident memory of this process \[MB\], where the system tells it.
pub fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

impl DpReport {
    /// Whether the DP found the optimum.
    pub fn is_optimal(&self) -> bool {
        self.status == "optimal"
    }

    /// The record of `sol` on `problem`, with its replay where there is one;
    /// `None` when the solution's path is not one of the problem's.
    pub fn new(
        problem: &Problem,
        sol: &DpSolution,
        replay: Option<&SimResult>,
        runtime_s: f64,
    ) -> Option<Self> {
        let pm = sol.metrics(problem)?;
        let (status, reason, infeasible_step) = match &sol.status {
            DpStatus::Optimal => ("optimal", None, None),
            DpStatus::Infeasible {
                step,
                time_s,
                reason,
            } => (
                "infeasible",
                Some(format!("{reason} (step {step}, t = {time_s:.1} s)")),
                Some(*step),
            ),
        };
        let optimal = sol.status == DpStatus::Optimal;
        let cert = sol.certificate.as_ref();
        let temperature = sol.slow_axes.iter().find(|a| a.name == "engine_temp");
        let some = |x: f64| optimal.then_some(x);
        let mut r = DpReport {
            cycle: problem.cycle.clone(),
            strategy: "dp".into(),
            distance_km: some(pm.distance_km),
            duration_s: None,
            fuel_g: some(pm.fuel_g),
            fuel_l_per_100km: some(if pm.distance_km > 0.0 {
                pm.fuel_g / problem.fuel_density_g_per_l / (pm.distance_km / 100.0)
            } else {
                0.0
            }),
            fuel_corrected_g: some(pm.fuel_g),
            s_correction: None,
            s_mean: None,
            soc_final: some(pm.soc_final),
            soc_target: problem.soc.final_min,
            battery_loss_kj: some(pm.battery_loss_kj),
            ah_throughput: some(pm.ah_throughput),
            engine_starts: optimal.then_some(pm.engine_starts),
            ev_share: some(pm.ev_share),
            charge_depleting_km: None,
            status,
            reason,
            infeasible_step,
            soc_step: sol.soc_step,
            soc_step_base: cert.map_or(sol.soc_step, |c| c.base_step),
            band_half_width: cert.and_then(|c| c.band_half_width),
            refinements: cert.map_or(0, |c| c.refinements),
            lower_bound_g: cert.and_then(|c| c.lower_bound_g()),
            lower_bound_note: cert.and_then(|c| c.unavailable()),
            bracket_g: sol.bracket_g(),
            bracket_pct: sol.bracket_pct(),
            tolerance_pct: cert.and_then(|c| c.tolerance).map(|t| t.pct),
            tolerance_g: cert.and_then(|c| c.tolerance).map(|t| t.g),
            certified: sol.certified(),
            bound_price_g_per_j: cert
                .and_then(|c| c.lower_bound.as_ref().ok())
                .map(|b| b.price_g_per_j),
            bound_s: cert
                .and_then(|c| c.lower_bound.as_ref().ok())
                .map(|b| b.seconds),
            simd: sol.kernel.name(),
            soc_points: sol.soc_points,
            temperature_points: temperature.map(|a| a.nodes.len()),
            temperature_step_k: temperature
                .filter(|a| a.nodes.len() > 1)
                .map(|a| a.nodes[1] - a.nodes[0]),
            engine_states: sol.engine_states,
            evaluations: sol.evaluations,
            evaluations_per_s: sol.evaluations as f64 / sol.backward_s.max(1e-12),
            backward_s: sol.backward_s,
            forward_s: sol.forward_s,
            state_bytes: sol.state_bytes,
            pruned_stages: sol.pruned_stages,
            cost_to_go_g: sol.cost_to_go_g.is_finite().then_some(sol.cost_to_go_g),
            peak_memory_mb: peak_memory_mb(),
            runtime_s,
        };
        if let Some(run) = replay {
            let m = &run.metrics;
            r.cycle = m.cycle.clone();
            r.distance_km = Some(m.distance_km);
            r.duration_s = Some(m.duration_s);
            r.fuel_g = Some(m.fuel_g);
            r.fuel_l_per_100km = Some(m.fuel_l_per_100km);
            r.fuel_corrected_g = Some(m.fuel_corrected_g);
            r.s_correction = Some(m.s_correction);
            r.s_mean = m.s_mean;
            r.soc_final = Some(m.soc_final);
            r.soc_target = m.soc_target;
            r.battery_loss_kj = Some(m.battery_loss_kj);
            r.ah_throughput = Some(m.ah_throughput);
            r.engine_starts = Some(m.engine_starts);
            r.ev_share = Some(m.ev_share);
            r.charge_depleting_km = m.charge_depleting_km;
            // The bracket runs from the bound to the fuel reported, the
            // replay's: where the simulator burns more than the DP's model
            // (an engine thermal model outside the DP's state) the path's own
            // figure would understate it.
            if let (Some(l), true) = (r.lower_bound_g, optimal) {
                let b = m.fuel_g - l;
                r.bracket_g = Some(b);
                r.bracket_pct = (l > 0.0).then(|| 100.0 * b / l);
                r.certified = cert
                    .and_then(|c| c.tolerance)
                    .is_some_and(|t| b <= t.allowed_g(l));
            }
        }
        Some(r)
    }
}

/// One simulation of the shooting.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ShootingRun {
    /// The `s0` simulated (the splice runs repeat the upper end's).
    pub s0: f64,
    /// Its final SoC.
    pub soc_final: f64,
}

/// PMP's result as `emsbench pmp --json` writes it: the metrics of the returned
/// run (flattened) and the shooting's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PmpReport {
    /// The returned run's metrics.
    #[serde(flatten)]
    pub metrics: crate::sim::Metrics,
    /// `optimal`, `inactive`, `unreachable`, `iteration_limit`, `target_missed`,
    /// `state_constrained`.
    pub status: &'static str,
    /// The SoC co-state at the start \[g per unit SoC\].
    pub lambda0: f64,
    /// The equivalence factor at the start.
    pub s0: f64,
    /// Simulations run.
    pub iterations: usize,
    /// The splice step, where the two ends' paths were joined.
    pub switch_step: Option<usize>,
    /// `SoC_N − SoC_final`.
    pub soc_residual: f64,
    /// The residual `optimal` allows.
    pub soc_tolerance: f64,
    /// Whether the SoC-dependent co-state was integrated.
    pub dynamic_costate: bool,
    /// Whether the engine-state co-state was used.
    pub engine_costate: bool,
    /// Wall time of the shooting \[s\].
    pub solve_s: f64,
    /// Every simulation, in order.
    pub shooting: Vec<ShootingRun>,
    /// The arcs of the state-constrained shooting (start and end step, `s0`,
    /// the limit each ends on), empty where one co-state holds.
    pub arcs: Vec<super::pmp::PmpArc>,
}

impl PmpReport {
    /// The record of `sol`, shot with `settings`.
    pub fn new(sol: &super::PmpSolution, settings: &super::PmpSettings) -> Self {
        PmpReport {
            metrics: sol.run.metrics.clone(),
            status: sol.status.as_str(),
            lambda0: sol.lambda0,
            s0: sol.s0,
            iterations: sol.iterations,
            switch_step: sol.switch_step,
            soc_residual: sol.soc_residual,
            soc_tolerance: sol.soc_tolerance,
            dynamic_costate: settings.dynamic_costate,
            engine_costate: settings.engine_costate,
            solve_s: sol.solve_s,
            shooting: sol
                .history
                .iter()
                .map(|&(s0, soc_final)| ShootingRun { s0, soc_final })
                .collect(),
            arcs: sol.arcs.clone(),
        }
    }
}
