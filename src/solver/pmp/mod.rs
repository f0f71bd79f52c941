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
//!
//! **The jump.** On many cycles `SoC_N(s0)` is a step function near the optimum:
//! at the critical `s0*` whole engine-on phases are indifferent (a phase's charge
//! pays exactly for its start), and on cycles of repeated identical segments many
//! phases switch at the same `s0*` (hwfet×4: `SoC_N` jumps from 0.184 to 0.211 within
//! 1e-6 of `s0`). No `s0`, and no switch of `s0` in time, resolves that: a phase once
//! started stays on under either end of the bracket. What the DP does at such a
//! point is choose per step, and so does the shooting: the paths of the two ends,
//! `lo` (below the target) and `hi` (at or above), both minimise the same
//! Hamiltonian to 1e-6, and the spliced path `hi` on steps `< K`, `lo` from `K` on,
//! moves `SoC_N` from `lo`'s to `hi`'s one step's charge at a time (a phase is cut
//! short at `K`). `K` is bisected for the first splice that meets the target, and the
//! one step where the two neighbouring splices differ takes the candidate of least
//! fuel that still meets it, so `SoC_N` lands within `soc_tolerance`. Where the two
//! ends tie in the Hamiltonian the splice costs at most one engine start against
//! its optimum; where the lower end rides a SoC limit they do not tie (its `SoC_N`
//! is held up by the state constraint) and the result says `state_constrained`.
//! A spliced step
//! whose candidate is not battery-feasible at the actual SoC falls back to the
//! Hamiltonian's own choice.
//!
//! **Status.** `optimal` only when `SoC_N` ends within `soc_tolerance` above the
//! target (or the constraint is inactive) and the path stays off the SoC window's
//! limits; a path that rides a limit is `state_constrained`, a run that ends
//! further above the target `target_missed` with the residual, one whose budget
//! ran out `iteration_limit`. A trial that runs out of battery at the lower limit
//! is the bracket's lower side. A `state_constrained` or `target_missed` result
//! goes on to the state-constrained shooting, a co-state per arc between the
//! contacts with the window (`arcs.rs`), which may end `optimal`.
//!
//! **Splice order.** The ends of a jump tie in the Hamiltonian; only the SoC
//! window tells apart the order of their phases. Where the upper end's phases
//! first leave the window's interior, the lower end's first are tried too
//! (`Splice::lo_first`), and the order that stays further inside is kept.

mod arcs;

use std::time::Instant;

pub use arcs::{Limit, PmpArc};

use crate::cycle::DriveCycle;
use crate::error::SimError;
use crate::model::{CandidateTable, Model};
use crate::sim::{Episode, SimOptions, SimResult, StepContext, Strategy, TripInfo};
use crate::strategy::{min_equivalent_fuel, Restriction};
use crate::vehicle::current_a;

/// The shooting stops refining `s0` when the bracket is this narrow (relative);
/// what remains of the jump in `SoC_N` is resolved by splicing the two ends' paths.
const BRACKET_RTOL: f64 = 1e-6;

/// Trims tried per round before the path is kept as it is.
const TRIM_TRIES: usize = 4;

/// Rounds of trimming, each on the last one's result.
const TRIM_ROUNDS: usize = 6;

/// A trimmed path keeps its SoC this far above the lower limit.
const SOC_LIMIT_MARGIN: f64 = 1e-4;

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
    /// `SoC_N` may end this much above the target and still be `optimal` …
    pub soc_tolerance: f64,
    /// … or, where more, the SoC of this much battery energy \[J\]: a small
    /// hybrid battery's steps move SoC by more than 1e-4 each, and 1e-4 of
    /// 1.6 kWh is worth 0.04 g of fuel.
    pub energy_tolerance_j: f64,
    /// Largest `s0` tried when bracketing.
    pub s_max: f64,
    /// Simulations allowed in total.
    pub max_iterations: usize,
    /// Battery terms added to the Hamiltonian (zero: least fuel). The
    /// engine-state co-state's recursion stays the least-fuel one.
    pub battery: crate::vehicle::BatteryWeights,
}

impl PmpSettings {
    /// The SoC residual `optimal` allows on `battery`: `soc_tolerance`, or the
    /// SoC of `energy_tolerance_j` where that is more.
    pub fn tolerance(&self, battery: &crate::vehicle::Battery) -> f64 {
        let energy = battery.energy_between_j(0.0, 1.0);
        self.soc_tolerance.max(self.energy_tolerance_j / energy)
    }
}

impl Default for PmpSettings {
    fn default() -> Self {
        PmpSettings {
            dynamic_costate: false,
            engine_costate: true,
            soc_tolerance: 1e-4,
            energy_tolerance_j: 3600.0,
            s_max: 64.0,
            max_iterations: 120,
            battery: crate::vehicle::BatteryWeights::default(),
        }
    }
}

/// How the shooting ended.
#[derive(Debug, Clone, PartialEq)]
pub enum PmpStatus {
    /// `SoC_N` ends within `soc_tolerance` above the target.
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
    /// The path rides a SoC limit for `steps` steps: there the co-state of the
    /// state-constrained problem jumps, and no constant (or freely integrated)
    /// co-state is its optimum. The run is feasible but not a reference.
    StateConstrained {
        /// Steps (but the first and last) within `1e-4` of a window limit.
        steps: usize,
    },
    /// The shooting converged on `s0`, but neither `s0` nor a splice of the paths
    /// at its two ends lands within `soc_tolerance`: `SoC_N` ends `residual` above
    /// the target, and the surplus charge was bought with fuel.
    TargetMissed {
        /// `SoC_N − SoC_final` (> `soc_tolerance`).
        residual: f64,
    },
}

impl PmpStatus {
    /// Short name for JSON and reports.
    pub fn as_str(&self) -> &'static str {
        match self {
            PmpStatus::Optimal => "optimal",
            PmpStatus::Inactive => "inactive",
            PmpStatus::Unreachable { .. } => "unreachable",
            PmpStatus::IterationLimit => "iteration_limit",
            PmpStatus::TargetMissed { .. } => "target_missed",
            PmpStatus::StateConstrained { .. } => "state_constrained",
        }
    }

    /// Whether the solution is a valid reference: the target met within the
    /// tolerance, or the constraint inactive.
    pub fn is_optimal(&self) -> bool {
        matches!(self, PmpStatus::Optimal | PmpStatus::Inactive)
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
    /// When `SoC_N(s0)` jumps over the target at `s0*`, the run follows the upper
    /// end's path before this step and the lower end's from it on (or, where the
    /// upper end's phases first leave the SoC window, the other way round: see
    /// the module documentation); both minimise the same Hamiltonian to 1e-6.
    pub switch_step: Option<usize>,
    /// `SoC_N − SoC_final` of the returned run.
    pub soc_residual: f64,
    /// The residual `optimal` allows on this vehicle ([`PmpSettings::tolerance`]).
    pub soc_tolerance: f64,
    /// `(s0, SoC_N)` of every simulation, in order.
    pub history: Vec<(f64, f64)>,
    /// The run at the returned `s0` (trajectory and metrics, strategy `pmp`).
    pub run: SimResult,
    /// Wall time of the shooting \[s\].
    pub solve_s: f64,
    /// The arcs of the state-constrained shooting, in order (empty where the
    /// path stays off the SoC window's limits and one co-state holds).
    pub arcs: Vec<PmpArc>,
}

/// The Hamiltonian-minimising policy for a given `s0`.
#[derive(Debug, Clone)]
pub struct PmpPolicy {
    s0: f64,
    /// A path to follow instead of the Hamiltonian's choice (see [`shoot`]).
    follow: Option<Splice>,
    dynamic: bool,
    /// Engine-state co-state `d_k`, k = 0..=N (empty: myopic start fuel).
    bias: Vec<f64>,
    /// The SoC co-state of the dynamic variant; `None` before the first step.
    lambda: Option<f64>,
    last: Option<(f64, f64)>,
    /// Battery terms of the Hamiltonian.
    battery: crate::vehicle::BatteryWeights,
}

/// The splice of two paths at the critical `s0`: `hi[k]` for `k < at`, `lo[k]`
/// from `at` on (`lo_first`: the other way round), and at step `edit.0`
/// candidate `edit.1` when set.
#[derive(Debug, Clone)]
struct Splice {
    hi: Vec<usize>,
    lo: Vec<usize>,
    at: usize,
    edit: Option<(usize, usize)>,
    lo_first: bool,
}

impl Splice {
    fn index(&self, k: usize) -> Option<usize> {
        match self.edit {
            Some((step, i)) if step == k => Some(i),
            _ if (k < self.at) != self.lo_first => self.hi.get(k).copied(),
            _ => self.lo.get(k).copied(),
        }
    }
}

impl PmpPolicy {
    /// Adds the engine-state co-state from the two-state backward recursion (see
    /// the module documentation).
    pub fn with_engine_state(mut self, table: &EngineStateTable) -> Self {
        self.bias = table.costate(self.s0);
        self
    }

    fn with_splice(mut self, splice: Splice) -> Self {
        self.follow = Some(splice);
        self
    }

    /// The policy with initial equivalence factor `s0`.
    pub fn new(s0: f64, dynamic_costate: bool) -> Self {
        PmpPolicy {
            s0,
            follow: None,
            dynamic: dynamic_costate,
            bias: Vec::new(),
            lambda: None,
            last: None,
            battery: crate::vehicle::BatteryWeights::default(),
        }
    }

    /// The policy with battery weights in its Hamiltonian.
    pub fn with_battery(mut self, weights: crate::vehicle::BatteryWeights) -> Self {
        self.battery = weights;
        self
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
        self.lambda = None;
        self.last = None;
    }

    fn decide(&mut self, ctx: &StepContext) -> Option<usize> {
        let per_s = lambda_per_s(ctx.model, ctx.soc);
        let s0 = self.s0;
        let lambda_dyn = *self
            .lambda
            .get_or_insert_with(|| 0.0 - s0 * lambda_per_s(ctx.model, ctx.soc));
        let (s, lambda) = if self.dynamic {
            ((0.0 - lambda_dyn) / per_s, lambda_dyn)
        } else {
            (self.s0, 0.0 - self.s0 * per_s)
        };
        let restriction = Restriction {
            engine_on_bias_g: self.bias.get(ctx.k + 1).copied().unwrap_or(0.0),
            battery: self.battery,
            ..Restriction::default()
        };
        // A followed candidate the battery takes is applied as it is; the
        // Hamiltonian is minimised only where there is none.
        let followed = self
            .follow
            .as_ref()
            .and_then(|sp| sp.index(ctx.k))
            .filter(|&i| i < ctx.table.len() && ctx.battery(i).is_ok());
        let i = match followed {
            Some(i) => i,
            None => min_equivalent_fuel(ctx, s, restriction)?.0,
        };
        self.last = Some((s, lambda));
        if self.dynamic {
            let d = soc_sensitivity(ctx.model, ctx.soc, ctx.table.power_w[i], ctx.table.dt_s());
            self.lambda = Some(lambda_dyn / d);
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
                d_m += t.demand.speed_mps * t.dt_s();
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
    /// Hamiltonian costs with factor `s`. Bounded in `[−m_start, 0]`, never
    /// NaN: a step where one engine state has no feasible candidate gives the other
    /// state's value.
    pub fn costate(&self, s: f64) -> Vec<f64> {
        let start = self.start_fuel_g;
        let n = self.steps.len();
        let mut d = vec![0.0; n + 1];
        for k in (0..n).rev() {
            let (dt, candidates) = &self.steps[k];
            let per_joule = s * dt / self.lhv_j_per_g;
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

/// Finds `s0` (and `λ0`) so that the Hamiltonian policy ends at the SoC target;
/// where that path rides a SoC limit, the state-constrained shooting (`arcs.rs`):
/// a co-state per arc between the contacts.
pub fn shoot(
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    settings: &PmpSettings,
    opts: &SimOptions,
) -> Result<PmpSolution, SimError> {
    let started = Instant::now();
    let shooter = Shooter::new(model, cycle, tables, settings, started);
    let start = Episode::new(model, cycle, opts)?;
    let target = model.vehicle.config.battery.soc_final;
    let first = shooter.segment(&start, cycle.steps(), target, Vec::new())?;
    // A path that rides a limit, or a jump of `SoC_N(s0)` no splice resolves
    // (its lower end ran out of battery): the state-constrained shooting.
    if !matches!(
        first.status,
        PmpStatus::StateConstrained { .. } | PmpStatus::TargetMissed { .. }
    ) {
        return Ok(first);
    }
    let relaxed_model = arcs::relaxed(model);
    let relaxed = Shooter::new(&relaxed_model, cycle, tables, settings, started);
    arcs::shoot_arcs(
        &shooter,
        &relaxed,
        start.rebind(&relaxed_model),
        target,
        first,
    )
}

/// What every shooting of one problem shares: the model, its tables, the
/// settings and the engine-state table.
pub(crate) struct Shooter<'a> {
    model: &'a Model,
    tables: &'a [CandidateTable],
    settings: &'a PmpSettings,
    engine_table: Option<EngineStateTable>,
    tol: f64,
    started: Instant,
}

/// A simulation in progress of the shooting's problem.
pub(crate) type State<'a> = Episode<&'a Model, &'a DriveCycle>;

impl<'a> Shooter<'a> {
    fn new(
        model: &'a Model,
        cycle: &'a DriveCycle,
        tables: &'a [CandidateTable],
        settings: &'a PmpSettings,
        started: Instant,
    ) -> Self {
        Shooter {
            model,
            tables,
            settings,
            engine_table: settings
                .engine_costate
                .then(|| EngineStateTable::new(model, cycle, tables)),
            tol: settings.tolerance(&model.vehicle.battery),
            started,
        }
    }

    /// The policy of factor `s0`.
    fn policy(&self, s0: f64) -> PmpPolicy {
        let p =
            PmpPolicy::new(s0, self.settings.dynamic_costate).with_battery(self.settings.battery);
        match &self.engine_table {
            Some(table) => p.with_engine_state(table),
            None => p,
        }
    }

    /// `policy` driven from `start` to step `to`, finished: the run's last
    /// sample is the state at `to`.
    fn simulate(
        &self,
        start: &State<'a>,
        to: usize,
        policy: &mut PmpPolicy,
    ) -> Result<SimResult, SimError> {
        Ok(self.advance(start, to, policy)?.finish("pmp", self.started))
    }

    /// `policy` driven from `start` to step `to`, not finished (the start of
    /// the next arc).
    fn advance(
        &self,
        start: &State<'a>,
        to: usize,
        policy: &mut PmpPolicy,
    ) -> Result<State<'a>, SimError> {
        let mut e = start.clone();
        policy.reset(e.trip());
        crate::sim::drive_tables(&mut e, self.tables, policy, to)?;
        Ok(e)
    }

    /// The shooting from the state `start` (the problem's start, or an arc's)
    /// to step `to` with SoC target `target` there: `s0` so that the
    /// Hamiltonian policy ends within the tolerance above the target (see the
    /// module documentation); `history` continues the caller's.
    fn segment(
        &self,
        start: &State<'a>,
        to: usize,
        target: f64,
        mut history: Vec<(f64, f64)>,
    ) -> Result<PmpSolution, SimError> {
        let (model, tables, settings, tol) = (self.model, self.tables, self.settings, self.tol);
        let from = start.step();
        let soc_start = start.soc();
        let run_policy = |mut policy: PmpPolicy,
                          history: &mut Vec<(f64, f64)>|
         -> Result<(f64, SimResult), SimError> {
            let s0 = policy.s0;
            let r = self.simulate(start, to, &mut policy)?;
            let soc_n = r.metrics.soc_final;
            history.push((s0, soc_n));
            Ok((soc_n - target, r))
        };
        let policy = |s0: f64| self.policy(s0);
        let soc_min = model.vehicle.config.battery.soc_min;
        // Whether even the least-discharging control of `step` takes SoC below the
        // window from `soc`: the path ran out of battery (where a step must
        // discharge, that happens above the limit by its own SoC change).
        let at_floor = |step: usize, soc: f64| {
            let t = &tables[step];
            (0..t.len())
                .min_by(|&a, &b| t.power_w[a].total_cmp(&t.power_w[b]))
                .is_some_and(|i| {
                    matches!(
                        model.vehicle.battery.step(soc, t.power_w[i], t.dt_s()),
                        Err(crate::vehicle::BatteryLimit::BelowSocMin(_))
                    )
                })
        };
        // A trial whose path runs out of battery at the lower limit (no control is
        // feasible there) ends below the target: it is the lower side of the
        // bracket, without a run to splice.
        let run = |s0: f64, history: &mut Vec<(f64, f64)>| -> Result<Trial, SimError> {
            match run_policy(policy(s0), history) {
                Ok((f, r)) => Ok((f, Some(r))),
                Err(SimError::BatteryInfeasible { soc, step, .. })
                    if soc <= soc_min + SOC_LIMIT_MARGIN || at_floor(step, soc) =>
                {
                    history.push((s0, soc));
                    Ok((soc - target, None))
                }
                Err(e) => Err(e),
            }
        };
        let finish = |status, s0: f64, r: SimResult, history: Vec<(f64, f64)>, switch_step| {
            let lambda0 = 0.0 - s0 * lambda_per_s(model, soc_start);
            // Riding a SoC limit, the co-state of the state-constrained problem
            // jumps: a constant (or freely integrated) one is not its optimum.
            let at_limit = steps_at_limit(model, &r, from);
            let status = match status {
                PmpStatus::Optimal | PmpStatus::Inactive if at_limit > 0 => {
                    PmpStatus::StateConstrained { steps: at_limit }
                }
                other => other,
            };
            PmpSolution {
                status,
                s0,
                lambda0,
                iterations: history.len(),
                switch_step,
                soc_residual: r.metrics.soc_final - target,
                soc_tolerance: tol,
                history,
                run: r,
                solve_s: self.started.elapsed().as_secs_f64(),
                arcs: Vec::new(),
            }
        };

        let (f0, r0) = run(0.0, &mut history)?;
        let r0 = match r0 {
            Some(r) if f0 >= 0.0 => return Ok(finish(PmpStatus::Inactive, 0.0, r, history, None)),
            other => other,
        };
        // Bracket: f(lo) < 0 ≤ f(hi).
        let (mut lo, mut f_lo, mut r_lo) = (0.0, f0, r0);
        let mut hi = 1.0;
        let (mut f_hi, mut r_hi) = run(hi, &mut history)?;
        let mut r_hi = loop {
            match r_hi {
                Some(r) if f_hi >= 0.0 => break r,
                _ => {}
            }
            if hi >= settings.s_max {
                return match r_hi {
                    Some(r) => {
                        let soc_final = r.metrics.soc_final;
                        Ok(finish(
                            PmpStatus::Unreachable { soc_final },
                            hi,
                            r,
                            history,
                            None,
                        ))
                    }
                    // Every trial ran out of battery: the car cannot follow the cycle
                    // at any equivalence factor; the last trial says where.
                    None => run_policy(policy(hi), &mut history).map(|(_, r)| {
                        let soc_final = r.metrics.soc_final;
                        finish(PmpStatus::Unreachable { soc_final }, hi, r, history, None)
                    }),
                };
            }
            (lo, f_lo, r_lo) = (hi, f_hi, r_hi);
            hi = (2.0 * hi).min(settings.s_max);
            (f_hi, r_hi) = run(hi, &mut history)?;
        };
        // Illinois regula falsi on the bracket; `w_lo`, `w_hi` are the (halved) weights.
        let (mut w_lo, mut w_hi) = (f_lo, f_hi);
        let mut side = 0i8;
        loop {
            if f_hi <= tol {
                return Ok(finish(PmpStatus::Optimal, hi, r_hi, history, None));
            }
            if hi - lo <= BRACKET_RTOL * hi {
                break;
            }
            if history.len() >= settings.max_iterations {
                return Ok(finish(PmpStatus::IterationLimit, hi, r_hi, history, None));
            }
            let mut c = (lo * w_hi - hi * w_lo) / (w_hi - w_lo);
            let width = hi - lo;
            if !(c > lo + 0.01 * width && c < hi - 0.01 * width) {
                c = 0.5 * (lo + hi);
            }
            match run(c, &mut history)? {
                (fc, Some(rc)) if fc >= 0.0 => {
                    (hi, f_hi, w_hi, r_hi) = (c, fc, fc, rc);
                    if side == 1 {
                        w_lo *= 0.5;
                    }
                    side = 1;
                }
                (fc, rc) => {
                    (lo, w_lo, r_lo) = (c, fc, rc);
                    if side == -1 {
                        w_hi *= 0.5;
                    }
                    side = -1;
                }
            }
        }
        let (residual, r, at) = match &r_lo {
            Some(r_lo) => splice(model, tables, tol, from, r_lo, (f_hi, r_hi), |p| {
                run_policy(policy(hi).with_splice(p), &mut history)
            })?,
            // The lower end ran out of battery: no path to splice; trim the upper
            // end's surplus alone.
            None => {
                let (f, r) = trim(model, tables, tol, from, f_hi, r_hi, &mut |p| {
                    run_policy(policy(hi).with_splice(p), &mut history)
                })?;
                (f, r, None)
            }
        };
        // The splice stands on two paths that tie in the Hamiltonian; a lower end
        // that rides the SoC limit (or runs out of battery there) does not tie, its
        // SoC_N is held up by the state constraint, and the splice proves nothing.
        let lo_at_limit = r_lo.as_ref().map_or(1, |r| steps_at_limit(model, r, from));
        let status = if residual > tol {
            PmpStatus::TargetMissed { residual }
        } else if at.is_some() && lo_at_limit > 0 {
            PmpStatus::StateConstrained { steps: lo_at_limit }
        } else {
            PmpStatus::Optimal
        };
        Ok(finish(status, hi, r, history, at))
    }
}

/// A trial of the shooting: `SoC_N − target` and the run, `None` when the path
/// ran out of battery at the lower limit.
type Trial = (f64, Option<SimResult>);

/// Steps of the run from step `from` on, but its first and last sample, whose
/// SoC lies within [`SOC_LIMIT_MARGIN`] of the battery's window limits.
fn steps_at_limit(model: &Model, r: &SimResult, from: usize) -> usize {
    let b = &model.vehicle.config.battery;
    let samples = &r.trajectory.samples;
    let inner = samples
        .get(from + 1..samples.len().saturating_sub(1))
        .unwrap_or(&[]);
    inner
        .iter()
        .filter(|s| s.soc <= b.soc_min + SOC_LIMIT_MARGIN || s.soc >= b.soc_max - SOC_LIMIT_MARGIN)
        .count()
}

/// How far the run's SoC from step `from` on goes into the margins of the
/// window or beyond it (summed over samples, in SoC): 0 for a path inside.
fn excursion(model: &Model, r: &SimResult, from: usize) -> f64 {
    let b = &model.vehicle.config.battery;
    let (lo, hi) = (b.soc_min + SOC_LIMIT_MARGIN, b.soc_max - SOC_LIMIT_MARGIN);
    r.trajectory
        .samples
        .iter()
        .skip(from + 1)
        .map(|s| (lo - s.soc).max(0.0) + (s.soc - hi).max(0.0))
        .sum()
}

/// Resolves a jump of `SoC_N(s0)` by splicing the paths of the bracket's ends
/// (see the module documentation): `run_lo` ends below the target, `hi` =
/// `(SoC_N − target, run)` at or above it. `run` simulates a spliced policy and
/// returns its `SoC_N − target`. Returns the residual, the run and the splice step
/// of the best run that meets the target (`hi`'s own, step `None`, when no splice
/// does better).
fn splice(
    model: &Model,
    tables: &[CandidateTable],
    tol: f64,
    from: usize,
    run_lo: &SimResult,
    hi: (f64, SimResult),
    mut run: impl FnMut(Splice) -> Result<(f64, SimResult), SimError>,
) -> Result<(f64, SimResult, Option<usize>), SimError> {
    let (p_hi, p_lo) = (hi.1.trajectory.path(), run_lo.trajectory.path());
    let differs = |(a, b): (&usize, &usize)| a != b;
    let (Some(first), Some(last)) = (
        p_hi.iter().zip(&p_lo).position(differs),
        p_hi.iter().zip(&p_lo).rposition(differs),
    ) else {
        return Ok((hi.0, hi.1, None));
    };
    // Splicing at `first` is `lo`'s path (below the target), at `last + 1`
    // `hi`'s (`lo_first`: the other way round): bisect for adjacent splices on
    // either side of the target. `SoC_N` need not be monotone in the splice
    // step (the two paths may differ in both directions), so the bisection
    // keeps the best run that meets the target apart from the bracket's upper
    // end.
    let mut search = |lo_first: bool| -> Result<(f64, Option<SimResult>, Option<usize>), SimError> {
        let (mut k_below, mut k_above) = if lo_first {
            (last + 1, first)
        } else {
            (first, last + 1)
        };
        let (mut f_best, mut r_best, mut at_best) = (f64::INFINITY, None, None);
        while k_below.abs_diff(k_above) > 1 {
            let k = k_below.min(k_above) + k_below.abs_diff(k_above) / 2;
            let (fk, rk) = run(Splice {
                hi: p_hi.clone(),
                lo: p_lo.clone(),
                at: k,
                edit: None,
                lo_first,
            })?;
            if fk >= 0.0 {
                if fk < f_best {
                    (f_best, r_best, at_best) = (fk, Some(rk), Some(k));
                }
                k_above = k;
            } else {
                k_below = k;
            }
        }
        Ok((f_best, r_best, at_best))
    };
    let (mut f_best, mut r_best, mut at_best) = (hi.0, hi.1, None);
    let (f, r, at) = search(false)?;
    if let Some(r) = r.filter(|_| f < f_best) {
        (f_best, r_best, at_best) = (f, r, at);
    }
    // Where the spliced path leaves the SoC window's interior, the other
    // order (the lower end's phases first) may stay inside: the ends tie in
    // the Hamiltonian, only the window tells the orders apart.
    if excursion(model, &r_best, from) > 0.0 {
        let (f, r, at) = search(true)?;
        if let Some(r) =
            r.filter(|r| (excursion(model, r, from), f) < (excursion(model, &r_best, from), f_best))
        {
            (f_best, r_best, at_best) = (f, r, at);
        }
    }
    if f_best <= tol {
        return Ok((f_best, r_best, at_best));
    }
    let base_at = at_best.unwrap_or(last + 1);
    let (f_trim, r_trim) = trim(model, tables, tol, from, f_best, r_best, &mut run)?;
    let at = if f_trim < f_best {
        Some(base_at)
    } else {
        at_best
    };
    Ok((f_trim, r_trim, at))
}

/// Trims what is left above the target (`f`, with run `r`) at one step at a time:
/// of every step's candidates, the one that saves the most fuel (start fuel of
/// this step and the next included) while the charge it gives up, predicted from
/// this step's SoC change, leaves `SoC_N` at or above the target. Between two
/// neighbouring splices this is the choice at the one step where they differ;
/// elsewhere a smaller torque split in an engine-on phase. Each trim replays the
/// run's own path (where a spliced candidate was not feasible, the Hamiltonian
/// chose) changed at the one step; up to [`TRIM_ROUNDS`] trims build on each other.
/// Steps before `from` (an earlier arc's) stay as they are.
fn trim(
    model: &Model,
    tables: &[CandidateTable],
    tol: f64,
    from: usize,
    mut f: f64,
    mut r: SimResult,
    run: &mut impl FnMut(Splice) -> Result<(f64, SimResult), SimError>,
) -> Result<(f64, SimResult), SimError> {
    let start_g = model.vehicle.engine.start_fuel_g;
    let soc_min = model.vehicle.config.battery.soc_min;
    for _ in 0..TRIM_ROUNDS {
        if f <= tol {
            break;
        }
        let (samples, battery) = (&r.trajectory.samples, &r.trajectory.battery);
        let n = battery.len();
        // A trim lowers the SoC of every later step by up to `f`: only after the
        // path's last approach to the lower SoC limit, where no later step can
        // then cross it.
        let first_free = (0..n)
            .rev()
            .find(|&k| samples[k + 1].soc - f <= soc_min + SOC_LIMIT_MARGIN)
            .map_or(0, |k| k + 1)
            .max(from);
        // (fuel change, predicted SoC_N − target, step, candidate)
        let mut options: Vec<(f64, f64, usize, usize)> = Vec::new();
        for (k, t) in tables.iter().enumerate().take(n).skip(first_free) {
            let on_before = k > 0 && samples[k - 1].engine_on;
            let on_after = k + 1 < n && samples[k + 1].engine_on;
            let fuel = |i: usize| {
                let on = t.engine_on[i];
                t.fuel_g[i]
                    + if on && !on_before { start_g } else { 0.0 }
                    + if !on && on_after { start_g } else { 0.0 }
            };
            let (fuel_applied, next) = (fuel(samples[k].candidate), battery[k].soc_next);
            for i in 0..t.len() {
                let Ok(b) = model
                    .vehicle
                    .battery
                    .step(samples[k].soc, t.power_w[i], t.dt_s())
                else {
                    continue;
                };
                let predicted = f + (b.soc_next - next);
                if predicted < f {
                    options.push((fuel(i) - fuel_applied, predicted, k, i));
                }
            }
        }
        let path = r.trajectory.path();
        // The prediction ignores how the later steps' currents shift with the
        // SoC (up to 1e-4): aim a quarter of the tolerance above the target, and
        // above it by the error seen when a try falls short.
        let mut aim = tol / 4.0;
        let mut improved = None;
        for _ in 0..TRIM_TRIES {
            let Some(&(_, predicted, k, i)) = options
                .iter()
                .filter(|o| o.1 >= aim)
                .min_by(|a, b| a.0.total_cmp(&b.0).then((a.2, a.3).cmp(&(b.2, b.3))))
            else {
                break;
            };
            let (fe, re) = run(Splice {
                hi: Vec::new(),
                lo: path.clone(),
                at: 0,
                edit: Some((k, i)),
                lo_first: false,
            })?;
            if (0.0..f).contains(&fe) {
                improved = Some((fe, re));
                break;
            }
            aim = predicted + (predicted - fe).max(0.0) + tol / 4.0;
        }
        match improved {
            Some((fe, re)) => (f, r) = (fe, re),
            None => break,
        }
    }
    Ok((f, r))
}
