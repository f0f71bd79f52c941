//! Pontryagin's minimum principle with shooting for the optimal co-state (SPEC §2).
//!
//! Per step the policy minimises the Hamiltonian over the step's candidate table,
//! the same minimisation as ECMS ([`crate::strategy::min_equivalent_fuel`]):
//! `m_fuel + m_start + s_k·P_chem·Δt/Q_lhv + [engine on]·d_{k+1}`, with the real
//! start fuel of the model and no heuristics (no perceived start penalty, no
//! minimum on-time).
//!
//! **Engine state.** The engine on/off flag is a discrete state with its own
//! co-state: `d_k = V_k(on) − V_k(off)`, the value of having the engine running,
//! from a two-state backward recursion of the Hamiltonian costs (exact for the
//! engine state; the SoC in the battery's current is taken along the blended
//! reference, linear in distance from SoC_init to SoC_final, as only `Voc` and `R`
//! depend on it). `d_k ∈ [−m_start, 0]`. Without it, a policy that books the start
//! fuel myopically keeps a started engine running (staying on costs no start),
//! and `SoC_N(s0)` jumps by several per cent of SoC at one value of `s0` (trip1:
//! 0.193 → 0.216), so the target cannot be met closely.
//!
//! **Co-state.** With SoC as the state, `SoĊ = −i/(3600·Q)` and the co-state
//! `λ = ∂J/∂SoC` [g per unit SoC] weighs `λ·ΔSoC`; the equivalent factor on chemical
//! power is `s = −λ·Q_lhv / (3600·Q·Voc(SoC))`.
//! - *Constant co-state* (default): `s(t) = s0`. Neglecting the internal resistance,
//!   `i ≈ P/Voc`, and the co-state equation `λ̇ = −∂H/∂SoC` gives exactly
//!   `d(λ/Voc)/dt = 0`: the co-state of the battery's *chemical energy* is constant
//!   even where `Voc` depends on SoC. So `s` constant is the better constant-co-state
//!   approximation than `λ` constant, and ECMS with a constant `s = s0` is the same
//!   policy (tested). The SoC co-state along the path is reported as
//!   `λ(t) = −s0·3600·Q·Voc(SoC(t)) / Q_lhv`.
//! - *SoC-dependent* (`dynamic_costate`): `λ` obeys the discrete co-state equation
//!   `λ_k = λ_{k+1} · ∂SoC_{k+1}/∂SoC_k` along the applied controls (the fuel does not
//!   depend on SoC), with `∂i/∂SoC` from `Voc(SoC)` and `R(SoC)` (central difference
//!   of the model's current).
//!
//! **Shooting.** `SoC_N(s0)` is non-decreasing in `s0` (up to the discreteness of the
//! candidates). If `s0 = 0` already ends at or above SoC_final the constraint is
//! inactive: `λ0 = 0`, every step takes the least fuel (all-electric where feasible).
//! Otherwise `s0` is bracketed by doubling from 1 and refined by the Illinois
//! variant of regula falsi (with a bisection safeguard) until `SoC_N` is within
//! `soc_tolerance` above the target or the bracket is below `1e-6` relative; the
//! feasible end of the bracket is returned. If even `s_max` cannot reach the target
//! the result says so (status `unreachable`) instead of looping.

use std::time::Instant;

use crate::cycle::DriveCycle;
use crate::error::SimError;
use crate::model::{CandidateTable, Model};
use crate::sim::{simulate_tables, SimOptions, SimResult, StepContext, Strategy, TripInfo};
use crate::strategy::{min_equivalent_fuel, Restriction};
use crate::vehicle::current_a;

/// The shooting stops refining `s0` when the bracket is this narrow (relative);
/// what remains of the jump in `SoC_N` is resolved by mixing the two ends in time.
const BRACKET_RTOL: f64 = 1e-6;

/// Settings of the PMP shooting.
#[derive(Debug, Clone, PartialEq)]
pub struct PmpSettings {
    /// Integrate the SoC-dependent co-state (`λ̇ = −∂H/∂SoC`) instead of a constant
    /// one.
    pub dynamic_costate: bool,
    /// Include the engine-state co-state `d_k` (default). Without it the start
    /// fuel is booked myopically: the pure constant-co-state Hamiltonian policy,
    /// identical to `ecms-const` without its heuristics.
    pub engine_costate: bool,
    /// `SoC_N` may end this much above the target.
    pub soc_tolerance: f64,
    /// Largest `s0` tried when bracketing.
    pub s_max: f64,
    /// Simulations allowed in total.
    pub max_iterations: usize,
}

impl Default for PmpSettings {
    fn default() -> Self {
        PmpSettings {
            dynamic_costate: false,
            engine_costate: true,
            soc_tolerance: 1e-4,
            s_max: 64.0,
            max_iterations: 80,
        }
    }
}

/// How the shooting ended.
#[derive(Debug, Clone, PartialEq)]
pub enum PmpStatus {
    /// `SoC_N` meets the target (within the tolerance, or at a jump of `SoC_N(s0)`
    /// that no `s0` resolves further).
    Optimal,
    /// The constraint is inactive: `s0 = 0` already ends at or above the target.
    Inactive,
    /// Even `s0 = s_max` ends below the target.
    Unreachable {
        /// `SoC_N` at `s_max`.
        soc_final: f64,
    },
    /// The iteration budget ran out before the tolerance was met (the best
    /// feasible `s0` found is returned).
    IterationLimit,
}

impl PmpStatus {
    /// Short name for JSON and reports.
    pub fn as_str(&self) -> &'static str {
        match self {
            PmpStatus::Optimal => "optimal",
            PmpStatus::Inactive => "inactive",
            PmpStatus::Unreachable { .. } => "unreachable",
            PmpStatus::IterationLimit => "iteration_limit",
        }
    }
}

/// The result of the shooting.
#[derive(Debug, Clone)]
pub struct PmpSolution {
    /// How it ended.
    pub status: PmpStatus,
    /// The equivalence factor at the start.
    pub s0: f64,
    /// The SoC co-state at the start [g per unit SoC] (≤ 0).
    pub lambda0: f64,
    /// Simulations run.
    pub iterations: usize,
    /// When `SoC_N(s0)` jumps over the target at `s0*` (tied candidates: a
    /// singular arc), the policy runs `s0*` (upper end) until this step and the
    /// lower end after it; both minimise the same Hamiltonian to 1e-6.
    pub switch_step: Option<usize>,
    /// `(s0, SoC_N)` of every simulation, in order.
    pub history: Vec<(f64, f64)>,
    /// The run at the returned `s0` (trajectory and metrics, strategy `pmp`).
    pub run: SimResult,
    /// Wall time of the shooting [s].
    pub solve_s: f64,
}

/// The Hamiltonian-minimising policy for a given `s0`.
#[derive(Debug, Clone)]
pub struct PmpPolicy {
    s0: f64,
    /// From step `k` on, use this `s0` instead (see [`shoot`]'s mixing).
    switch: Option<(usize, f64)>,
    dynamic: bool,
    /// Engine-state co-state `d_k`, k = 0..=N (empty: myopic start fuel).
    bias: Vec<f64>,
    lambda: f64,
    last: Option<(f64, f64)>,
}

impl PmpPolicy {
    /// Adds the engine-state co-state from the two-state backward recursion (see
    /// the module documentation).
    pub fn with_engine_state(mut self, table: &EngineStateTable) -> Self {
        let s_of = |k: usize| match self.switch {
            Some((ks, s_after)) if k >= ks => s_after,
            _ => self.s0,
        };
        self.bias = table.costate(s_of);
        self
    }

    /// The policy that switches to `s_after` at step `k`.
    pub fn with_switch(mut self, k: usize, s_after: f64) -> Self {
        self.switch = Some((k, s_after));
        self
    }

    /// The policy with initial equivalence factor `s0`.
    pub fn new(s0: f64, dynamic_costate: bool) -> Self {
        PmpPolicy {
            s0,
            switch: None,
            dynamic: dynamic_costate,
            bias: Vec::new(),
            lambda: f64::NAN,
            last: None,
        }
    }
}

/// `3600·Q·Voc(SoC) / Q_lhv`: converts `s` to `−λ` at `soc`.
fn lambda_per_s(model: &Model, soc: f64) -> f64 {
    let b = &model.vehicle.battery;
    3600.0 * b.capacity_ah * b.voc.eval(soc) / model.vehicle.engine.lhv_j_per_g
}

/// `∂SoC_{k+1}/∂SoC_k` of the battery step at `soc` with terminal power `p_w`.
fn soc_sensitivity(model: &Model, soc: f64, p_w: f64, dt_s: f64) -> f64 {
    const H: f64 = 1e-5;
    let b = &model.vehicle.battery;
    let i = |x: f64| {
        let (voc, r) = b.voc_r(x, p_w);
        current_a(voc, r, p_w)
    };
    match (i(soc + H), i(soc - H)) {
        (Some(hi), Some(lo)) => 1.0 - b.soc_per_amp(dt_s) * (hi - lo) / (2.0 * H),
        _ => 1.0,
    }
}

impl Strategy for PmpPolicy {
    fn name(&self) -> &str {
        "pmp"
    }

    fn reset(&mut self, _trip: &TripInfo) {
        self.lambda = f64::NAN;
        self.last = None;
    }

    fn decide(&mut self, ctx: &StepContext) -> Option<usize> {
        if let Some((k, s_after)) = self.switch {
            if ctx.k == k {
                // The co-state scales with s0; the switch is between two values
                // within 1e-6 of each other.
                self.lambda *= s_after / self.s0;
                self.s0 = s_after;
            }
        }
        let per_s = lambda_per_s(ctx.model, ctx.soc);
        if self.lambda.is_nan() {
            self.lambda = 0.0 - self.s0 * lambda_per_s(ctx.model, ctx.trip.soc_init);
        }
        let (s, lambda) = if self.dynamic {
            ((0.0 - self.lambda) / per_s, self.lambda)
        } else {
            (self.s0, 0.0 - self.s0 * per_s)
        };
        let restriction = Restriction {
            engine_on_bias_g: self.bias.get(ctx.k + 1).copied().unwrap_or(0.0),
            ..Restriction::default()
        };
        let (i, _) = min_equivalent_fuel(ctx, s, restriction)?;
        self.last = Some((s, lambda));
        if self.dynamic {
            let d = soc_sensitivity(ctx.model, ctx.soc, ctx.table.power_w[i], ctx.table.dt_s());
            self.lambda /= d;
        }
        Some(i)
    }

    fn equivalence_factor(&self) -> Option<f64> {
        self.last.map(|(s, _)| s)
    }

    fn costate(&self) -> Option<f64> {
        self.last.map(|(_, l)| l)
    }
}

/// A battery-feasible candidate at the SoC estimate: `(engine_on, fuel_g, chemical_w)`.
type Feasible = (bool, f64, f64);

/// The part of the engine-state recursion that does not depend on `s`: per step,
/// `(dt, [(engine_on, fuel_g, chemical_w)])` of the candidates that are
/// battery-feasible at the SoC estimate (the blended reference). Built once per
/// shooting, so the battery steps are not recomputed for every `s0` tried.
#[derive(Debug, Clone)]
pub struct EngineStateTable {
    steps: Vec<(f64, Vec<Feasible>)>,
    start_fuel_g: f64,
    lhv_j_per_g: f64,
}

impl EngineStateTable {
    /// The table of `tables` on `model`, SoC along the blended reference.
    pub fn new(model: &Model, cycle: &DriveCycle, tables: &[CandidateTable]) -> Self {
        let v = &model.vehicle;
        let (soc_init, soc_final) = (v.config.battery.soc_init, v.config.battery.soc_final);
        let total_m = cycle.distance_m().max(f64::MIN_POSITIVE);
        let mut d_m = 0.0;
        let steps = tables
            .iter()
            .map(|t| {
                let soc = soc_init + (d_m / total_m).min(1.0) * (soc_final - soc_init);
                d_m += t.step.demand.speed_mps * t.dt_s();
                let feasible = (0..t.len())
                    .filter_map(|i| {
                        let b = v.battery.step(soc, t.power_w[i], t.dt_s()).ok()?;
                        Some((t.engine_on[i], t.fuel_g[i], b.chemical_w))
                    })
                    .collect();
                (t.dt_s(), feasible)
            })
            .collect();
        EngineStateTable {
            steps,
            start_fuel_g: v.engine.start_fuel_g,
            lhv_j_per_g: v.engine.lhv_j_per_g,
        }
    }

    /// The engine-state co-state `d_k = V_k(on) − V_k(off)`, k = 0..=N, of the
    /// Hamiltonian costs with factor `s_of(k)`. Bounded in `[−m_start, 0]`, never
    /// NaN: a step where one engine state has no feasible candidate gives the other
    /// state's value.
    pub fn costate(&self, s_of: impl Fn(usize) -> f64) -> Vec<f64> {
        let start = self.start_fuel_g;
        let n = self.steps.len();
        let mut d = vec![0.0; n + 1];
        for k in (0..n).rev() {
            let (dt, candidates) = &self.steps[k];
            let per_joule = s_of(k) * dt / self.lhv_j_per_g;
            let (mut best_off, mut best_on) = (f64::INFINITY, f64::INFINITY);
            for &(on, fuel_g, chemical_w) in candidates {
                let h = fuel_g + per_joule * chemical_w;
                if on {
                    best_on = best_on.min(h);
                } else {
                    best_off = best_off.min(h);
                }
            }
            let next = d[k + 1];
            d[k] = match (best_off.is_finite(), best_on.is_finite()) {
                (true, true) => best_off.min(best_on + next) - best_off.min(best_on + start + next),
                (false, true) => -start,
                _ => 0.0,
            };
        }
        d
    }
}

/// Finds `s0` (and `λ0`) so that the Hamiltonian policy ends at the SoC target.
pub fn shoot(
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    settings: &PmpSettings,
    opts: &SimOptions,
) -> Result<PmpSolution, SimError> {
    let started = Instant::now();
    let target = model.vehicle.config.battery.soc_final;
    let mut history = Vec::new();
    let run_policy = |mut policy: PmpPolicy,
                      history: &mut Vec<(f64, f64)>|
     -> Result<(f64, SimResult), SimError> {
        let s0 = policy.s0;
        let r = simulate_tables(model, cycle, tables, &mut policy, opts, started)?;
        let soc_n = r.metrics.soc_final;
        history.push((s0, soc_n));
        Ok((soc_n - target, r))
    };
    let engine_table = settings
        .engine_costate
        .then(|| EngineStateTable::new(model, cycle, tables));
    let with_engine = |p: PmpPolicy| {
        if let Some(table) = &engine_table {
            p.with_engine_state(table)
        } else {
            p
        }
    };
    let policy = |s0: f64| with_engine(PmpPolicy::new(s0, settings.dynamic_costate));
    let run = |s0: f64, history: &mut Vec<(f64, f64)>| run_policy(policy(s0), history);
    let finish = |status, s0: f64, r: SimResult, history: Vec<(f64, f64)>| {
        let lambda0 = 0.0 - s0 * lambda_per_s(model, model.vehicle.config.battery.soc_init);
        PmpSolution {
            status,
            s0,
            lambda0,
            iterations: history.len(),
            switch_step: None,
            history,
            run: r,
            solve_s: started.elapsed().as_secs_f64(),
        }
    };

    let (f0, r0) = run(0.0, &mut history)?;
    if f0 >= 0.0 {
        return Ok(finish(PmpStatus::Inactive, 0.0, r0, history));
    }
    // Bracket: f(lo) < 0 ≤ f(hi).
    let (mut lo, mut f_lo) = (0.0, f0);
    let mut hi = 1.0;
    let (mut f_hi, mut r_hi) = run(hi, &mut history)?;
    while f_hi < 0.0 {
        if hi >= settings.s_max {
            let soc_final = r_hi.metrics.soc_final;
            return Ok(finish(
                PmpStatus::Unreachable { soc_final },
                hi,
                r_hi,
                history,
            ));
        }
        (lo, f_lo) = (hi, f_hi);
        hi = (2.0 * hi).min(settings.s_max);
        (f_hi, r_hi) = run(hi, &mut history)?;
    }
    // Illinois regula falsi on the bracket; `w_lo`, `w_hi` are the (halved) weights.
    let (mut w_lo, mut w_hi) = (f_lo, f_hi);
    let mut side = 0i8;
    let status = loop {
        if f_hi <= settings.soc_tolerance || hi - lo <= BRACKET_RTOL * hi {
            break PmpStatus::Optimal;
        }
        if history.len() >= settings.max_iterations {
            break PmpStatus::IterationLimit;
        }
        let mut c = (lo * w_hi - hi * w_lo) / (w_hi - w_lo);
        let width = hi - lo;
        if !(c > lo + 0.01 * width && c < hi - 0.01 * width) {
            c = 0.5 * (lo + hi);
        }
        let (fc, rc) = run(c, &mut history)?;
        if fc >= 0.0 {
            (hi, f_hi, w_hi, r_hi) = (c, fc, fc, rc);
            if side == 1 {
                w_lo *= 0.5;
            }
            side = 1;
        } else {
            (lo, w_lo) = (c, fc);
            if side == -1 {
                w_hi *= 0.5;
            }
            side = -1;
        }
    };
    if status != PmpStatus::Optimal || f_hi <= settings.soc_tolerance {
        return Ok(finish(status, hi, r_hi, history));
    }
    // The bracket has collapsed on a jump of SoC_N(s0): mix the two policies in
    // time. Switching from `hi` to `lo` at step k moves SoC_N from f(lo) (k = 0) to
    // f(hi) (k = N); bisect for the earliest switch that still meets the target.
    let (mut k_lo, mut k_hi) = (0usize, cycle.steps());
    let mut switched = None;
    while k_hi - k_lo > 1 && history.len() < settings.max_iterations {
        let k = k_lo + (k_hi - k_lo) / 2;
        let p = with_engine(PmpPolicy::new(hi, settings.dynamic_costate).with_switch(k, lo));
        let (fk, rk) = run_policy(p, &mut history)?;
        if fk >= 0.0 {
            k_hi = k;
            switched = Some(rk);
            if fk <= settings.soc_tolerance {
                break;
            }
        } else {
            k_lo = k;
        }
    }
    let (r, switch_step) = match switched {
        Some(r) => (r, Some(k_hi)),
        None => (r_hi, None),
    };
    let mut sol = finish(PmpStatus::Optimal, hi, r, history);
    sol.switch_step = switch_step;
    Ok(sol)
}
