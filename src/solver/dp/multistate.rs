//! The n-state DP: SoC (the fast axis, with its boundary line, as the
//! one-state DP) × slow states on a grid of their own (the engine's
//! temperature today; a battery temperature would be one more [`Axis`] of
//! its [`SlowStates`], not a new solver) × the engine's on/off state.
//!
//! Per stage `k`, slow node `x_i`, engine state `e` and SoC point `s_j`:
//!
//! ```text
//! J_k(x_i, e, s_j) = min_c [ f_c / d_k(x_i) + start(e, c)
//!                            + J_{k+1}(x'(x_i, c), e'(c), s'(s_j, c)) ]
//! ```
//!
//! with `d_k(x)` the divisor of every candidate's fuel in slow state `x`
//! (the thermal coefficient `c(T) ≤ 1`: a cold engine burns more), `x'` the
//! slow dynamics of the candidate, `s'` the battery step (every limit checked,
//! as everywhere) and `J_{k+1}` read multilinearly between the slow nodes and
//! linearly in SoC (the boundary node where the final constraint's edge lies
//! in a cell). Feasibility is a matter of SoC alone (the battery's limits and
//! the final SoC; no constraint on a slow state), so the edge of the feasible
//! set — the boundary line — is the one-state DP's at every slow node; only
//! its cost differs per node.
//!
//! A slow value beyond its axis counts as the axis's end in the backward pass
//! (its grid is chosen to hold what the dynamics reach, [`Axis`]); the
//! forward pass carries the true slow state, and the path is replayed through
//! the simulator, so the reported fuel is that of a real control sequence
//! whatever the grid.
//!
//! A weighted objective (battery weights) adds each candidate's battery term
//! at each grid point, as the one-state DP does.
//!
//! Each slow node's rows are computed by one task in a fixed order: the bits
//! do not depend on the number of threads. The loop is the portable one (the
//! one-state DP's vector kernel is for one row per stage).

use std::time::Instant;

use rayon::prelude::*;

use super::super::problem::Problem;
use super::grid::{boundary_candidate, min, Grid, Values};
use super::{DpError, DpSettings, DpSolution, DpStatus, Kernel};

/// One axis of the slow states' grid: its name, unit and nodes (ascending).
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// What the axis is (`engine_temp`).
    pub name: &'static str,
    /// Its unit (`K`).
    pub unit: &'static str,
    /// The nodes, ascending.
    pub nodes: Vec<f64>,
}

impl Axis {
    /// Nodes from `lo` to `hi` at most `step` apart (both ends nodes).
    pub fn uniform(name: &'static str, unit: &'static str, lo: f64, hi: f64, step: f64) -> Self {
        let cells = ((hi - lo) / step).ceil().max(1.0) as usize;
        let h = (hi - lo) / cells as f64;
        let nodes = (0..=cells)
            .map(|i| if i == cells { hi } else { lo + i as f64 * h })
            .collect();
        Axis { name, unit, nodes }
    }

    /// The cell and the weight of its upper node for value `x`, clamped to
    /// the axis (a value beyond an end counts as that end).
    fn locate(&self, x: f64) -> (usize, f64) {
        let n = self.nodes.len();
        if n == 1 || x <= self.nodes[0] {
            return (0, 0.0);
        }
        if x >= self.nodes[n - 1] {
            return (n - 2, 1.0);
        }
        let i = self.nodes.partition_point(|&v| v <= x) - 1;
        let i = i.min(n - 2);
        let w = (x - self.nodes[i]) / (self.nodes[i + 1] - self.nodes[i]);
        (i, w.clamp(0.0, 1.0))
    }
}

/// The slow states of the n-state DP and their dynamics.
pub trait SlowStates: Sync {
    /// The grid's axes (at least one).
    fn axes(&self) -> &[Axis];
    /// The slow state at stage 0.
    fn start(&self) -> Vec<f64>;
    /// What every candidate's fuel at stage `k` is divided by in slow state
    /// `x` (in `(0, 1]`: the fuel only rises).
    fn fuel_divisor(&self, k: usize, x: &[f64]) -> f64;
    /// The slow state of stage `k + 1` after candidate `c` (solver order) of
    /// stage `k` from `x`, into `out`.
    fn next(&self, k: usize, x: &[f64], c: usize, out: &mut [f64]);
}

/// The first stage and divisor > 1 of `slow` at a grid node or along the
/// path `path_divisors` (the n-state bound's assumption: the warm map's fuel
/// is the least any slow state gives, docs/multistate-dp.md), if any.
pub(super) fn divisor_above_one(
    slow: &dyn SlowStates,
    stages: usize,
    path_divisors: &[f64],
) -> Option<(usize, f64)> {
    // Also catches NaN: a divisor that is not in (0, 1].
    let bad = |d: f64| !(d > 0.0 && d <= 1.0);
    if let Some((k, &d)) = path_divisors.iter().enumerate().find(|(_, &d)| bad(d)) {
        return Some((k, d));
    }
    let sg = SlowGrid::new(slow.axes());
    let mut x = vec![0.0; sg.axes.len()];
    for k in 0..stages {
        for i in 0..sg.nodes {
            sg.values(i, &mut x);
            let d = slow.fuel_divisor(k, &x);
            if bad(d) {
                return Some((k, d));
            }
        }
    }
    None
}

/// The slow grid: axes, strides of the flat node index, every node's values.
struct SlowGrid {
    axes: Vec<Axis>,
    strides: Vec<usize>,
    nodes: usize,
}

impl SlowGrid {
    fn new(axes: &[Axis]) -> Self {
        let mut strides = vec![1; axes.len()];
        for a in (0..axes.len().saturating_sub(1)).rev() {
            strides[a] = strides[a + 1] * axes[a + 1].nodes.len();
        }
        SlowGrid {
            nodes: axes.iter().map(|a| a.nodes.len()).product(),
            axes: axes.to_vec(),
            strides,
        }
    }

    /// The values of flat node `i`.
    fn values(&self, i: usize, out: &mut [f64]) {
        for (a, axis) in self.axes.iter().enumerate() {
            out[a] = axis.nodes[(i / self.strides[a]) % axis.nodes.len()];
        }
    }

    /// The corners around `x` with a weight > 0: flat node and weight
    /// (multilinear), into `out`.
    fn corners(&self, x: &[f64], out: &mut Vec<(usize, f64)>) {
        out.clear();
        out.push((0, 1.0));
        for (a, axis) in self.axes.iter().enumerate() {
            let (i, w) = axis.locate(x[a]);
            let len = out.len();
            for q in 0..len {
                let (base, weight) = out[q];
                out[q] = (base + i * self.strides[a], weight * (1.0 - w));
                if axis.nodes.len() > 1 {
                    out.push((base + (i + 1) * self.strides[a], weight * w));
                }
            }
            out.retain(|&(_, w)| w > 0.0);
        }
    }
}

/// A blended row's two values around cell `i` (all a SoC interpolation reads).
struct Cell {
    i: usize,
    a: f64,
    b: f64,
}

impl Values for Cell {
    fn at(&self, j: usize) -> f64 {
        if j == self.i {
            self.a
        } else {
            self.b
        }
    }
}

/// The boundary node of a stage: its SoC (the same at every slow node) and its
/// cost per slow node and engine state.
#[derive(Debug, Clone)]
struct SlowBoundary {
    soc: f64,
    cost: Vec<[f64; 2]>,
}

/// What the backward pass leaves for the forward pass (and for Python).
pub(super) struct MultiBackward {
    grid: Grid,
    slow: SlowGrid,
    states: usize,
    /// `[stage][slow node][engine state][SoC point]` in f32.
    history: Vec<f32>,
    boundaries: Vec<Option<SlowBoundary>>,
    evaluations: u64,
    backward_s: f64,
    start_fuel: f64,
}

impl MultiBackward {
    fn row(&self, k: usize, node: usize, state: usize) -> &[f32] {
        let m = self.grid.m;
        let at = ((k * self.slow.nodes + node) * self.states + state) * m;
        &self.history[at..at + m]
    }

    /// `J_k` at slow corners `corners`, engine state `state`, SoC `s`: the
    /// corners' rows blended, then read in SoC (as the backward pass reads).
    fn value(&self, k: usize, corners: &[(usize, f64)], state: usize, s: f64) -> f64 {
        let (i, w) = self.grid.locate(s);
        let (mut a, mut b, mut bc) = (0.0, 0.0, 0.0);
        for &(node, cw) in corners {
            let row = self.row(k, node, state);
            a += cw * f64::from(row[i]);
            b += cw * f64::from(row[i + 1]);
            if let Some(bn) = &self.boundaries[k] {
                bc += cw * bn.cost[node][state];
            }
        }
        let bnode = self.boundaries[k].as_ref().map(|bn| (bn.soc, bc));
        self.grid.interp_at(&Cell { i, a, b }, i, w, s, bnode)
    }

    /// The history as `[stage, engine state, slow axes…, SoC]` (`n` steps).
    pub(super) fn into_cost_to_go(self, n: usize) -> super::SlowCostToGo {
        let mut shape = vec![n + 1];
        shape.extend(self.slow.axes.iter().map(|a| a.nodes.len()));
        shape.extend([self.states, self.grid.m]);
        let dims = shape.len();
        let stored = ndarray::ArrayD::from_shape_vec(shape, self.history)
            .expect("the history holds (N+1) × slow nodes × states × SoC points values");
        // Stored slow-major (each slow node's rows together); handed over with
        // the engine state second, as the one-state cost-to-go has it.
        let mut order: Vec<usize> = vec![0, dims - 2];
        order.extend(1..dims - 2);
        order.push(dims - 1);
        let values = stored
            .permuted_axes(order)
            .as_standard_layout()
            .into_owned();
        super::SlowCostToGo {
            soc: self.grid.soc,
            axes: self.slow.axes,
            values,
        }
    }

    /// `∂J_k/∂SoC` at the corners, where every corner's is finite.
    fn slope(&self, k: usize, corners: &[(usize, f64)], state: usize, s: f64) -> Option<f64> {
        let mut v = 0.0;
        for &(node, w) in corners {
            let bnode = self.boundaries[k]
                .as_ref()
                .map(|b| (b.soc, b.cost[node][state]));
            v += w * self.grid.slope(self.row(k, node, state), s, bnode)?;
        }
        Some(v)
    }
}

/// Bytes the n-state DP allocates: the f32 history over every stage, slow node,
/// engine state and SoC point, and two f64 stages.
pub fn multistate_memory(p: &Problem, settings: &DpSettings, slow_nodes: usize) -> u64 {
    let m = ((p.soc.max - p.soc.min) / settings.soc_step).floor() + 1.0;
    let states = if settings.engine_state { 2.0 } else { 1.0 };
    let per_stage = slow_nodes as f64 * states * m;
    let n = p.steps.len() as f64;
    let bytes = (n + 1.0) * per_stage * 4.0 + 2.0 * per_stage * 8.0 + n * slow_nodes as f64 * 32.0;
    bytes.min(u64::MAX as f64) as u64
}

/// Solves the problem over SoC × `slow` × engine state (see the module
/// documentation); `progress(done)` after each backward stage. The memory is
/// estimated against `settings.max_memory_bytes` before anything is allocated.
pub(super) fn solve(
    p: &Problem,
    settings: &DpSettings,
    slow: &dyn SlowStates,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<(DpSolution, MultiBackward), DpError> {
    crate::limits::check_soc_step("the SoC step", settings.soc_step, p.soc.min, p.soc.max)?;
    let sg = SlowGrid::new(slow.axes());
    crate::limits::check_memory(
        format!(
            "the DP on `{}` over SoC × {} ({} steps, SoC step {}, {} slow nodes)",
            p.cycle,
            sg.axes
                .iter()
                .map(|a| a.name)
                .collect::<Vec<_>>()
                .join(" × "),
            p.steps.len(),
            settings.soc_step,
            sg.nodes
        ),
        multistate_memory(p, settings, sg.nodes),
        settings.max_memory_bytes,
        "use a coarser --soc-step or --temp-step",
    )?;
    let b = rayon::scope(|_| backward(p, settings, slow, sg, progress));
    let sol = forward(p, settings, slow, &b);
    Ok((sol, b))
}

fn backward(
    p: &Problem,
    settings: &DpSettings,
    slow: &dyn SlowStates,
    sg: SlowGrid,
    progress: &(dyn Fn(usize) + Sync),
) -> MultiBackward {
    let t0 = Instant::now();
    let n = p.steps.len();
    let g = Grid::new(p, settings.soc_step);
    let m = g.m;
    let states = if settings.engine_state { 2 } else { 1 };
    let start_fuel = if settings.engine_state {
        p.engine_start_fuel_g
    } else {
        0.0
    };
    let (nodes, dims) = (sg.nodes, sg.axes.len());
    let row = states * m;
    let mut history = vec![0f32; (n + 1) * nodes * row];
    let terminal = g.terminal(p.soc.final_min);
    let mut jn: Vec<f64> = (0..nodes * states).flat_map(|_| terminal.clone()).collect();
    let mut jc = vec![f64::INFINITY; nodes * row];
    let mut boundaries: Vec<Option<SlowBoundary>> = vec![None; n + 1];
    boundaries[n] = Some(SlowBoundary {
        soc: p.soc.final_min,
        cost: vec![[0.0, 0.0]; nodes],
    });
    let store = |history: &mut [f32], k: usize, j: &[f64]| {
        for (h, &v) in history[k * nodes * row..(k + 1) * nodes * row]
            .iter_mut()
            .zip(j)
        {
            *h = v as f32;
        }
    };
    let mut evaluations = 0u64;
    let node_values: Vec<Vec<f64>> = (0..nodes)
        .map(|i| {
            let mut x = vec![0.0; dims];
            sg.values(i, &mut x);
            x
        })
        .collect();
    for k in (0..n).rev() {
        let st = &p.steps[k];
        let cands = st.len();
        evaluations += (nodes * m * cands * states) as u64;
        // Every candidate's next SoC from every grid point, located on the
        // grid (the same at every slow node): `None` where a limit is broken.
        let gr = &g;
        let weights = &settings.battery;
        let next_soc: Vec<Option<(usize, f64, f64, f64)>> = (0..cands)
            .into_par_iter()
            .with_max_len(1)
            .flat_map_iter(|c| {
                let g = gr;
                g.soc.iter().map(move |&s| {
                    p.battery.step(s, st.power_w[c], st.dt_s).ok().map(|b| {
                        let (cell, w) = g.locate(b.soc_next);
                        // A weighted objective's battery term at this point.
                        let battery = if weights.is_zero() {
                            0.0
                        } else {
                            weights.cost_g(b.loss_w, b.current_a, st.dt_s)
                        };
                        (cell, w, b.soc_next, battery)
                    })
                })
            })
            .collect();
        let bn = boundaries[k + 1].as_ref();
        jc.par_chunks_mut(row)
            .enumerate()
            .with_max_len(1)
            .for_each(|(i, out)| {
                out.fill(f64::INFINITY);
                let x = &node_values[i];
                let div = slow.fuel_divisor(k, x);
                let (mut y, mut corners) = (vec![0.0; dims], Vec::with_capacity(1 << dims));
                // J_{k+1} between the slow corners of a candidate, per next
                // engine state, and its boundary cost (the blend is linear, so
                // a blended row's SoC interpolation is the multilinear one).
                let mut blended = vec![f64::INFINITY; m];
                // The corners and next engine state `blended` was made for
                // (`None` before the first), kept in one buffer.
                let (mut last_corners, mut last_e): (Vec<(usize, f64)>, Option<usize>) =
                    (Vec::with_capacity(1 << dims), None);
                for c in 0..cands {
                    let on = st.engine_on(c);
                    let e_next = usize::from(on && states == 2);
                    let f = st.fuel_g[c] / div;
                    // From the engine off, an engine-on candidate starts it.
                    let start = [if on { start_fuel } else { 0.0 }, 0.0];
                    slow.next(k, x, c, &mut y);
                    sg.corners(&y, &mut corners);
                    // Candidates whose slow state lands on the same corners
                    // (every engine-off one of a step, say) share the blend.
                    if last_e != Some(e_next) || last_corners != corners {
                        blended.fill(0.0);
                        for &(node, w) in &corners {
                            let at = (node * states + e_next) * m;
                            for (b, &v) in blended.iter_mut().zip(&jn[at..at + m]) {
                                *b += w * v;
                            }
                        }
                        last_corners.clone_from(&corners);
                        last_e = Some(e_next);
                    }
                    let bnode = bn.map(|b| {
                        let cost = corners.iter().map(|&(node, w)| w * b.cost[node][e_next]);
                        (b.soc, cost.sum::<f64>())
                    });
                    for (j, at) in next_soc[c * m..(c + 1) * m].iter().enumerate() {
                        let Some((cell, w, s1, battery)) = *at else {
                            continue;
                        };
                        let v = g.interp_at(&blended[..], cell, w, s1, bnode) + battery;
                        if v == f64::INFINITY {
                            continue;
                        }
                        for e in 0..states {
                            let o = &mut out[e * m + j];
                            *o = min(*o, f + start[e] + v);
                        }
                    }
                }
            });
        // The boundary node of stage k: the one-state DP's candidate (the
        // edge is a matter of SoC), its cost at every slow node.
        // Without a boundary at k+1, the lowest grid point where J_{k+1} is
        // finite stands in (as in the one-state DP).
        let lowest = bn
            .is_none()
            .then(|| (0..m).find(|&j| (0..states).any(|e| jn[e * m + j] < f64::INFINITY)))
            .flatten();
        let from = bn.map(|b| b.soc).or(lowest.map(|j| g.soc[j]));
        boundaries[k] = from.and_then(|next| {
            let (soc, c, step_cost) = boundary_candidate(p, k, next, &settings.battery)?;
            // The weighted objective's battery term of the step (0 for fuel alone).
            let battery = step_cost - st.fuel_g[c];
            let on = st.engine_on(c);
            let e_next = usize::from(on && states == 2);
            let (mut y, mut corners) = (vec![0.0; dims], Vec::new());
            let cost = (0..nodes)
                .map(|i| {
                    let x = &node_values[i];
                    slow.next(k, x, c, &mut y);
                    sg.corners(&y, &mut corners);
                    let mut v = 0.0;
                    for &(node, w) in &corners {
                        let at = (node * states + e_next) * m;
                        v += w * match bn {
                            Some(b) => b.cost[node][e_next],
                            // No boundary at k+1: the lowest finite point's value.
                            None => jn[at + lowest.unwrap_or(0)],
                        };
                    }
                    let f = st.fuel_g[c] / slow.fuel_divisor(k, x) + battery + v;
                    [f + if on { start_fuel } else { 0.0 }, f]
                })
                .collect();
            Some(SlowBoundary { soc, cost })
        });
        store(&mut history, k + 1, &jn);
        std::mem::swap(&mut jn, &mut jc);
        progress(n - k);
    }
    store(&mut history, 0, &jn);
    MultiBackward {
        grid: g,
        slow: sg,
        states,
        history,
        boundaries,
        evaluations,
        backward_s: t0.elapsed().as_secs_f64(),
        start_fuel,
    }
}

fn forward(
    p: &Problem,
    settings: &DpSettings,
    slow: &dyn SlowStates,
    b: &MultiBackward,
) -> DpSolution {
    let t1 = Instant::now();
    let (g, states, n) = (&b.grid, b.states, p.steps.len());
    let dims = b.slow.axes.len();
    let mut x = slow.start();
    let mut corners = Vec::with_capacity(1 << dims);
    b.slow.corners(&x, &mut corners);
    let cost_to_go_g = b.value(0, &corners, 0, p.soc.init);
    let mut sol = DpSolution {
        status: DpStatus::Optimal,
        soc_step: settings.soc_step,
        soc_points: g.m,
        engine_states: states,
        evaluations: b.evaluations,
        backward_s: b.backward_s,
        forward_s: 0.0,
        state_bytes: std::mem::size_of::<f32>(),
        pruned_stages: 0,
        kernel: Kernel::Portable,
        cost_to_go_g,
        path: Vec::with_capacity(n),
        soc: vec![p.soc.init],
        engine_on: Vec::with_capacity(n),
        lambda: Vec::with_capacity(n + 1),
        s: Vec::with_capacity(n + 1),
        fuel_g: 0.0,
        cost_to_go: None,
        certificate: None,
        slow_axes: b.slow.axes.clone(),
        slow_cost_to_go: None,
        fuel_divisor: Vec::new(),
    };
    if cost_to_go_g == f64::INFINITY {
        // Feasibility is the one-state problem's: its pass says why.
        let one = super::solve(
            p,
            &DpSettings {
                certify: false,
                ..settings.clone()
            },
            &|_| {},
        );
        sol.status = match one.map(|s| s.status) {
            Ok(DpStatus::Infeasible {
                step,
                time_s,
                reason,
            }) => DpStatus::Infeasible {
                step,
                time_s,
                reason,
            },
            _ => DpStatus::Infeasible {
                step: n,
                time_s: p.steps[n - 1].t_s + p.steps[n - 1].dt_s,
                reason: "no control sequence meets the constraints on this grid (try a finer \
                         --soc-step)"
                    .into(),
            },
        };
        sol.forward_s = t1.elapsed().as_secs_f64();
        return sol;
    }
    let (mut s, mut on_prev) = (p.soc.init, false);
    let mut y = vec![0.0; dims];
    for k in 0..n {
        let st = &p.steps[k];
        let state = usize::from(on_prev && states == 2);
        b.slow.corners(&x, &mut corners);
        let lam = b.slope(k, &corners, state, s);
        sol.lambda.push(lam);
        sol.s.push(lam.map(|l| {
            (0.0 - l) * p.fuel_lhv_j_per_g
                / (3600.0 * p.battery.capacity_ah * p.battery.voc.eval(s))
        }));
        let div = slow.fuel_divisor(k, &x);
        sol.fuel_divisor.push(div);
        let mut best: Option<(f64, usize, f64)> = None;
        for c in 0..st.len() {
            let Ok(step) = p.battery.step(s, st.power_w[c], st.dt_s) else {
                continue;
            };
            let on = st.engine_on(c);
            let next_state = usize::from(on && states == 2);
            let start = if on && !on_prev { b.start_fuel } else { 0.0 };
            slow.next(k, &x, c, &mut y);
            b.slow.corners(&y, &mut corners);
            let battery = if settings.battery.is_zero() {
                0.0
            } else {
                settings
                    .battery
                    .cost_g(step.loss_w, step.current_a, st.dt_s)
            };
            let cost = st.fuel_g[c] / div
                + start
                + battery
                + b.value(k + 1, &corners, next_state, step.soc_next);
            if cost < f64::INFINITY
                && best.is_none_or(|(bc, _, _)| cost.total_cmp(&bc) == std::cmp::Ordering::Less)
            {
                best = Some((cost, c, step.soc_next));
            }
        }
        let Some((_, c, s_next)) = best else {
            sol.status = DpStatus::Infeasible {
                step: k,
                time_s: st.t_s,
                reason: format!(
                    "the forward pass found no feasible control at SoC {s:.4} (grid too coarse \
                     near a limit?)"
                ),
            };
            break;
        };
        let on = st.engine_on(c);
        sol.fuel_g += st.fuel_g[c] / div
            + if on && !on_prev {
                p.engine_start_fuel_g
            } else {
                0.0
            };
        slow.next(k, &x, c, &mut y);
        x.copy_from_slice(&y);
        sol.path.push(usize::from(st.index[c]));
        sol.engine_on.push(on);
        sol.soc.push(s_next);
        s = s_next;
        on_prev = on;
    }
    sol.forward_s = t1.elapsed().as_secs_f64();
    sol
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One slow axis whose divisor is `scale · (0.5 + x/2)` on `x ∈ [0, 1]`.
    struct Toy {
        axes: Vec<Axis>,
        scale: f64,
    }

    impl SlowStates for Toy {
        fn axes(&self) -> &[Axis] {
            &self.axes
        }
        fn start(&self) -> Vec<f64> {
            vec![0.0]
        }
        fn fuel_divisor(&self, _k: usize, x: &[f64]) -> f64 {
            self.scale * (0.5 + 0.5 * x[0])
        }
        fn next(&self, _k: usize, x: &[f64], _c: usize, out: &mut [f64]) {
            out[0] = x[0];
        }
    }

    fn toy(scale: f64) -> Toy {
        Toy {
            axes: vec![Axis::uniform("x", "-", 0.0, 1.0, 0.25)],
            scale,
        }
    }

    #[test]
    fn a_divisor_above_one_at_a_node_or_on_the_path_is_found() {
        assert_eq!(divisor_above_one(&toy(1.0), 3, &[0.5, 0.7, 1.0]), None);
        // The top node divides by 1.1.
        let (k, d) = divisor_above_one(&toy(1.1), 3, &[0.6]).unwrap();
        assert_eq!(k, 0);
        assert!((d - 1.1).abs() < 1e-12);
        // On the path only (a slow value beyond the grid), and NaN.
        assert_eq!(divisor_above_one(&toy(1.0), 3, &[0.5, 1.2]), Some((1, 1.2)));
        assert!(divisor_above_one(&toy(1.0), 3, &[f64::NAN]).is_some());
    }
}
