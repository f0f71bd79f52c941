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

use std::cmp::Ordering;
use std::time::Instant;

use rayon::prelude::*;

use super::problem::{Problem, SolverStep};
use crate::vehicle::battery::current_a;

/// Relative fuel error of the DP per unit of SoC grid spacing: the optimum
/// converges to first order in the spacing (linear interpolation of the
/// cost-to-go). Measured on trip7 at 0.1/0.05/0.025 %: 929.99/928.22/927.37 g
/// (limit ≈ 926.5 g), an error of 3.8 × spacing; 5 leaves a margin.
pub const GRID_ERROR_PER_STEP: f64 = 5.0;

/// How far below the DP optimum (relative) another method may land without a
/// bug: the DP's own grid error at this SoC spacing (0.5 % at 0.1 %).
pub fn grid_tolerance(soc_step: f64) -> f64 {
    GRID_ERROR_PER_STEP * soc_step
}

/// Grid points per parallel task. Each chunk is its own task (no larger leaves),
/// so a thread that runs out of work steals at most a chunk's worth from the
/// other's tail: 27 tasks per stage at 0.1 %.
const CHUNK: usize = 32;

/// Candidates per batch of the inner loop.
const BATCH: usize = 32;

/// Fixed-point iterations for the boundary SoC (converges to rounding in 3).
const BOUNDARY_ITERATIONS: usize = 8;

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
    /// Use the AVX-512 build of the inner loop where the CPU has it (same bits).
    pub simd: bool,
    /// Largest allocation the solve may make \[bytes\]; a larger one is refused
    /// before it is made ([`memory_estimate`]).
    pub max_memory_bytes: u64,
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
}

/// Bytes of the cost-to-go history (f32 per stage, state and grid point) and the
/// solver's working arrays for `p` at `settings`: the allocation a solve makes.
pub fn memory_estimate(p: &Problem, settings: &DpSettings) -> u64 {
    memory_estimate_for(p.steps.len(), p.soc.max - p.soc.min, settings)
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
            simd: true,
            max_memory_bytes: crate::limits::DEFAULT_MAX_MEMORY_BYTES,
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
    /// Whether the AVX-512 kernel ran (else the portable loop; the same bits).
    pub simd: bool,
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
}

/// The SoC grid with the battery parameters at each point.
struct Grid {
    min: f64,
    inv_step: f64,
    m: usize,
    soc: Vec<f64>,
    voc: Vec<f64>,
    r_dis: Vec<f64>,
    r_chg: Vec<f64>,
}

impl Grid {
    fn new(p: &Problem, step: f64) -> Self {
        let span = p.soc.max - p.soc.min;
        // Largest m with min + (m−1)·step ≤ max (a small slack absorbs rounding).
        let m = ((span / step) * (1.0 + 1e-12)).floor() as usize + 1;
        let soc: Vec<f64> = (0..m).map(|j| p.soc.min + j as f64 * step).collect();
        let b = &p.battery;
        Grid {
            min: p.soc.min,
            inv_step: 1.0 / step,
            m,
            voc: soc.iter().map(|&s| b.voc.eval(s)).collect(),
            r_dis: soc.iter().map(|&s| b.r_discharge.eval(s)).collect(),
            r_chg: soc.iter().map(|&s| b.r_charge.eval(s)).collect(),
            soc,
        }
    }

    /// `J(s)` by linear interpolation; `+∞` never mixes with a finite value except
    /// through the boundary node `(b, J_b)`.
    #[inline(always)]
    fn interp<T: Copy + Into<f64>>(&self, jn: &[T], s: f64, boundary: Option<(f64, f64)>) -> f64 {
        let (i, w) = self.locate(s);
        self.interp_at(jn, i, w, s, boundary)
    }

    /// Cell `i` and weight `w ∈ [0, 1]` of SoC `s` (clamped to the grid).
    #[inline(always)]
    fn locate(&self, s: f64) -> (usize, f64) {
        let x = (s - self.min) * self.inv_step;
        // s ≥ min is guaranteed by the battery transition; x < 0 only by rounding.
        let i = (x.max(0.0) as usize).min(self.m - 2);
        (i, (x - i as f64).clamp(0.0, 1.0))
    }

    /// [`Grid::interp`] with the cell already located.
    #[inline(always)]
    fn interp_at<T: Copy + Into<f64>>(
        &self,
        jn: &[T],
        i: usize,
        w: f64,
        s: f64,
        boundary: Option<(f64, f64)>,
    ) -> f64 {
        let (a, b): (f64, f64) = (jn[i].into(), jn[i + 1].into());
        if a < f64::INFINITY && b < f64::INFINITY {
            return a + w * (b - a);
        }
        self.interp_edge(a, b, i, w, s, boundary)
    }

    #[cold]
    fn interp_edge(
        &self,
        a: f64,
        b: f64,
        i: usize,
        w: f64,
        s: f64,
        boundary: Option<(f64, f64)>,
    ) -> f64 {
        if a == f64::INFINITY && b < f64::INFINITY {
            // The boundary lies in this cell: interpolate between it and the
            // first feasible grid point.
            return match boundary {
                Some((bs, bc)) if s >= bs => {
                    let gb = self.soc[i + 1];
                    if gb > bs {
                        bc + (s - bs) / (gb - bs) * (b - bc)
                    } else {
                        b
                    }
                }
                _ => f64::INFINITY,
            };
        }
        if a < f64::INFINITY && w == 0.0 {
            return a;
        }
        f64::INFINITY
    }

    /// `∂J/∂SoC` at `s` from the cell around it (or the boundary node), if finite.
    fn slope<T: Copy + Into<f64>>(
        &self,
        jn: &[T],
        s: f64,
        boundary: Option<(f64, f64)>,
    ) -> Option<f64> {
        let x = (s - self.min) * self.inv_step;
        let i = (x.max(0.0) as usize).min(self.m - 2);
        let (a, b): (f64, f64) = (jn[i].into(), jn[i + 1].into());
        if a < f64::INFINITY && b < f64::INFINITY {
            return Some((b - a) * self.inv_step);
        }
        match boundary {
            Some((bs, bc)) if a == f64::INFINITY && b < f64::INFINITY && self.soc[i + 1] > bs => {
                Some((b - bc) / (self.soc[i + 1] - bs))
            }
            _ => None,
        }
    }
}

/// The boundary node at a stage: lowest feasible SoC and the cost from it per
/// engine state.
#[derive(Debug, Clone, Copy)]
struct Boundary {
    soc: f64,
    cost: [f64; 2],
}

impl Boundary {
    fn node(b: Option<Boundary>, state: usize) -> Option<(f64, f64)> {
        b.map(|b| (b.soc, b.cost[state]))
    }
}

/// Per-task buffers of the inner loop (allocated once per task, not per call).
struct Scratch {
    next: [f64; BATCH],
    allowed: [bool; BATCH],
    edge: [bool; BATCH],
    cost: [f64; BATCH],
}

impl Scratch {
    fn new() -> Self {
        Scratch {
            next: [0.0; BATCH],
            allowed: [false; BATCH],
            edge: [false; BATCH],
            cost: [0.0; BATCH],
        }
    }
}

/// One engine block of a step's candidates as the inner loop reads them:
/// ascending power (charging, `P < 0`, first), padded to a multiple of [`LANES`]
/// (see [`Padded`]).
#[derive(Clone, Copy)]
struct Run<'a> {
    fuel_g: &'a [f64],
    power_w: &'a [f64],
}

/// Candidates per vector of the inner loop.
const LANES: usize = 8;

/// A stage's two engine blocks, each padded to a multiple of [`LANES`] by
/// repeating its last candidate: a duplicate lands where the original does and
/// cannot change a minimum, and the inner loop then runs in whole vectors with
/// no scalar remainder. Buffers are reused from stage to stage.
#[derive(Default)]
struct Padded {
    fuel_g: [Vec<f64>; 2],
    power_w: [Vec<f64>; 2],
}

impl Padded {
    fn fill(&mut self, fuel_g: &[f64], power_w: &[f64], n_off: usize) {
        for (b, range) in [(0, 0..n_off), (1, n_off..fuel_g.len())] {
            let (f, p) = (&mut self.fuel_g[b], &mut self.power_w[b]);
            f.clear();
            p.clear();
            f.extend_from_slice(&fuel_g[range.clone()]);
            p.extend_from_slice(&power_w[range]);
            if let (Some(&lf), Some(&lp)) = (f.last(), p.last()) {
                let padded = f.len().div_ceil(LANES) * LANES;
                f.resize(padded, lf);
                p.resize(padded, lp);
            }
        }
    }

    fn runs(&self) -> [Run<'_>; 2] {
        [0, 1].map(|b| Run {
            fuel_g: &self.fuel_g[b],
            power_w: &self.power_w[b],
        })
    }
}

impl Run<'_> {
    /// Least `fuel + J(next SoC)` over the run from grid point `j`. Sorted by
    /// power, the candidates the battery rejects sit at the ends of the run, so
    /// the loop is straight-line with predictable branches.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn best<const SIMD: bool>(
        &self,
        p: &Problem,
        g: &Grid,
        j: usize,
        kappa: f64,
        jn: &[f64],
        node: Option<(f64, f64)>,
        scratch: &mut Scratch,
    ) -> f64 {
        let (s, voc, r_chg, r_dis) = (g.soc[j], g.voc[j], g.r_chg[j], g.r_dis[j]);
        let (mut best, done) = if SIMD {
            block_simd(p, g, j, kappa, self, jn, node)
        } else {
            (f64::INFINITY, 0)
        };
        let Scratch {
            next,
            allowed,
            edge,
            cost,
        } = scratch;
        let (lo_j, hi_j) = (&jn[..jn.len() - 1], &jn[1..]);
        // The portable loop (and any remainder of the vector kernel; the padded
        // blocks leave none): two passes per batch, the battery transition for a batch of candidates (straight-
        // line arithmetic, the resistance chosen by the power's sign), then the
        // interpolation lookups.
        let (power_w, fuel_g) = (&self.power_w[done..], &self.fuel_g[done..]);
        for (pw, fuel) in power_w.chunks(BATCH).zip(fuel_g.chunks(BATCH)) {
            let n = pw.len();
            for ((nx, ok), &pw) in next[..n].iter_mut().zip(allowed[..n].iter_mut()).zip(pw) {
                let r = if pw < 0.0 { r_chg } else { r_dis };
                let (_, s1, a) = p.battery.transition_unchecked(s, voc, r, pw, kappa);
                *nx = s1;
                *ok = a;
            }
            // Lookups without branches: a cell with an infinite end is masked (its
            // arithmetic done on zeros, so no NaN arises) and settled afterwards
            // by `interp_edge`, rarely needed.
            lookups(
                g,
                lo_j,
                hi_j,
                &next[..n],
                &allowed[..n],
                fuel,
                &mut edge[..n],
                &mut cost[..n],
            );
            for l in 0..n {
                if edge[l] {
                    // A cell with an infinite end: `interp` settles it.
                    cost[l] = fuel[l] + g.interp(jn, next[l], node);
                }
                // NaN-free by construction (finite fuel plus a finite or +∞
                // cost-to-go; +∞ never meets −∞), so `<` picks the minimum
                // `total_cmp` would, without its integer detour in this loop.
                debug_assert!(!cost[l].is_nan());
                if cost[l] < best {
                    best = cost[l];
                }
            }
        }
        best
    }

    /// Whether the run's lowest-power candidate meets the limits that bind at low
    /// power (charge current, upper SoC) from grid point `j`; then so does every
    /// candidate of the run, as current and next SoC are monotone in power.
    #[inline(always)]
    fn low_side_free(&self, p: &Problem, g: &Grid, j: usize, kappa: f64) -> bool {
        let Some(&pw) = self.power_w.first() else {
            return true;
        };
        let r = if pw >= 0.0 { g.r_dis[j] } else { g.r_chg[j] };
        let (i, s1, _) = p
            .battery
            .transition_unchecked(g.soc[j], g.voc[j], r, pw, kappa);
        -i <= p.battery.current_max_charge_a && s1 <= p.soc.max
    }
}

/// A step's candidates, all and Pareto, padded for the inner loop.
fn fill_padded(padded: &mut [Padded; 2], st: &SolverStep) {
    padded[0].fill(&st.fuel_g, &st.power_w, st.n_off);
    let pa = &st.pareto;
    padded[1].fill(&pa.fuel_g, &pa.power_w, pa.n_off);
}

/// Whether `J` (one engine state) never rises with SoC, the boundary node
/// included. Then a candidate with more power and no less fuel than another can
/// never be strictly better (it lands at a lower SoC), which is what makes the
/// Pareto pruning exact; the DP checks this at every stage and prunes only then.
fn non_increasing(jn: &[f64], node: Option<(f64, f64)>) -> bool {
    let first_finite = jn.iter().position(|v| *v < f64::INFINITY);
    let grid_ok = jn.windows(2).all(|w| w[1] <= w[0]);
    let node_ok = match (node, first_finite) {
        (Some((_, bc)), Some(i)) => bc >= jn[i],
        _ => true,
    };
    grid_ok && node_ok
}

/// The boundary at stage k from the one at k+1: the candidate that reaches
/// `b_{k+1}` from the lowest SoC.
fn boundary_step(p: &Problem, k: usize, next: Boundary, engine_state: bool) -> Option<Boundary> {
    let st = &p.steps[k];
    let kappa = p.battery.soc_per_amp(st.dt_s);
    let mut found: Option<(f64, usize)> = None;
    // Within an engine block the candidates ascend in power, and the SoC from
    // which a candidate lands on b_{k+1} rises with its power: the first one that
    // meets the limits is the block's best (equal powers tie, least fuel wins).
    for block in [0..st.n_off, st.n_off..st.len()] {
        let mut hit: Option<f64> = None;
        for c in block {
            let pw = st.power_w[c];
            if hit.is_some_and(|h| pw > h) {
                break;
            }
            let mut s = next.soc;
            let mut ok = true;
            for _ in 0..BOUNDARY_ITERATIONS {
                let (voc, r) = p.battery.voc_r(s, pw);
                match current_a(voc, r, pw) {
                    Some(i) => {
                        let s_new = next.soc + i * kappa;
                        let done = s_new.total_cmp(&s) == Ordering::Equal;
                        s = s_new;
                        if done {
                            break;
                        }
                    }
                    None => {
                        ok = false;
                        break;
                    }
                }
            }
            if !ok || s > p.soc.max {
                continue;
            }
            // The current limits at the boundary SoC itself.
            let (voc, r) = p.battery.voc_r(s, pw);
            match current_a(voc, r, pw) {
                Some(i)
                    if i <= p.battery.current_max_discharge_a
                        && -i <= p.battery.current_max_charge_a => {}
                _ => continue,
            }
            hit = Some(pw);
            let better = match found {
                None => true,
                Some((bs, bc)) => {
                    s.total_cmp(&bs)
                        .then(st.fuel_g[c].total_cmp(&st.fuel_g[bc]))
                        == Ordering::Less
                }
            };
            if better {
                found = Some((s, c));
            }
        }
    }
    let (soc, c) = found?;
    if soc < p.soc.min {
        return None;
    }
    let on = st.engine_on(c);
    let next_state = usize::from(on && engine_state);
    let start = if engine_state {
        p.engine_start_fuel_g
    } else {
        0.0
    };
    let cost = [
        st.fuel_g[c] + if on { start } else { 0.0 } + next.cost[next_state],
        st.fuel_g[c] + next.cost[next_state],
    ];
    Some(Boundary { soc, cost })
}

/// The lookup half of the inner loop: for each candidate with next SoC `next[l]`,
/// `cost[l] = fuel[l] + J(next[l])` when the cell's ends are finite, `+∞` when the
/// battery rejects it; `edge[l]` marks an allowed candidate whose cell has an
/// infinite end (settled by [`Grid::interp_edge`]). No branches, no NaN: a masked
/// cell's arithmetic runs on zeros. `lo[i] = J[i]`, `hi[i] = J[i+1]`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn lookups(
    g: &Grid,
    lo: &[f64],
    hi: &[f64],
    next: &[f64],
    allowed: &[bool],
    fuel: &[f64],
    edge: &mut [bool],
    cost: &mut [f64],
) {
    let last = lo.len() - 1;
    for l in 0..fuel.len() {
        let x = (next[l] - g.min) * g.inv_step;
        let i = (x.max(0.0) as usize).min(last);
        let w = (x - i as f64).clamp(0.0, 1.0);
        let (a, b) = (lo[i], hi[i]);
        let finite = (a < f64::INFINITY) & (b < f64::INFINITY);
        let (a0, b0) = if finite { (a, b) } else { (0.0, 0.0) };
        let v = a0 + w * (b0 - a0);
        edge[l] = allowed[l] & !finite;
        cost[l] = if allowed[l] & finite {
            fuel[l] + v
        } else {
            f64::INFINITY
        };
    }
}

/// The whole of [`Run::best`] for whole vectors of eight candidates with AVX-512:
/// the battery transition, the lookups and the minimum in registers. Returns the
/// least cost and how many candidates it did (a multiple of 8; the portable loop
/// does the rest). Every operation is the portable one lane-wise, in the same
/// order (no fused multiply-add; truncating conversion; `x ≥ −c` for `−x ≤ c`,
/// the same for every non-NaN `x`), and the minimum of NaN-free values does not
/// depend on their order, so the result is the same bits (tested).
#[inline(always)]
fn block_simd(
    p: &Problem,
    g: &Grid,
    j: usize,
    kappa: f64,
    run: &Run,
    jn: &[f64],
    node: Option<(f64, f64)>,
) -> (f64, usize) {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: called only with SIMD = true, i.e. from `Stage::fill_avx512`,
        // which runs only when `simd_available()` found AVX-512F/DQ on this CPU.
        debug_assert!(simd_available());
        #[allow(unsafe_code)]
        unsafe {
            block_avx512(p, g, j, kappa, run, jn, node)
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (p, g, j, kappa, run, jn, node);
        (f64::INFINITY, 0)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
#[allow(unsafe_code)]
unsafe fn block_avx512(
    p: &Problem,
    g: &Grid,
    j: usize,
    kappa: f64,
    run: &Run,
    jn: &[f64],
    node: Option<(f64, f64)>,
) -> (f64, usize) {
    use std::arch::x86_64::*;
    let b = &p.battery;
    let n = run.power_w.len().min(run.fuel_g.len());
    let last = jn.len() - 2;
    let (lo, hi) = (&jn[..=last], &jn[1..]);
    let set = |v: f64| _mm512_set1_pd(v);
    let voc_v = g.voc[j];
    let (soc, voc, vv) = (set(g.soc[j]), set(voc_v), set(voc_v * voc_v));
    let (r_chg, r_dis, k) = (set(g.r_chg[j]), set(g.r_dis[j]), set(kappa));
    let (i_dis, i_chg) = (set(b.current_max_discharge_a), set(-b.current_max_charge_a));
    let (s_min, s_max) = (set(b.soc_min), set(b.soc_max));
    let (vmin, vinv) = (set(g.min), set(g.inv_step));
    let (zero, one, two, four, inf) = (
        _mm512_setzero_pd(),
        set(1.0),
        set(2.0),
        set(4.0),
        set(f64::INFINITY),
    );
    let vlast = _mm512_set1_epi64(last as i64);
    let mut least = inf;
    let mut edge_best = f64::INFINITY;
    let mut l = 0;
    while l + 8 <= n {
        // SAFETY: l + 8 ≤ n bounds the loads; the gather indices are clamped to
        // `last`, inside both `lo` and `hi`.
        let (pw, f) = unsafe {
            (
                _mm512_loadu_pd(run.power_w.as_ptr().add(l)),
                _mm512_loadu_pd(run.fuel_g.as_ptr().add(l)),
            )
        };
        // The battery transition (`Battery::transition_unchecked`).
        let charging = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(pw, zero);
        let r = _mm512_mask_blend_pd(charging, r_dis, r_chg);
        let disc = _mm512_sub_pd(vv, _mm512_mul_pd(_mm512_mul_pd(four, r), pw));
        let root = _mm512_sqrt_pd(_mm512_max_pd(disc, zero));
        let i = _mm512_div_pd(_mm512_mul_pd(two, pw), _mm512_add_pd(voc, root));
        let s1 = _mm512_sub_pd(soc, _mm512_mul_pd(i, k));
        let ok = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(disc, zero)
            & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(i, i_dis)
            & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(i, i_chg)
            & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(s1, s_min)
            & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(s1, s_max);
        // The lookups (`lookups`).
        let x = _mm512_mul_pd(_mm512_sub_pd(s1, vmin), vinv);
        let cell = _mm512_min_epu64(_mm512_cvttpd_epu64(_mm512_max_pd(x, zero)), vlast);
        let w = _mm512_min_pd(
            _mm512_max_pd(_mm512_sub_pd(x, _mm512_cvtepu64_pd(cell)), zero),
            one,
        );
        let (a, bb) = unsafe {
            (
                _mm512_i64gather_pd::<8>(cell, lo.as_ptr()),
                _mm512_i64gather_pd::<8>(cell, hi.as_ptr()),
            )
        };
        let finite =
            _mm512_cmp_pd_mask::<_CMP_LT_OQ>(a, inf) & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(bb, inf);
        let (a0, b0) = (
            _mm512_maskz_mov_pd(finite, a),
            _mm512_maskz_mov_pd(finite, bb),
        );
        let v = _mm512_add_pd(a0, _mm512_mul_pd(w, _mm512_sub_pd(b0, a0)));
        least = _mm512_min_pd(
            least,
            _mm512_mask_blend_pd(ok & finite, inf, _mm512_add_pd(f, v)),
        );
        let edges = ok & !finite;
        if edges != 0 {
            // A cell with an infinite end: settled by `interp_edge` (rare).
            let mut next = [0.0; 8];
            // SAFETY: `next` holds eight f64.
            unsafe { _mm512_storeu_pd(next.as_mut_ptr(), s1) };
            for (t, &s1) in next.iter().enumerate() {
                if (edges >> t) & 1 == 1 {
                    let cost = run.fuel_g[l + t] + g.interp(jn, s1, node);
                    if cost < edge_best {
                        edge_best = cost;
                    }
                }
            }
        }
        l += 8;
    }
    let best = _mm512_reduce_min_pd(least);
    (if edge_best < best { edge_best } else { best }, l)
}

/// One backward stage's inputs, shared by the tasks that fill its grid points.
struct Stage<'a> {
    p: &'a Problem,
    g: &'a Grid,
    kappa: f64,
    full: [Run<'a>; 2],
    pareto: [Run<'a>; 2],
    prune: bool,
    jn: [&'a [f64]; 2],
    nodes: [Option<(f64, f64)>; 2],
    start_fuel: f64,
}

impl Stage<'_> {
    /// Least cost of engine block `b` from grid point `j`, over its Pareto
    /// candidates when `pareto` (see [`Run::low_side_free`]).
    #[inline(always)]
    fn block<const SIMD: bool>(
        &self,
        b: usize,
        j: usize,
        pareto: bool,
        scratch: &mut Scratch,
    ) -> f64 {
        let run = if pareto {
            &self.pareto[b]
        } else {
            &self.full[b]
        };
        run.best::<SIMD>(
            self.p,
            self.g,
            j,
            self.kappa,
            self.jn[b],
            self.nodes[b],
            scratch,
        )
    }

    /// `J_k` at grid points `j0..j0 + off.len()`, engine off (and on, with two
    /// states).
    #[inline(always)]
    fn fill<const SIMD: bool>(&self, j0: usize, off: &mut [f64], on: Option<&mut [f64]>) {
        let scratch = &mut Scratch::new();
        // Where each block may use its Pareto candidates, for the whole chunk in
        // one straight loop (it vectorises) rather than point by point.
        let mut pareto = [[false; CHUNK]; 2];
        let len = off.len().min(CHUNK);
        if self.prune {
            for (b, flags) in pareto.iter_mut().enumerate() {
                for (l, f) in flags[..len].iter_mut().enumerate() {
                    *f = self.full[b].low_side_free(self.p, self.g, j0 + l, self.kappa);
                }
            }
        }
        match on {
            Some(on) => {
                for (l, (a, b)) in off.iter_mut().zip(on.iter_mut()).enumerate() {
                    let (c_off, c_on) = (
                        self.block::<SIMD>(0, j0 + l, pareto[0][l], scratch),
                        self.block::<SIMD>(1, j0 + l, pareto[1][l], scratch),
                    );
                    *a = min(c_on + self.start_fuel, c_off);
                    *b = min(c_on, c_off);
                }
            }
            None => {
                for (l, a) in off.iter_mut().enumerate() {
                    *a = min(
                        self.block::<SIMD>(0, j0 + l, pareto[0][l], scratch),
                        self.block::<SIMD>(1, j0 + l, pareto[1][l], scratch),
                    );
                }
            }
        }
    }

    /// The fill compiled for AVX-512, with [`block_avx512`] as the inner loop
    /// (the same operations lane for lane as the portable build, so the same
    /// bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx512bw,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    fn fill_avx512(&self, j0: usize, off: &mut [f64], on: Option<&mut [f64]>) {
        self.fill::<true>(j0, off, on)
    }

    fn run(&self, simd: bool, j0: usize, off: &mut [f64], on: Option<&mut [f64]>) {
        #[cfg(target_arch = "x86_64")]
        if simd {
            // SAFETY: `simd` is true only when `simd_available()` detected every
            // feature `fill_avx512` is compiled for on this CPU.
            #[allow(unsafe_code)]
            unsafe {
                self.fill_avx512(j0, off, on)
            };
            return;
        }
        let _ = simd;
        self.fill::<false>(j0, off, on)
    }
}

/// Whether this CPU runs [`Stage::fill_avx512`].
fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("bmi1")
            && std::arch::is_x86_feature_detected!("bmi2")
            && std::arch::is_x86_feature_detected!("lzcnt")
            && std::arch::is_x86_feature_detected!("popcnt")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Solves the problem. `progress(done)` is called after each backward stage.
/// The SoC step is checked and the memory estimated first: a step out of range
/// or an allocation above `settings.max_memory_bytes` is an error, never an abort.
pub fn solve(
    p: &Problem,
    settings: &DpSettings,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<DpSolution, DpError> {
    check(p, settings)?;
    // On a worker thread of the pool: each stage's parallel loop then forks and
    // joins among the workers. Called from outside the pool (the command line's
    // main thread), every stage would otherwise hand its work to the pool and
    // block until woken, two thread wake-ups per stage.
    Ok(rayon::scope(|_| solve_in_pool(p, settings, progress)))
}

/// The checks [`solve`] makes before it allocates: the SoC step's range and the
/// memory estimate against `settings.max_memory_bytes`.
pub fn check(p: &Problem, settings: &DpSettings) -> Result<(), DpError> {
    crate::limits::check_soc_step("the SoC step", settings.soc_step, p.soc.min, p.soc.max)?;
    crate::limits::check_memory(
        format!(
            "the DP on `{}` ({} steps at SoC step {})",
            p.cycle,
            p.steps.len(),
            settings.soc_step
        ),
        memory_estimate(p, settings),
        settings.max_memory_bytes,
        "use a coarser --soc-step (memory scales with 1/step) or a shorter cycle",
    )?;
    Ok(())
}

fn solve_in_pool(
    p: &Problem,
    settings: &DpSettings,
    progress: &(dyn Fn(usize) + Sync),
) -> DpSolution {
    let n = p.steps.len();
    let g = Grid::new(p, settings.soc_step);
    let m = g.m;
    let states = if settings.engine_state { 2 } else { 1 };
    let start_fuel = if settings.engine_state {
        p.engine_start_fuel_g
    } else {
        0.0
    };
    let evaluations: u64 = p.steps.iter().map(|s| (m * states * s.len()) as u64).sum();

    let t0 = Instant::now();
    // Cost-to-go per stage in f32: [k][state][j].
    let mut history = vec![0f32; (n + 1) * states * m];
    let mut boundaries: Vec<Option<Boundary>> = vec![None; n + 1];
    let mut jn: Vec<f64> = g
        .soc
        .iter()
        .map(|&s| {
            if s >= p.soc.final_min {
                0.0
            } else {
                f64::INFINITY
            }
        })
        .collect();
    if states == 2 {
        jn.extend_from_within(..m);
    }
    boundaries[n] = Some(Boundary {
        soc: p.soc.final_min,
        cost: [0.0, 0.0],
    });
    let store = |history: &mut [f32], k: usize, j: &[f64]| {
        for (h, &v) in history[k * states * m..(k + 1) * states * m]
            .iter_mut()
            .zip(j)
        {
            *h = v as f32;
        }
    };
    let mut jc = vec![0f64; states * m];
    let mut pruned_stages = 0usize;
    let simd = settings.simd && simd_available();
    // This stage's candidates and the next one's: the next stage is padded while
    // this one is solved.
    let mut padded = [Padded::default(), Padded::default()];
    let mut padded_next = [Padded::default(), Padded::default()];
    if let Some(st) = p.steps.last() {
        fill_padded(&mut padded, st);
    }
    for k in (0..n).rev() {
        let st = &p.steps[k];
        let kappa = p.battery.soc_per_amp(st.dt_s);
        let bn = boundaries[k + 1];
        let (jn_off, jn_on) = if states == 2 {
            jn.split_at(m)
        } else {
            (&jn[..], &jn[..])
        };
        let jn_of = [jn_off, jn_on];
        let nodes = [Boundary::node(bn, 0), Boundary::node(bn, states - 1)];
        let prune =
            settings.prune && non_increasing(jn_off, nodes[0]) && non_increasing(jn_on, nodes[1]);
        pruned_stages += usize::from(prune);
        let stage = Stage {
            p,
            g: &g,
            kappa,
            full: padded[0].runs(),
            pareto: padded[1].runs(),
            prune,
            jn: jn_of,
            nodes,
            start_fuel,
        };
        let (jc_off, jc_on) = jc.split_at_mut(m);
        // The stage's serial work (its boundary node, J_{k+1} into the history,
        // the next stage's candidates) runs beside its grid points rather than
        // between stages, where the other threads would wait for it.
        let ((), bk) = rayon::join(
            || {
                if states == 2 {
                    jc_off
                        .par_chunks_mut(CHUNK)
                        .zip(jc_on.par_chunks_mut(CHUNK))
                        .enumerate()
                        .with_max_len(1)
                        .for_each(|(ci, (o_off, o_on))| {
                            stage.run(simd, ci * CHUNK, o_off, Some(o_on));
                        });
                } else {
                    jc_off
                        .par_chunks_mut(CHUNK)
                        .enumerate()
                        .with_max_len(1)
                        .for_each(|(ci, o)| stage.run(simd, ci * CHUNK, o, None));
                }
            },
            || {
                store(&mut history, k + 1, &jn);
                if k > 0 {
                    fill_padded(&mut padded_next, &p.steps[k - 1]);
                }
                bn.and_then(|b| boundary_step(p, k, b, settings.engine_state))
            },
        );
        boundaries[k] = bk;
        std::mem::swap(&mut jn, &mut jc);
        std::mem::swap(&mut padded, &mut padded_next);
        progress(n - k);
    }
    store(&mut history, 0, &jn);
    let backward_s = t0.elapsed().as_secs_f64();

    // Forward pass from the true initial state.
    let t1 = Instant::now();
    let stage =
        |k: usize, state: usize| &history[(k * states + state) * m..(k * states + state + 1) * m];
    let cost_to_go_g = g.interp(stage(0, 0), p.soc.init, Boundary::node(boundaries[0], 0));
    let mut sol = DpSolution {
        status: DpStatus::Optimal,
        soc_step: settings.soc_step,
        soc_points: m,
        engine_states: states,
        evaluations,
        backward_s,
        forward_s: 0.0,
        state_bytes: std::mem::size_of::<f32>(),
        pruned_stages,
        simd,
        cost_to_go_g,
        path: Vec::with_capacity(n),
        soc: vec![p.soc.init],
        engine_on: Vec::with_capacity(n),
        lambda: Vec::with_capacity(n + 1),
        s: Vec::with_capacity(n + 1),
        fuel_g: 0.0,
    };
    if cost_to_go_g == f64::INFINITY {
        let reach = max_reachable_final_soc(p);
        sol.status = DpStatus::Infeasible {
            step: n,
            time_s: p.steps[n - 1].t_s + p.steps[n - 1].dt_s,
            reason: match reach {
                Some(r) if r < p.soc.final_min => format!(
                    "the final SoC target {:.3} cannot be reached: from SoC_init {:.3} the most charging controls end at {r:.4}",
                    p.soc.final_min, p.soc.init
                ),
                _ => "no control sequence keeps the battery within its limits over the whole cycle".to_string(),
            },
        };
        sol.forward_s = t1.elapsed().as_secs_f64();
        return sol;
    }
    let (mut s, mut on_prev) = (p.soc.init, false);
    for k in 0..n {
        let st = &p.steps[k];
        let state = usize::from(on_prev && states == 2);
        let lam = g.slope(stage(k, state), s, Boundary::node(boundaries[k], state));
        sol.lambda.push(lam);
        sol.s.push(lam.map(|l| {
            // 0 − λ, not −λ: no negative zero in the output.
            (0.0 - l) * p.fuel_lhv_j_per_g
                / (3600.0 * p.battery.capacity_ah * p.battery.voc.eval(s))
        }));
        let mut best: Option<(f64, usize, f64)> = None;
        for c in 0..st.len() {
            let Ok(b) = p.battery.step(s, st.power_w[c], st.dt_s) else {
                continue;
            };
            let on = st.engine_on(c);
            let next_state = usize::from(on && states == 2);
            let start = if on && !on_prev { start_fuel } else { 0.0 };
            let cost = st.fuel_g[c]
                + start
                + g.interp(
                    stage(k + 1, next_state),
                    b.soc_next,
                    Boundary::node(boundaries[k + 1], next_state),
                );
            if cost < f64::INFINITY
                && best.is_none_or(|(bc, _, _)| cost.total_cmp(&bc) == Ordering::Less)
            {
                best = Some((cost, c, b.soc_next));
            }
        }
        let Some((_, c, s_next)) = best else {
            sol.status = DpStatus::Infeasible {
                step: k,
                time_s: st.t_s,
                reason: format!("the forward pass found no feasible control at SoC {s:.4} (grid too coarse near a limit?)"),
            };
            break;
        };
        let on = st.engine_on(c);
        sol.fuel_g += st.fuel_g[c]
            + if on && !on_prev {
                p.engine_start_fuel_g
            } else {
                0.0
            };
        sol.path.push(usize::from(st.index[c]));
        sol.engine_on.push(on);
        sol.soc.push(s_next);
        s = s_next;
        on_prev = on;
    }
    sol.forward_s = t1.elapsed().as_secs_f64();
    sol
}

#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if a.total_cmp(&b) == Ordering::Less {
        a
    } else {
        b
    }
}

/// Final SoC of the most-charging feasible control at every step from SoC_init,
/// or `None` if even that path breaks a limit.
fn max_reachable_final_soc(p: &Problem) -> Option<f64> {
    let mut s = p.soc.init;
    for st in &p.steps {
        let next = (0..st.len())
            .filter_map(|c| p.battery.step(s, st.power_w[c], st.dt_s).ok())
            .map(|b| b.soc_next)
            .max_by(f64::total_cmp)?;
        s = next;
    }
    Some(s)
}

/// The metrics of a DP path, from the problem's data alone (so that they exist
/// for an imported problem too): the path is replayed with the battery step.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PathMetrics {
    /// Distance \[km\].
    pub distance_km: f64,
    /// Fuel including start fuel \[g\].
    pub fuel_g: f64,
    /// Final SoC.
    pub soc_final: f64,
    /// `∫ R·i² dt` \[kJ\].
    pub battery_loss_kj: f64,
    /// `∫ |i| dt / 3600` \[Ah\].
    pub ah_throughput: f64,
    /// Engine starts.
    pub engine_starts: usize,
    /// Share of the distance with the engine off.
    pub ev_share: f64,
}

impl DpSolution {
    /// Replays the path on the problem and sums the metrics; `None` when the path
    /// is not one of this problem's (a step's candidate is not in its table).
    pub fn metrics(&self, p: &Problem) -> Option<PathMetrics> {
        let (mut fuel, mut loss, mut ah, mut dist, mut ev) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let mut starts = 0;
        let mut on_prev = false;
        for (k, &c) in self.path.iter().enumerate() {
            let st = p.steps.get(k)?;
            // Path entries are original candidate indices; find the solver position.
            let pos = st.index.iter().position(|&i| usize::from(i) == c)?;
            let on = st.engine_on(pos);
            if let Ok(b) = p.battery.step(self.soc[k], st.power_w[pos], st.dt_s) {
                loss += b.loss_w * st.dt_s;
                ah += b.current_a.abs() * st.dt_s / 3600.0;
            }
            let start = on && !on_prev;
            starts += usize::from(start);
            fuel += st.fuel_g[pos] + if start { p.engine_start_fuel_g } else { 0.0 };
            dist += st.distance_m;
            if !on {
                ev += st.distance_m;
            }
            on_prev = on;
        }
        Some(PathMetrics {
            distance_km: dist / 1e3,
            fuel_g: fuel,
            soc_final: self.soc.last().copied().unwrap_or(p.soc.init),
            battery_loss_kj: loss / 1e3,
            ah_throughput: ah,
            engine_starts: starts,
            ev_share: if dist > 0.0 { ev / dist } else { 0.0 },
        })
    }
}
