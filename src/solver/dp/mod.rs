//! Dynamic programming: the global optimum on the SoC grid.
//!
//! State: SoC on a uniform grid over the window, and (by default) the engine's
//! on/off state so that a start can cost fuel. Backward recursion
//!
//! ```text
//! J_N(s, e) = 0 if s ≥ SoC_final, +∞ otherwise
//! J_k(s, e) = min_c  fuel_c + m_start·[on_c ∧ ¬e] + J_{k+1}(s − i(s, P_c)·Δt/(3600·Q), on_c)
//! ```
//!
//! over the step's candidates `c` (the shared candidate table), with every battery
//! limit checked by the shared battery transition and `J_{k+1}` linearly
//! interpolated in SoC. Infeasible is `+∞` and is never interpolated with a finite
//! value (that would give a finite cost to an infeasible state).
//!
//! **The final constraint is treated exactly with a boundary line** (Sundström,
//! Ambühl & Guzzella 2010): `b_k`, the lowest SoC at step k from which
//! `SoC_N ≥ SoC_final` can still be met, and the cost of the only path from it (the
//! most-charging control at every step), are computed backward alongside the grid.
//! Between `b_{k+1}` and the first feasible grid point the cost-to-go is
//! interpolated between the boundary node and that grid point, instead of between
//! `+∞` and a finite value; so the feasible region does not erode by a grid cell
//! per step and the constraint holds with equality where it binds.
//!
//! The forward pass starts from `SoC_init` (off the grid in general) and at every
//! step re-optimises over all candidates at the true state, with the exact battery
//! step; the reported fuel is this forward simulation's. The cost-to-go of every
//! stage is kept in single precision (4 bytes per state and stage; see
//! [`DpSolution::state_bytes`]): the forward re-optimisation and the co-state
//! `λ = ∂J/∂SoC` along the optimal path need it, and a policy alone could give
//! neither. The recursion itself runs in double precision.
//!
//! Parallel over grid points with rayon; each grid point is computed by one task in
//! a fixed order, so the result is bit for bit the same with any number of threads.

mod backward;
mod bound;
mod certify;
mod forward;
mod grid;
mod kernel;
mod multistate;
mod simd;

use backward::Band;
pub use bound::{lower_bound, BoundSearch, LowerBound, Unavailable};
pub use certify::{
    solve_certified, Certificate, CertifyError, Tolerance, ToleranceUnreachable, BAND_MIN,
    BAND_STEPS, MAX_REFINEMENTS, REFINE_FACTOR,
};
pub use forward::PathMetrics;
pub use multistate::{multistate_memory, Axis, SlowStates};
pub use simd::{Kernel, KernelError, ENV as KERNEL_ENV};

use super::problem::Problem;

/// Grid points per parallel task. Each chunk is its own task (no larger leaves),
/// so a thread that runs out of work steals at most a chunk's worth from the
/// other's tail: 27 tasks per stage at 0.1 %.
const CHUNK: usize = 32;

/// Candidates per batch of the inner loop.
const BATCH: usize = 32;

/// Fixed-point iterations for the boundary SoC (converges to rounding in 3).
const BOUNDARY_ITERATIONS: usize = 8;

/// The default spacing of the DP's engine-temperature grid \[K\] (its
/// convergence: docs/multistate-dp.md).
pub const TEMP_STEP_K: f64 = 2.0;

/// DP settings.
#[derive(Debug, Clone, PartialEq)]
pub struct DpSettings {
    /// Grid spacing in SoC (0.001 = 0.1 %).
    pub soc_step: f64,
    /// Carry the engine on/off state (start fuel in the recursion).
    pub engine_state: bool,
    /// Skip dominated candidates where that is exact: at a stage whose
    /// cost-to-go never rises with SoC, a candidate with more battery power and
    /// no less fuel than another cannot be strictly better (checked per stage).
    pub prune: bool,
    /// The build of the inner loop ([`Kernel`]; all give the same bits).
    /// `None`: the one `EMSBENCH_SIMD` names, else the best this CPU has. A
    /// kernel this CPU lacks is an error ([`DpError::Kernel`]).
    pub kernel: Option<Kernel>,
    /// Largest allocation the solve may make \[bytes\]; a larger one is refused
    /// before it is made ([`memory_estimate`]).
    pub max_memory_bytes: u64,
    /// Return the cost-to-go of every stage ([`DpSolution::cost_to_go`]): the
    /// history the backward pass stores anyway, handed over instead of freed.
    pub keep_cost_to_go: bool,
    /// Battery terms of a weighted objective (zero: least fuel, the problem of
    /// the benchmark). With weights the stage cost is fuel + the weights' price
    /// of the step's loss and throughput at each grid point (on the same vector
    /// kernel); the pruning rule (exact for fuel alone) is then not used.
    pub battery: crate::vehicle::BatteryWeights,
    /// Report a proven lower bound beside the path's fuel (the solution's
    /// [`Certificate`]; [`solve_certified`]). Off for the solver's internal
    /// uses that only need a path (the sweep's reference, the convex
    /// cross-check's schedule).
    pub certify: bool,
    /// Refine until the bracket is within this tolerance (with `certify`).
    pub tolerance: Option<Tolerance>,
    /// The engine temperature as a DP state, on a grid of this spacing \[K\],
    /// for a car with an engine thermal model ([`solve_with_slow_states`]);
    /// `None`: the one-state DP, which optimises the warm map (its path
    /// replayed through the temperature). No effect on a car without one.
    pub temperature_step_k: Option<f64>,
}

/// Why a solve did not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DpError {
    /// The SoC step is out of range.
    #[error(transparent)]
    Grid(#[from] crate::limits::RangeError),
    /// The cost-to-go history would not fit.
    #[error(transparent)]
    Memory(#[from] crate::limits::MemoryError),
    /// The kernel asked for (`EMSBENCH_SIMD`, [`DpSettings::kernel`]) is not
    /// one, or this CPU lacks it.
    #[error(transparent)]
    Kernel(#[from] KernelError),
}

/// Bytes of the cost-to-go history (f32 per stage, state and grid point) and the
/// solver's working arrays for `p` at `settings`: the allocation a solve makes.
pub fn memory_estimate(p: &Problem, settings: &DpSettings) -> u64 {
    memory_estimate_for(p.steps.len(), p.soc.max - p.soc.min, settings)
}

/// The memory check of [`check`] from the figures alone, before the problem (or
/// its candidate tables) is built: `steps` stages of cycle `name` over a SoC
/// window of `span`.
pub fn check_memory_for(
    name: &str,
    steps: usize,
    span: f64,
    settings: &DpSettings,
) -> Result<(), crate::limits::MemoryError> {
    crate::limits::check_memory(
        format!(
            "the DP on `{name}` ({steps} steps at SoC step {})",
            settings.soc_step
        ),
        memory_estimate_for(steps, span, settings),
        settings.max_memory_bytes,
        "use a coarser --soc-step (memory scales with 1/step) or a shorter cycle",
    )
}

/// [`memory_estimate`] from the figures alone: `steps` stages over a SoC window
/// of `span`.
pub fn memory_estimate_for(steps: usize, span: f64, settings: &DpSettings) -> u64 {
    let m = ((span / settings.soc_step).max(0.0) * (1.0 + 1e-12)).floor() + 1.0;
    let states = if settings.engine_state { 2.0 } else { 1.0 };
    let n = steps as f64;
    // History (4 bytes), two f64 cost arrays and the grid's four f64 tables, the
    // boundary line per stage and the forward pass's per-step records.
    let bytes = (n + 1.0) * states * m * 4.0 + m * (2.0 * states + 4.0) * 8.0 + (n + 1.0) * 64.0;
    bytes.min(u64::MAX as f64) as u64
}

impl Default for DpSettings {
    fn default() -> Self {
        DpSettings {
            soc_step: 0.001,
            engine_state: true,
            prune: true,
            kernel: None,
            max_memory_bytes: crate::limits::DEFAULT_MAX_MEMORY_BYTES,
            keep_cost_to_go: false,
            battery: crate::vehicle::BatteryWeights::default(),
            certify: true,
            tolerance: None,
            temperature_step_k: Some(TEMP_STEP_K),
        }
    }
}

/// Outcome of a solve.
#[derive(Debug, Clone, PartialEq)]
pub enum DpStatus {
    /// The optimum on the grid was found.
    Optimal,
    /// No control sequence meets the constraints.
    Infeasible {
        /// The step where it fails.
        step: usize,
        /// Its start time \[s\].
        time_s: f64,
        /// Why.
        reason: String,
    },
}

/// The DP's result: the forward path and the solver's figures.
#[derive(Debug, Clone)]
pub struct DpSolution {
    /// Optimal or infeasible.
    pub status: DpStatus,
    /// Grid spacing used.
    pub soc_step: f64,
    /// Grid points.
    pub soc_points: usize,
    /// Engine states carried (1 or 2).
    pub engine_states: usize,
    /// `Σ_k soc_points × engine_states × candidates_k`.
    pub evaluations: u64,
    /// Wall time of the backward recursion \[s\].
    pub backward_s: f64,
    /// Wall time of the forward pass \[s\].
    pub forward_s: f64,
    /// Bytes stored per state and stage (the cost-to-go in `f32`).
    pub state_bytes: usize,
    /// Stages where the pruning rule held and was used.
    pub pruned_stages: usize,
    /// The kernel that ran the backward pass (every kernel gives the same bits).
    pub kernel: Kernel,
    /// Cost-to-go at the initial state \[g\] (grid estimate; the forward fuel is the
    /// reported one).
    pub cost_to_go_g: f64,
    /// Chosen candidate per step, as its index in the original candidate list
    /// (the step's candidate table).
    pub path: Vec<usize>,
    /// SoC at each sample 0..=N.
    pub soc: Vec<f64>,
    /// Engine on over each step.
    pub engine_on: Vec<bool>,
    /// Co-state `∂J/∂SoC` [g per unit SoC] at each sample 0..N along the path, when
    /// defined.
    pub lambda: Vec<Option<f64>>,
    /// The co-state as an ECMS equivalence factor `s = −λ·Q_lhv / (3600·Q·Voc)`.
    pub s: Vec<Option<f64>>,
    /// Fuel of the forward path including start fuel \[g\].
    pub fuel_g: f64,
    /// The divisor of each step's fuel along the path (an n-state solve: the
    /// engine temperature's efficiency coefficient); empty: 1 throughout.
    pub fuel_divisor: Vec<f64>,
    /// The cost-to-go of every stage, when [`DpSettings::keep_cost_to_go`]
    /// (of the first, uniform pass of a certified solve).
    pub cost_to_go: Option<CostToGo>,
    /// The lower bound and the refinement, for a certified solve
    /// ([`solve_certified`]).
    pub certificate: Option<Certificate>,
    /// The slow states' axes of an n-state solve ([`solve_with_slow_states`]:
    /// the engine temperature's), empty for the one-state DP.
    pub slow_axes: Vec<Axis>,
    /// The cost-to-go of an n-state solve, when
    /// [`DpSettings::keep_cost_to_go`].
    pub slow_cost_to_go: Option<SlowCostToGo>,
}

/// The n-state DP's cost-to-go \[g\]: `[stage, engine state, slow axis 1, …,
/// slow axis n, SoC point]` (for the engine temperature: `[stage, engine
/// state, temperature, SoC]`), `+∞` where the constraints cannot be met, in
/// f32 as the solver keeps it.
#[derive(Debug, Clone, PartialEq)]
pub struct SlowCostToGo {
    /// The SoC of each grid point.
    pub soc: Vec<f64>,
    /// Each slow axis's nodes.
    pub axes: Vec<Axis>,
    /// The values.
    pub values: ndarray::ArrayD<f32>,
}

/// The DP's cost-to-go `J_k(SoC, engine state)` \[g\] on its grid: stage
/// `k = 0..=N` (at `t_k`, `J_N` the terminal cost) × engine state (0 off, 1 on;
/// one state without the engine state) × SoC grid point. `+∞` where the
/// constraints cannot be met from that state. Stored in `f32`, as the solver
/// keeps it.
#[derive(Debug, Clone, PartialEq)]
pub struct CostToGo {
    /// The SoC of each grid point.
    pub soc: Vec<f64>,
    /// `[stage][engine state][SoC point]`.
    pub values: ndarray::Array3<f32>,
}

/// Solves the problem. `progress(done)` is called after each backward stage.
/// The SoC step is checked and the memory estimated first: a step out of range
/// or an allocation above `settings.max_memory_bytes` is an error, never an abort.
pub fn solve(
    p: &Problem,
    settings: &DpSettings,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<DpSolution, DpError> {
    let (mut sol, b) = solve_keeping(p, settings, progress)?;
    if settings.keep_cost_to_go {
        sol.cost_to_go = Some(b.into_cost_to_go(p));
    }
    Ok(sol)
}

/// [`solve`], the backward pass kept (a refinement reads it around its band).
fn solve_keeping(
    p: &Problem,
    settings: &DpSettings,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<(DpSolution, backward::Backward), DpError> {
    check(p, settings)?;
    let token = Kernel::select(settings.kernel)?;
    // On a worker thread of the pool: each stage's parallel loop then forks and
    // joins among the workers. Called from outside the pool (the command line's
    // main thread), every stage would otherwise hand its work to the pool and
    // block until woken, two thread wake-ups per stage.
    Ok(rayon::scope(|_| {
        let b = backward::backward(p, settings, token, None, progress);
        let sol = forward::forward(p, settings, &b, None);
        (sol, b)
    }))
}

impl backward::Backward {
    /// The history of an unbanded pass as the `[stage, engine state, SoC]` array.
    pub(super) fn into_cost_to_go(self, p: &Problem) -> CostToGo {
        let shape = (p.steps.len() + 1, self.states, self.grid.m);
        CostToGo {
            values: ndarray::Array3::from_shape_vec(shape, self.history)
                .expect("the history holds (N+1) × states × grid points values"),
            soc: self.grid.soc,
        }
    }
}

/// [`solve`] over SoC × the slow states `slow` (the engine temperature, say)
/// × engine state: the n-state DP (`multistate.rs`), with the certificate of
/// the warm problem's bound of its path when `settings.certify` (the lower
/// bound of the problem's own fuel: `slow`'s fuel divisors are ≤ 1, checked,
/// so it holds; docs/multistate-dp.md).
/// No refinement: a tolerance is checked, not pursued.
pub fn solve_with_slow_states(
    p: &Problem,
    settings: &DpSettings,
    slow: &dyn SlowStates,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<DpSolution, DpError> {
    let (mut sol, b) = multistate::solve(p, settings, slow, progress)?;
    if settings.keep_cost_to_go {
        sol.slow_cost_to_go = Some(b.into_cost_to_go(p.steps.len()));
    }
    if settings.certify {
        // The warm problem's bound holds where no slow state lowers the fuel.
        let mut cert = certify::bound_of_path(p, settings, &sol);
        if let Some((step, divisor)) =
            multistate::divisor_above_one(slow, p.steps.len(), &sol.fuel_divisor)
        {
            cert.lower_bound = Err(Unavailable::SlowDivisor { step, divisor });
        }
        sol.certificate = Some(cert);
    }
    Ok(sol)
}

/// [`solve`] on the points of a band of SoC per stage, the pass `coarse`
/// standing in around it (a refinement, see [`certify`]). The memory check
/// counts the band's points.
fn solve_in_band(
    p: &Problem,
    settings: &DpSettings,
    band: &Band,
    coarse: &backward::Backward,
) -> Result<DpSolution, DpError> {
    crate::limits::check_soc_step("the SoC step", settings.soc_step, p.soc.min, p.soc.max)?;
    let token = Kernel::select(settings.kernel)?;
    // Each stage's band widened to whole chunks (at most one more on each side).
    let points: f64 = band
        .lo
        .iter()
        .zip(&band.hi)
        .map(|(lo, hi)| ((hi - lo).max(0.0) / settings.soc_step).floor() + 1.0 + 2.0 * CHUNK as f64)
        .sum();
    let states = if settings.engine_state { 2.0 } else { 1.0 };
    let m = ((p.soc.max - p.soc.min) / settings.soc_step).floor() + 1.0;
    let bytes = points * states * 4.0
        + m * (2.0 * states + 4.0) * 8.0
        + (p.steps.len() as f64 + 1.0) * 64.0;
    crate::limits::check_memory(
        format!(
            "the refined DP on `{}` ({} steps, SoC step {} in a band)",
            p.cycle,
            p.steps.len(),
            settings.soc_step
        ),
        bytes.min(u64::MAX as f64) as u64,
        settings.max_memory_bytes,
        "use a looser --tolerance or a coarser --soc-step",
    )?;
    Ok(rayon::scope(|_| {
        let b = backward::backward(p, settings, token, Some((band, coarse)), &|_| {});
        forward::forward(p, settings, &b, Some(coarse))
    }))
}

/// The checks [`solve`] makes before it allocates: the SoC step's range and the
/// memory estimate against `settings.max_memory_bytes`.
pub fn check(p: &Problem, settings: &DpSettings) -> Result<(), DpError> {
    crate::limits::check_soc_step("the SoC step", settings.soc_step, p.soc.min, p.soc.max)?;
    check_memory_for(&p.cycle, p.steps.len(), p.soc.max - p.soc.min, settings)?;
    Kernel::select(settings.kernel)?;
    Ok(())
}
