//! The forward simulator: a causal [`Strategy`] picks one candidate per step, the
//! battery step advances the SoC, and the trajectory and metrics are recorded.

use std::ops::Deref;
use std::time::Instant;

use serde::Serialize;

use crate::cycle::DriveCycle;
use crate::error::SimError;
use crate::model::{CandidateTable, Model, OperatingPoint};
pub use crate::powertrain::Labels;
use crate::vehicle::{BatteryLimit, BatteryStep, Factors};

/// What a strategy knows about the trip before it starts (nothing of the future
/// speed profile).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TripInfo {
    /// Estimated trip distance \[m\] (the thesis's `D_tot`).
    pub estimated_distance_m: f64,
    /// SoC at the start.
    pub soc_init: f64,
    /// SoC the trip must end at or above.
    pub soc_final: f64,
    /// The vehicle's equivalence factors (for strategies that take their `s`
    /// from the vehicle).
    pub factors: Factors,
}

/// What a strategy sees at step k: the present only.
#[derive(Debug, Clone, Copy)]
pub struct StepContext<'a> {
    /// Step index.
    pub k: usize,
    /// Time at the step's start \[s\].
    pub time_s: f64,
    /// Distance driven so far \[m\].
    pub distance_m: f64,
    /// SoC at the step's start.
    pub soc: f64,
    /// Whether the engine ran in the previous step.
    pub engine_on: bool,
    /// How long the engine has been running without a stop \[s\] (0 when off).
    pub engine_on_for_s: f64,
    /// The step's candidates (demand, gear and controls inside).
    pub table: &'a CandidateTable,
    /// The engine's temperature at the step's start \[K\] (`None`: the vehicle
    /// has no thermal model, the engine is warm throughout).
    pub engine_temp_k: Option<f64>,
    /// The thermal efficiency coefficient of this step: every candidate's fuel
    /// is its table fuel over it (1 without a thermal model).
    pub thermal_coefficient: f64,
    /// The model, for its battery and vehicle parameters.
    pub model: &'a Model,
    /// Trip information.
    pub trip: &'a TripInfo,
}

impl StepContext<'_> {
    /// Battery step of candidate `i` from the current SoC.
    pub fn battery(&self, i: usize) -> Result<BatteryStep, BatteryLimit> {
        self.model
            .vehicle
            .battery
            .step(self.soc, self.table.power_w[i], self.table.dt_s())
    }

    /// Fuel of candidate `i` over the step including the start fuel it would cost
    /// from the current engine state \[g\].
    pub fn fuel_with_start_g(&self, i: usize) -> f64 {
        let start = self.table.engine_on[i] && !self.engine_on;
        self.table.fuel_g[i] / self.thermal_coefficient
            + if start {
                self.model.vehicle.engine.start_fuel_g
            } else {
                0.0
            }
    }

    /// Mean speed of the step [m/s].
    pub fn speed_mps(&self) -> f64 {
        self.table.demand.speed_mps
    }
}

/// A causal energy-management strategy.
pub trait Strategy: Send {
    /// Name used in reports and on the command line.
    fn name(&self) -> &str;
    /// Called once before the first step.
    fn reset(&mut self, trip: &TripInfo);
    /// The candidate to apply at this step, or `None` when no candidate keeps the
    /// battery within its limits (or the strategy failed: [`Strategy::failure`]).
    fn decide(&mut self, ctx: &StepContext) -> Option<usize>;
    /// Why the last `decide` returned `None` when it was not the battery: a
    /// controller in another process that crashed, hung or answered garbage.
    /// The simulation then stops with [`SimError::StrategyFailed`].
    fn failure(&self) -> Option<String> {
        None
    }
    /// The equivalence factor `s` the strategy used at its last decision, if it
    /// has one (ECMS); recorded in the trajectory.
    fn equivalence_factor(&self) -> Option<f64> {
        None
    }
    /// Why the strategy cannot run on `model`'s vehicle, if it cannot (a
    /// controller of one layout): the simulation is refused with it.
    fn refuses(&self, _model: &Model) -> Option<String> {
        None
    }
    /// The co-state `∂J/∂SoC` [g per unit SoC] behind the last decision, if the
    /// strategy has one (the DP's optimal path); recorded in the trajectory.
    fn costate(&self) -> Option<f64> {
        None
    }
}

/// Replays a fixed sequence of candidate indices (for example the DP's optimal
/// path) with their co-state and equivalence factor, so that it yields a
/// trajectory and metrics like any strategy.
#[derive(Debug, Clone)]
pub struct Replay {
    name: String,
    path: Vec<usize>,
    lambda: Vec<Option<f64>>,
    s: Vec<Option<f64>>,
    k: usize,
}

impl Replay {
    /// A replay of `path`; `lambda` and `s` per step may be empty.
    pub fn new(
        name: impl Into<String>,
        path: Vec<usize>,
        lambda: Vec<Option<f64>>,
        s: Vec<Option<f64>>,
    ) -> Self {
        Replay {
            name: name.into(),
            path,
            lambda,
            s,
            k: 0,
        }
    }
}

impl Strategy for Replay {
    fn name(&self) -> &str {
        &self.name
    }
    fn reset(&mut self, _trip: &TripInfo) {
        self.k = 0;
    }
    fn decide(&mut self, ctx: &StepContext) -> Option<usize> {
        self.k = ctx.k;
        self.path.get(ctx.k).copied()
    }
    fn equivalence_factor(&self) -> Option<f64> {
        self.s.get(self.k).copied().flatten()
    }
    fn costate(&self) -> Option<f64> {
        self.lambda.get(self.k).copied().flatten()
    }
}

/// The battery-feasible candidate with the least fuel (start fuel included);
/// ties broken by less battery power, then by index. A fallback for strategies
/// whose preferred candidate is not available.
pub fn least_fuel_feasible(ctx: &StepContext) -> Option<usize> {
    (0..ctx.table.len())
        .filter(|&i| ctx.battery(i).is_ok())
        .min_by(|&a, &b| {
            ctx.fuel_with_start_g(a)
                .total_cmp(&ctx.fuel_with_start_g(b))
                .then(ctx.table.power_w[a].total_cmp(&ctx.table.power_w[b]))
        })
}

/// Settings of a simulation.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SimOptions {
    /// Overrides the vehicle's equivalence factors (`s_dis` prices the
    /// final-SoC fuel correction, the same for every strategy: see
    /// [`corrected_fuel_g`]). Without either the run is refused.
    pub factors: Option<Factors>,
    /// Overrides the cycle's estimated distance \[m\].
    pub estimated_distance_m: Option<f64>,
    /// Overrides the vehicle's initial SoC (the sweep starts mid-window).
    pub soc_init: Option<f64>,
    /// Overrides the engine's start temperature \[K\] of a vehicle with an
    /// `[engine.thermal]` model (ignored without one).
    pub engine_temp_start_k: Option<f64>,
}

/// One sample of a trajectory: the state at `t_k` and what was applied over step
/// k (the last sample has no step: its step quantities are zero).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// Time \[s\].
    pub time_s: f64,
    /// Distance driven \[m\].
    pub distance_m: f64,
    /// Sample speed [m/s].
    pub speed_mps: f64,
    /// SoC at `t_k`.
    pub soc: f64,
    /// Battery current over the step \[A\].
    pub current_a: f64,
    /// Fuel rate over the step [g/s].
    pub fuel_gps: f64,
    /// Engine running over the step.
    pub engine_on: bool,
    /// Gear, 1-based.
    pub gear: usize,
    /// Battery terminal power \[W\].
    pub battery_w: f64,
    /// Battery internal loss \[W\].
    pub battery_loss_w: f64,
    /// The strategy's equivalence factor, if any.
    pub s: Option<f64>,
    /// The co-state `∂J/∂SoC` [g per unit SoC], if the strategy has one.
    pub lambda: Option<f64>,
    /// Index of the applied candidate.
    pub candidate: usize,
    /// Engine temperature at `t_k` \[K\] (a vehicle with a thermal model).
    pub engine_temp_k: Option<f64>,
    /// The thermal efficiency coefficient over the step (a vehicle with a
    /// thermal model): the step's fuel is the map's over it.
    pub thermal_coefficient: Option<f64>,
}

/// A recorded run.
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// Samples 0..=N.
    pub samples: Vec<Sample>,
    /// Operating point of each step 0..N.
    pub points: Vec<OperatingPoint>,
    /// Battery step of each step 0..N.
    pub battery: Vec<BatteryStep>,
    /// Whether the engine started at step k (start fuel charged).
    pub starts: Vec<bool>,
    /// The layout's names of the operating points' controls, machines and wheel
    /// paths (the CSV's columns).
    pub labels: Labels,
    /// The target trace's sample speeds [m/s] where the car fell behind it
    /// (the samples' `speed_mps` are the achieved ones); `None` on a cycle
    /// that was followed.
    pub target_speed_mps: Option<Vec<f64>>,
}

impl Trajectory {
    /// The candidate applied at each step 0..N: the path a [`Replay`] follows.
    pub fn path(&self) -> Vec<usize> {
        let steps = self.samples.len().saturating_sub(1);
        self.samples[..steps].iter().map(|s| s.candidate).collect()
    }
}

/// The metrics of SPEC §3.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Cycle name.
    pub cycle: String,
    /// Strategy name.
    pub strategy: String,
    /// Distance \[km\].
    pub distance_km: f64,
    /// Duration \[s\].
    pub duration_s: f64,
    /// Fuel including start fuel \[g\].
    pub fuel_g: f64,
    /// Fuel [L/100 km].
    pub fuel_l_per_100km: f64,
    /// Fuel corrected for ending below the SoC target \[g\] (see [`corrected_fuel_g`]).
    pub fuel_corrected_g: f64,
    /// Equivalence factor used for the correction.
    pub s_correction: f64,
    /// Mean of the strategy's own equivalence factor over the steps, if it has one.
    pub s_mean: Option<f64>,
    /// SoC at the end.
    pub soc_final: f64,
    /// The SoC target.
    pub soc_target: f64,
    /// `∫ R·i² dt` \[kJ\].
    pub battery_loss_kj: f64,
    /// `∫ |i| dt / 3600` \[Ah\].
    pub ah_throughput: f64,
    /// Engine starts.
    pub engine_starts: usize,
    /// Share of the distance driven with the engine off.
    pub ev_share: f64,
    /// Distance at which SoC first reached the target \[km\], if it did.
    pub charge_depleting_km: Option<f64>,
    /// Wall time of the simulation \[s\].
    pub runtime_s: f64,
    /// Where the car fell behind its cycle's trace: what it missed (absent
    /// from the JSON of a cycle that was followed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trace_miss: Option<TraceMissMetrics>,
}

/// What a car missed of its trace ([`crate::cycle::TraceMiss`]), for the
/// metrics: `distance_km` is the achieved distance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TraceMissMetrics {
    /// The target trace's distance \[km\].
    pub target_distance_km: f64,
    /// Target less achieved distance \[km\] (> 0).
    pub distance_deficit_km: f64,
    /// Steps whose target speed was not reached.
    pub steps_missed: usize,
    /// Start of the first step missed \[s\].
    pub first_missed_time_s: f64,
    /// Largest shortfall of the speed below the trace \[km/h\].
    pub max_speed_shortfall_kmh: f64,
}

impl TraceMissMetrics {
    /// The trace miss of an achieved cycle, `None` for a cycle followed.
    pub fn of(cycle: &DriveCycle) -> Option<Self> {
        cycle.trace_miss().map(|m| TraceMissMetrics {
            target_distance_km: m.target_distance_m / 1e3,
            distance_deficit_km: cycle.distance_deficit_m() / 1e3,
            steps_missed: m.steps_missed,
            first_missed_time_s: m.first_missed_time_s,
            max_speed_shortfall_kmh: m.max_speed_shortfall_mps * 3.6,
        })
    }
}

/// Fuel corrected for the final SoC (thesis eq. 6.6, one-sided, one price):
/// `m_corr = m − s · min(ΔSoC, 0) · 3600·Q·V_end / Q_lhv`, `ΔSoC = SoC_N − SoC_target`,
/// with `s` = the vehicle's `s_dis` for every strategy (below).
///
/// Ending below the target means battery energy was borrowed and must be paid back
/// in fuel at the equivalence factor. Ending above it earns no credit: in the
/// benchmark's problem (least fuel with `SoC_N ≥ SoC_final`) leftover charge has no
/// value, which is exactly what the DP minimises, so `DP ≤ strategy` stays a sound
/// invariant. (The thesis's symmetric form would credit a trip shorter than the
/// electric range with kilograms of fuel it never burnt.)
///
/// The equivalence factor of the final-SoC correction is the vehicle's `s_dis`
/// ([`crate::vehicle::FactorsConfig`]): a charge deficit at the end must be put
/// back, and `s_dis` is what charging costs in fuel per joule of chemical energy.
/// For the built-in car it is 3.137, from its sweep on NEDC (a test checks it).
///
/// The thesis used each strategy's mean `s̄` instead. That mean says nothing about
/// what missing charge is worth at the end: a CDCS controller's `s` is near 0 over
/// its depleting phase, so its `s̄` would bill a deficit at a fraction of its
/// cost, and a strategy could beat the DP optimum by ending low (measured: ecms-cdcs
/// 0.5 % below DP on trip2 with `s̄`). One price for all keeps the scoring fair
/// and `DP ≤ strategy` sound (the DP's own final `s` on the trips is 2.6–2.7).
pub fn corrected_fuel_g(
    fuel_g: f64,
    soc_end: f64,
    soc_target: f64,
    s: f64,
    capacity_ah: f64,
    v_end: f64,
    lhv_j_per_g: f64,
) -> f64 {
    let d_soc = (soc_end - soc_target).min(0.0);
    fuel_g - s * d_soc * 3600.0 * capacity_ah * v_end / lhv_j_per_g
}

/// A finished simulation.
#[derive(Debug, Clone)]
pub struct SimResult {
    /// Trajectory.
    pub trajectory: Trajectory,
    /// Metrics.
    pub metrics: Metrics,
}

/// Runs a strategy over a cycle on the model. Candidate tables are built step by
/// step into one reused buffer, as a causal controller would meet them.
pub fn simulate(
    model: &Model,
    cycle: &DriveCycle,
    strategy: &mut dyn Strategy,
    opts: &SimOptions,
) -> Result<SimResult, SimError> {
    run(
        model,
        cycle,
        Tables::Build(Box::default()),
        strategy,
        opts,
        Instant::now(),
    )
}

/// Runs a strategy on tables built beforehand (so several strategies can share
/// them); `started` is when the caller began, for the runtime.
pub fn simulate_tables(
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    strategy: &mut dyn Strategy,
    opts: &SimOptions,
    started: Instant,
) -> Result<SimResult, SimError> {
    run(
        model,
        cycle,
        Tables::Prebuilt(tables),
        strategy,
        opts,
        started,
    )
}

/// Where a run's candidate tables come from.
enum Tables<'a> {
    Prebuilt(&'a [CandidateTable]),
    Build(Box<CandidateTable>),
}

fn run(
    model: &Model,
    cycle: &DriveCycle,
    mut tables: Tables,
    strategy: &mut dyn Strategy,
    opts: &SimOptions,
    started: Instant,
) -> Result<SimResult, SimError> {
    if let Some(reason) = strategy.refuses(model) {
        return Err(SimError::Unsupported {
            strategy: strategy.name().to_string(),
            reason,
        });
    }
    let mut episode = Episode::new(model, cycle, opts)?;
    strategy.reset(episode.trip());
    drive(&mut episode, &mut tables, strategy, cycle.steps())?;
    Ok(episode.finish(strategy.name(), started))
}

/// Drives `episode` with `strategy` from its next step up to step `until`
/// (exclusive, at most the cycle's steps): the one step loop of every
/// simulation.
fn drive<M: Deref<Target = Model>, C: Deref<Target = DriveCycle>>(
    episode: &mut Episode<M, C>,
    tables: &mut Tables,
    strategy: &mut dyn Strategy,
    until: usize,
) -> Result<(), SimError> {
    let until = until.min(episode.cycle.steps());
    while episode.k < until {
        let k = episode.k;
        let table: &CandidateTable = match tables {
            Tables::Prebuilt(t) => &t[k],
            Tables::Build(buf) => {
                episode.model.fill_step_table(&episode.cycle, k, buf)?;
                buf
            }
        };
        let ctx = episode.context(table);
        let i = strategy
            .decide(&ctx)
            .ok_or_else(|| match strategy.failure() {
                Some(reason) => SimError::StrategyFailed {
                    step: k,
                    time_s: episode.cycle.time_s()[k],
                    strategy: strategy.name().to_string(),
                    reason,
                },
                None => episode.infeasible(&ctx),
            })?;
        let s = strategy.equivalence_factor();
        let lambda = strategy.costate();
        let soc = episode.soc();
        let time_s = episode.cycle.time_s()[k];
        episode
            .apply(table, i, s, lambda)
            .map_err(|limit| SimError::StrategyChoseInfeasible {
                step: k,
                time_s,
                strategy: strategy.name().to_string(),
                candidate: i,
                soc,
                reason: limit.to_string(),
            })?;
    }
    Ok(())
}

/// Continues `episode` with `strategy` on tables built beforehand, from its
/// next step up to step `until` (exclusive): a run resumed from a state (the
/// state-constrained PMP shoots each arc from the state its predecessor left).
/// The strategy is not reset.
pub fn drive_tables<M: Deref<Target = Model>, C: Deref<Target = DriveCycle>>(
    episode: &mut Episode<M, C>,
    tables: &[CandidateTable],
    strategy: &mut dyn Strategy,
    until: usize,
) -> Result<(), SimError> {
    if let Some(reason) = strategy.refuses(&episode.model) {
        return Err(SimError::Unsupported {
            strategy: strategy.name().to_string(),
            reason,
        });
    }
    drive(episode, &mut Tables::Prebuilt(tables), strategy, until)
}

/// A simulation in progress, one step at a time: the state a strategy's
/// decisions carry from step to step and the record of them. [`simulate`] drives
/// one with a [`Strategy`]; a controller outside Rust (the Python environment)
/// drives one itself, through the same battery step and operating points.
/// `M` and `C` hold the model and the cycle: references, or shared owners
/// (`Arc`) for an episode that outlives its caller's frame.
#[derive(Debug, Clone)]
pub struct Episode<M, C> {
    model: M,
    cycle: C,
    trip: TripInfo,
    k: usize,
    soc: f64,
    engine_on: bool,
    on_for_s: f64,
    distance_m: f64,
    s_sum: f64,
    s_count: usize,
    depleted_at: Option<f64>,
    samples: Vec<Sample>,
    points: Vec<OperatingPoint>,
    battery: Vec<BatteryStep>,
    starts: Vec<bool>,
    /// Engine temperature now \[K\] and the inputs of its next thermal step:
    /// the last step's fuel and shaft power \[W\] (FASTSim's order: the
    /// thermal model advances first in a step, on the last step's values).
    thermal: Option<ThermalState>,
}

/// The engine-temperature state an [`Episode`] carries.
#[derive(Debug, Clone, Copy)]
struct ThermalState {
    model: crate::vehicle::thermal::EngineThermal,
    temp_k: f64,
    fuel_w: f64,
    shaft_w: f64,
}

impl ThermalState {
    /// The temperature and coefficient of step `k` (speed `speed_mps` at its
    /// start, step length `dt_s`).
    fn advance(&self, speed_mps: f64, dt_s: f64) -> (f64, f64) {
        let s = self
            .model
            .step(self.temp_k, self.fuel_w, self.shaft_w, speed_mps, dt_s);
        (s.temp_k, s.coefficient)
    }
}

impl<M: Deref<Target = Model>, C: Deref<Target = DriveCycle>> Episode<M, C> {
    /// At step 0 of `cycle`, from the start SoC; the trip information from the
    /// vehicle and `opts` (refused without equivalence factors).
    pub fn new(model: M, cycle: C, opts: &SimOptions) -> Result<Self, SimError> {
        let v = &model.vehicle;
        let trip = TripInfo {
            estimated_distance_m: opts
                .estimated_distance_m
                .unwrap_or(cycle.estimated_distance_m()),
            soc_init: opts.soc_init.unwrap_or(v.config.battery.soc_init),
            soc_final: v.config.battery.soc_final,
            factors: opts
                .factors
                .or(v.factors)
                .ok_or_else(|| SimError::NoFactors {
                    vehicle: v.config.name.clone(),
                })?,
        };
        let n = cycle.steps();
        let thermal = v.engine.thermal.map(|model| ThermalState {
            model,
            temp_k: opts.engine_temp_start_k.unwrap_or(model.temp_start_k),
            fuel_w: 0.0,
            shaft_w: 0.0,
        });
        Ok(Episode {
            model,
            cycle,
            trip,
            k: 0,
            soc: trip.soc_init,
            engine_on: false,
            on_for_s: 0.0,
            distance_m: 0.0,
            s_sum: 0.0,
            s_count: 0,
            depleted_at: None,
            samples: Vec::with_capacity(n + 1),
            points: Vec::with_capacity(n),
            battery: Vec::with_capacity(n),
            starts: Vec::with_capacity(n),
            thermal,
        })
    }

    /// The same state on another model (of the same vehicle: the
    /// state-constrained PMP drives one with the SoC window relaxed).
    pub fn rebind<M2: Deref<Target = Model>>(self, model: M2) -> Episode<M2, C> {
        Episode {
            model,
            cycle: self.cycle,
            trip: self.trip,
            k: self.k,
            soc: self.soc,
            engine_on: self.engine_on,
            on_for_s: self.on_for_s,
            distance_m: self.distance_m,
            s_sum: self.s_sum,
            s_count: self.s_count,
            depleted_at: self.depleted_at,
            samples: self.samples,
            points: self.points,
            battery: self.battery,
            starts: self.starts,
            thermal: self.thermal,
        }
    }

    /// The trip information given to the strategy.
    pub fn trip(&self) -> &TripInfo {
        &self.trip
    }

    /// The next step's index (`cycle.steps()` when done).
    pub fn step(&self) -> usize {
        self.k
    }

    /// SoC now.
    pub fn soc(&self) -> f64 {
        self.soc
    }

    /// Whether the engine ran over the last step.
    pub fn engine_on(&self) -> bool {
        self.engine_on
    }

    /// Distance driven so far \[m\].
    pub fn distance_m(&self) -> f64 {
        self.distance_m
    }

    /// Engine temperature now \[K\] (`None` without a thermal model).
    pub fn engine_temp_k(&self) -> Option<f64> {
        self.thermal.map(|t| t.temp_k)
    }

    /// The thermal coefficient of the next step, whose table is `table` (1
    /// without a thermal model).
    fn coefficient(&self, table: &CandidateTable) -> f64 {
        self.thermal.map_or(1.0, |t| {
            t.advance(self.cycle.speed_mps()[self.k], table.dt_s()).1
        })
    }

    /// What a strategy sees at the next step, whose candidates are `table`.
    pub fn context<'t>(&'t self, table: &'t CandidateTable) -> StepContext<'t> {
        StepContext {
            engine_temp_k: self.engine_temp_k(),
            thermal_coefficient: self.coefficient(table),
            k: self.k,
            time_s: self.cycle.time_s()[self.k],
            distance_m: self.distance_m,
            soc: self.soc,
            engine_on: self.engine_on,
            engine_on_for_s: self.on_for_s,
            table,
            model: &self.model,
            trip: &self.trip,
        }
    }

    /// The error of a step where no candidate keeps the battery within its
    /// limits.
    pub fn infeasible(&self, ctx: &StepContext) -> SimError {
        SimError::BatteryInfeasible {
            step: self.k,
            time_s: self.cycle.time_s()[self.k],
            soc: self.soc,
            reason: battery_reason(ctx),
        }
    }

    /// Applies candidate `i` of the next step's `table` (recording the
    /// strategy's `s` and co-state, if any) and advances; the battery limit it
    /// breaks, if it does (nothing is then changed).
    pub fn apply(
        &mut self,
        table: &CandidateTable,
        i: usize,
        s: Option<f64>,
        lambda: Option<f64>,
    ) -> Result<&Sample, BatteryLimit> {
        let v = &self.model.vehicle;
        let k = self.k;
        let step = v.battery.step(self.soc, table.power_w[i], table.dt_s())?;
        let mut op = table.operating_point_on(&self.model.powertrain, i);
        let dt = table.dt_s();
        let thermal = self
            .thermal
            .map(|t| (t, t.advance(self.cycle.speed_mps()[k], dt)));
        if let Some((_, (_, c))) = thermal {
            op.fuel_gps /= c;
            op.fuel_w /= c;
        }
        if let Some(s) = s {
            self.s_sum += s;
            self.s_count += 1;
        }
        self.starts.push(op.engine_on && !self.engine_on);
        self.samples.push(Sample {
            time_s: self.cycle.time_s()[k],
            distance_m: self.distance_m,
            speed_mps: self.cycle.speed_mps()[k],
            soc: self.soc,
            current_a: step.current_a,
            fuel_gps: op.fuel_gps,
            engine_on: op.engine_on,
            gear: op.gear,
            battery_w: table.power_w[i],
            battery_loss_w: step.loss_w,
            s,
            lambda,
            candidate: i,
            engine_temp_k: self.thermal.map(|t| t.temp_k),
            thermal_coefficient: thermal.map(|(_, (_, c))| c),
        });
        if let Some((mut t, (temp_k, _))) = thermal {
            t.temp_k = temp_k;
            t.fuel_w = op.fuel_w;
            t.shaft_w = op.engine_torque_nm * op.engine_radps;
            self.thermal = Some(t);
        }
        self.on_for_s = if op.engine_on {
            self.on_for_s + dt
        } else {
            0.0
        };
        self.engine_on = op.engine_on;
        self.distance_m += table.demand.speed_mps * dt;
        self.soc = step.soc_next;
        if self.depleted_at.is_none() && self.soc <= self.trip.soc_final {
            self.depleted_at = Some(self.distance_m);
        }
        self.points.push(op);
        self.battery.push(step);
        self.k += 1;
        Ok(&self.samples[k])
    }

    /// The trajectory and metrics of the steps applied (every step of the
    /// cycle, for a finished run), under the strategy's name; `started` is
    /// when the caller began, for the runtime.
    pub fn finish(mut self, strategy: &str, started: Instant) -> SimResult {
        let n = self.k;
        self.samples.push(Sample {
            time_s: self.cycle.time_s()[n],
            distance_m: self.distance_m,
            speed_mps: self.cycle.speed_mps()[n],
            soc: self.soc,
            current_a: 0.0,
            fuel_gps: 0.0,
            engine_on: self.engine_on,
            gear: self.points.last().map_or(1, |p| p.gear),
            battery_w: 0.0,
            battery_loss_w: 0.0,
            s: None,
            lambda: None,
            candidate: 0,
            engine_temp_k: self.thermal.map(|t| t.temp_k),
            thermal_coefficient: None,
        });
        let trajectory = Trajectory {
            samples: self.samples,
            points: self.points,
            battery: self.battery,
            starts: self.starts,
            labels: self.model.powertrain.labels(),
            target_speed_mps: self.cycle.trace_miss().map(|m| m.target_speed_mps.clone()),
        };
        let mut metrics = metrics(
            &self.model,
            &self.cycle,
            strategy,
            &trajectory,
            self.trip.factors.s_dis,
            self.depleted_at,
            started.elapsed().as_secs_f64(),
        );
        metrics.s_mean = (self.s_count > 0).then(|| self.s_sum / self.s_count as f64);
        SimResult {
            trajectory,
            metrics,
        }
    }
}

fn battery_reason(ctx: &StepContext) -> String {
    // The limit met by the candidate that comes closest: the least-power one.
    let i =
        (0..ctx.table.len()).min_by(|&a, &b| ctx.table.power_w[a].total_cmp(&ctx.table.power_w[b]));
    match i.map(|i| (i, ctx.battery(i))) {
        // The strategy emptied the battery before a step the rest of the
        // powertrain cannot drive alone: the trace (the same for every
        // strategy, so that gaps compare) cannot be followed from here.
        Some((i, Err(limit @ BatteryLimit::BelowSocMin(_)))) => format!(
            "even the least-discharging control: {limit}; this step needs at least {:.1} kW from the battery, and the strategy came to it with the battery empty (every strategy drives the same trace: one that keeps charge for such a step follows it)",
            ctx.table.power_w[i] / 1e3
        ),
        Some((_, Err(limit))) => format!("even the least-discharging control: {limit}"),
        _ => "no candidate".to_string(),
    }
}

/// Metrics of a trajectory.
pub fn metrics(
    model: &Model,
    cycle: &DriveCycle,
    strategy: &str,
    t: &Trajectory,
    s_correction: f64,
    charge_depleting_m: Option<f64>,
    runtime_s: f64,
) -> Metrics {
    let v = &model.vehicle;
    let e = &v.engine;
    let mut fuel_g = 0.0;
    let mut loss_j = 0.0;
    let mut ah = 0.0;
    let mut ev_m = 0.0;
    for (k, (p, b)) in t.points.iter().zip(&t.battery).enumerate() {
        let dt = cycle.time_s()[k + 1] - cycle.time_s()[k];
        fuel_g += p.fuel_gps * dt + if t.starts[k] { e.start_fuel_g } else { 0.0 };
        loss_j += b.loss_w * dt;
        ah += b.current_a.abs() * dt / 3600.0;
        if !p.engine_on {
            ev_m += 0.5 * (cycle.speed_mps()[k] + cycle.speed_mps()[k + 1]) * dt;
        }
    }
    let distance_m = t.samples.last().map_or(0.0, |s| s.distance_m);
    let soc_final = t.samples.last().map_or(f64::NAN, |s| s.soc);
    let soc_target = v.config.battery.soc_final;
    let v_end = v.battery.voc.eval(soc_final);
    Metrics {
        cycle: cycle.name().to_string(),
        strategy: strategy.to_string(),
        distance_km: distance_m / 1e3,
        duration_s: cycle.duration_s(),
        fuel_g,
        fuel_l_per_100km: if distance_m > 0.0 {
            fuel_g / e.density_g_per_l / (distance_m / 1e5)
        } else {
            0.0
        },
        fuel_corrected_g: corrected_fuel_g(
            fuel_g,
            soc_final,
            soc_target,
            s_correction,
            v.battery.capacity_ah,
            v_end,
            e.lhv_j_per_g,
        ),
        s_correction,
        s_mean: None,
        soc_final,
        soc_target,
        battery_loss_kj: loss_j / 1e3,
        ah_throughput: ah,
        engine_starts: t.starts.iter().filter(|&&s| s).count(),
        ev_share: if distance_m > 0.0 {
            ev_m / distance_m
        } else {
            0.0
        },
        charge_depleting_km: charge_depleting_m.map(|m| m / 1e3),
        runtime_s,
        trace_miss: TraceMissMetrics::of(cycle),
    }
}

/// The columns of the trajectory CSV every layout shares, before its own.
pub const TRAJECTORY_COMMON_COLUMNS: [&str; 12] = [
    "time_s",
    "distance_m",
    "speed_mps",
    "soc",
    "current_a",
    "fuel_gps",
    "engine_on",
    "gear",
    "battery_w",
    "battery_loss_w",
    "s",
    "lambda",
];

/// Column names of the trajectory CSV of a layout: the common ones, then its two
/// controls, the engine's speed and torque, each machine's speed and torque, its
/// two wheel-power paths and the friction brakes.
pub fn trajectory_columns(labels: &Labels) -> Vec<String> {
    let mut c: Vec<String> = TRAJECTORY_COMMON_COLUMNS
        .iter()
        .map(|s| s.to_string())
        .collect();
    c.extend(labels.controls.iter().map(|s| s.to_string()));
    c.push("engine_rpm".into());
    c.push("engine_torque_nm".into());
    for m in labels.machines.iter().filter(|m| !m.is_empty()) {
        c.push(format!("{m}_rpm"));
        c.push(format!("{m}_torque_nm"));
    }
    c.extend(
        labels
            .wheels
            .iter()
            .filter(|w| !w.is_empty())
            .map(|s| s.to_string()),
    );
    c.push("friction_brake_w".into());
    c
}

/// The trajectory's columns ([`trajectory_columns`]), each a value per sample
/// `t_k` (`None` where a column is undefined: `s` and `lambda` of a strategy
/// without them, the last sample's): what the CSV writes, as numbers.
pub fn trajectory_table(t: &Trajectory) -> Vec<(String, Vec<Option<f64>>)> {
    let mut names = trajectory_columns(&t.labels);
    let thermal = t.samples.first().is_some_and(|s| s.engine_temp_k.is_some());
    if thermal {
        names.push("engine_temp_k".into());
        names.push("thermal_coefficient".into());
    }
    // The target beside the achieved speed, only where they differ (a trace
    // miss), so that a followed cycle's CSV keeps its columns.
    let target = t
        .target_speed_mps
        .as_deref()
        .filter(|v| v.len() == t.samples.len());
    if target.is_some() {
        names.push("target_speed_mps".into());
    }
    let mut cols: Vec<Vec<Option<f64>>> = vec![Vec::with_capacity(t.samples.len()); names.len()];
    let rpm = |w: f64| w / crate::vehicle::RPM;
    let mut row = Vec::with_capacity(names.len());
    for (k, s) in t.samples.iter().enumerate() {
        let p = t.points.get(k).copied().unwrap_or_default();
        row.clear();
        row.extend([
            Some(s.time_s),
            Some(s.distance_m),
            Some(s.speed_mps),
            Some(s.soc),
            Some(s.current_a),
            Some(s.fuel_gps),
            Some(f64::from(u8::from(s.engine_on))),
            Some(s.gear as f64),
            Some(s.battery_w),
            Some(s.battery_loss_w),
            s.s,
            s.lambda,
            Some(p.u[0]),
            Some(p.u[1]),
            Some(rpm(p.engine_radps)),
            Some(p.engine_torque_nm),
        ]);
        for (m, name) in p.machines.iter().zip(t.labels.machines) {
            if !name.is_empty() {
                row.extend([Some(rpm(m.radps)), Some(m.torque_nm)]);
            }
        }
        for (w, name) in p.wheel_w.iter().zip(t.labels.wheels) {
            if !name.is_empty() {
                row.push(Some(*w));
            }
        }
        row.push(Some(p.friction_brake_w));
        if thermal {
            row.extend([s.engine_temp_k, s.thermal_coefficient]);
        }
        if let Some(v) = target {
            row.push(Some(v[k]));
        }
        debug_assert_eq!(row.len(), names.len());
        for (c, v) in cols.iter_mut().zip(&row) {
            c.push(*v);
        }
    }
    names.into_iter().zip(cols).collect()
}

/// The trajectory as CSV: one row per sample `t_k`, with the state at `t_k` and the
/// control applied over `[t_k, t_{k+1}]` (the last row's step columns are zero);
/// the columns of [`trajectory_table`], an undefined value an empty cell.
pub fn trajectory_csv(t: &Trajectory) -> String {
    use std::fmt::Write;
    let table = trajectory_table(t);
    let names: Vec<&str> = table.iter().map(|(n, _)| n.as_str()).collect();
    let mut out = names.join(",");
    out.push('\n');
    for k in 0..t.samples.len() {
        for (j, (_, col)) in table.iter().enumerate() {
            if j > 0 {
                out.push(',');
            }
            if let Some(v) = col[k] {
                write!(out, "{v}").expect("writing to a String cannot fail");
            }
        }
        out.push('\n');
    }
    out
}
