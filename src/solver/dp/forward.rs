//! The forward pass from the true initial state (off the grid): at every step
//! the least fuel plus interpolated cost-to-go over all candidates with the exact
//! battery step, the co-state along the path; and the path's metrics.

use std::cmp::Ordering;
use std::time::Instant;

use super::super::problem::Problem;
use super::backward::Backward;
use super::grid::Boundary;
use super::{DpSettings, DpSolution, DpStatus};

/// The optimal path from `SoC_init` on the backward pass's cost-to-go (a
/// refinement's: with the coarse pass's values around its band).
pub(super) fn forward(
    p: &Problem,
    settings: &DpSettings,
    b: &Backward,
    coarse: Option<&Backward>,
) -> DpSolution {
    // Forward pass from the true initial state.
    let t1 = Instant::now();
    let (g, states, n) = (&b.grid, b.states, p.steps.len());
    let (boundaries, start_fuel) = (&b.boundaries, b.start_fuel);
    let stage = |k: usize, state: usize| b.stage(k, state, coarse);
    let cost_to_go_g = g.interp(&stage(0, 0), p.soc.init, Boundary::node(boundaries[0], 0));
    let mut sol = DpSolution {
        status: DpStatus::Optimal,
        soc_step: settings.soc_step,
        soc_points: g.m,
        engine_states: states,
        evaluations: b.evaluations,
        backward_s: b.backward_s,
        forward_s: 0.0,
        state_bytes: std::mem::size_of::<f32>(),
        pruned_stages: b.pruned_stages,
        kernel: b.kernel,
        cost_to_go_g,
        path: Vec::with_capacity(n),
        soc: vec![p.soc.init],
        engine_on: Vec::with_capacity(n),
        lambda: Vec::with_capacity(n + 1),
        s: Vec::with_capacity(n + 1),
        fuel_g: 0.0,
        cost_to_go: None,
        certificate: None,
        slow_axes: Vec::new(),
        slow_cost_to_go: None,
        fuel_divisor: Vec::new(),
    };
    if cost_to_go_g == f64::INFINITY {
        let end = (n, p.steps[n - 1].t_s + p.steps[n - 1].dt_s);
        let ((step, time_s), reason) = match max_reachable_final_soc(p) {
            Ok(r) if r < p.soc.final_min => (end, format!(
                "the final SoC target {:.3} cannot be reached: from SoC_init {:.3} the most charging controls end at {r:.4}",
                p.soc.final_min, p.soc.init
            )),
            Err(k) => ((k, p.steps[k].t_s), format!(
                "no control keeps the battery within its limits at this step, even from the highest SoC reachable there ({})",
                "every candidate's current or SoC is out of the window"
            )),
            Ok(_) if overflows(p) => (end, format!(
                "the fuel figures overflow (a start fuel of {:e} g, or a candidate's fuel, beyond {OVERFLOW_G:e} g): check the fuel map and the start fuel",
                p.engine_start_fuel_g
            )),
            Ok(_) => (end, "no control sequence keeps the battery within its limits over the whole cycle (the grid may be too coarse near a limit: try a finer --soc-step)".to_string()),
        };
        sol.status = DpStatus::Infeasible {
            step,
            time_s,
            reason,
        };
        sol.forward_s = t1.elapsed().as_secs_f64();
        return sol;
    }
    let (mut s, mut on_prev) = (p.soc.init, false);
    let weighted = !settings.battery.is_zero();
    for k in 0..n {
        let st = &p.steps[k];
        let state = usize::from(on_prev && states == 2);
        let lam = g.slope(&stage(k, state), s, Boundary::node(boundaries[k], state));
        sol.lambda.push(lam);
        sol.s.push(lam.map(|l| {
            // 0 − λ, not −λ: no negative zero in the output.
            (0.0 - l) * p.fuel_lhv_j_per_g
                / (3600.0 * p.battery.capacity_ah * p.battery.voc.eval(s))
        }));
        let mut best: Option<(f64, usize, f64)> = None;
        for c in 0..st.len() {
            let Ok(step) = p.battery.step(s, st.power_w[c], st.dt_s) else {
                continue;
            };
            let on = st.engine_on(c);
            let next_state = usize::from(on && states == 2);
            let start = if on && !on_prev { start_fuel } else { 0.0 };
            let battery = if weighted {
                settings
                    .battery
                    .cost_g(step.loss_w, step.current_a, st.dt_s)
            } else {
                0.0
            };
            let cost = st.fuel_g[c]
                + start
                + battery
                + g.interp(
                    &stage(k + 1, next_state),
                    step.soc_next,
                    Boundary::node(boundaries[k + 1], next_state),
                );
            if cost < f64::INFINITY
                && best.is_none_or(|(bc, _, _)| cost.total_cmp(&bc) == Ordering::Less)
            {
                best = Some((cost, c, step.soc_next));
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

/// Final SoC of the most-charging feasible control at every step from SoC_init,
/// or the step where even that path has no feasible control.
pub(super) fn max_reachable_final_soc(p: &Problem) -> Result<f64, usize> {
    let mut s = p.soc.init;
    for (k, st) in p.steps.iter().enumerate() {
        s = (0..st.len())
            .filter_map(|c| p.battery.step(s, st.power_w[c], st.dt_s).ok())
            .map(|b| b.soc_next)
            .max_by(f64::total_cmp)
            .ok_or(k)?;
    }
    Ok(s)
}

/// A fuel figure this large makes the cost-to-go overflow to `+∞` over a cycle.
const OVERFLOW_G: f64 = 1e290;

/// Whether the start fuel or any candidate's fuel is large enough to overflow.
fn overflows(p: &Problem) -> bool {
    p.engine_start_fuel_g > OVERFLOW_G
        || p.steps
            .iter()
            .any(|st| st.fuel_g.iter().any(|&f| f > OVERFLOW_G))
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
            let div = self.fuel_divisor.get(k).copied().unwrap_or(1.0);
            fuel += st.fuel_g[pos] / div + if start { p.engine_start_fuel_g } else { 0.0 };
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
