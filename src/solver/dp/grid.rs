//! The SoC grid (battery parameters per point, interpolation of the cost-to-go)
//! and the boundary line of the final constraint (Sundström, Ambühl & Guzzella
//! 2010).

use std::cmp::Ordering;

use super::super::problem::Problem;
use super::BOUNDARY_ITERATIONS;
use crate::vehicle::battery::current_a;

/// A stage's cost-to-go as the recursion reads it: indexed by grid point,
/// `+∞` where nothing is stored (outside a refinement's band).
pub(super) trait Values {
    /// The value at grid point `i`.
    fn at(&self, i: usize) -> f64;
}

impl Values for [f64] {
    #[inline(always)]
    fn at(&self, i: usize) -> f64 {
        self[i]
    }
}

impl Values for [f32] {
    #[inline(always)]
    fn at(&self, i: usize) -> f64 {
        f64::from(self[i])
    }
}

/// One stage's stored cost-to-go: grid points `first..first + values.len()`
/// (the whole grid, or a refinement's band), and outside them the coarse
/// pass's cost-to-go at the same SoC where a refinement has one (`+∞`
/// without).
#[derive(Clone, Copy)]
pub(super) struct Row<'a> {
    pub(super) first: usize,
    pub(super) values: &'a [f32],
    pub(super) outside: Option<Outside<'a>>,
}

/// The coarse pass's cost-to-go of one stage, read at this grid's SoCs.
#[derive(Clone, Copy)]
pub(super) struct Outside<'a> {
    /// The coarse grid.
    pub(super) grid: &'a Grid,
    /// Its cost-to-go over the whole window.
    pub(super) values: &'a [f32],
    /// Its boundary node.
    pub(super) node: Option<(f64, f64)>,
    /// The SoC of each point of the fine grid.
    pub(super) soc: &'a [f64],
}

impl Outside<'_> {
    /// The coarse cost-to-go at fine grid point `i`.
    pub(super) fn at(&self, i: usize) -> f64 {
        self.grid.interp(self.values, self.soc[i], self.node)
    }
}

impl Values for Row<'_> {
    #[inline(always)]
    fn at(&self, i: usize) -> f64 {
        match i.checked_sub(self.first) {
            Some(j) if j < self.values.len() => f64::from(self.values[j]),
            _ => self.outside.map_or(f64::INFINITY, |o| o.at(i)),
        }
    }
}

/// The SoC grid with the battery parameters at each point.
pub(super) struct Grid {
    pub(super) min: f64,
    pub(super) inv_step: f64,
    pub(super) m: usize,
    pub(super) soc: Vec<f64>,
    pub(super) voc: Vec<f64>,
    pub(super) r_dis: Vec<f64>,
    pub(super) r_chg: Vec<f64>,
}

impl Grid {
    /// The terminal cost `J_N` per grid point: 0 at or above the final SoC
    /// bound, `+∞` below it.
    pub(super) fn terminal(&self, final_min: f64) -> Vec<f64> {
        self.soc
            .iter()
            .map(|&s| if s >= final_min { 0.0 } else { f64::INFINITY })
            .collect()
    }

    pub(super) fn new(p: &Problem, step: f64) -> Self {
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
    pub(super) fn interp<V: Values + ?Sized>(
        &self,
        jn: &V,
        s: f64,
        boundary: Option<(f64, f64)>,
    ) -> f64 {
        let (i, w) = self.locate(s);
        self.interp_at(jn, i, w, s, boundary)
    }

    /// Cell `i` and weight `w ∈ [0, 1]` of SoC `s` (clamped to the grid).
    #[inline(always)]
    pub(super) fn locate(&self, s: f64) -> (usize, f64) {
        let x = (s - self.min) * self.inv_step;
        // s ≥ min is guaranteed by the battery transition; x < 0 only by rounding.
        let i = (x.max(0.0) as usize).min(self.m - 2);
        (i, (x - i as f64).clamp(0.0, 1.0))
    }

    /// [`Grid::interp`] with the cell already located.
    #[inline(always)]
    pub(super) fn interp_at<V: Values + ?Sized>(
        &self,
        jn: &V,
        i: usize,
        w: f64,
        s: f64,
        boundary: Option<(f64, f64)>,
    ) -> f64 {
        let (a, b) = (jn.at(i), jn.at(i + 1));
        if a < f64::INFINITY && b < f64::INFINITY {
            return a + w * (b - a);
        }
        self.interp_edge(a, b, i, w, s, boundary)
    }

    #[cold]
    pub(super) fn interp_edge(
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
    pub(super) fn slope<V: Values + ?Sized>(
        &self,
        jn: &V,
        s: f64,
        boundary: Option<(f64, f64)>,
    ) -> Option<f64> {
        let x = (s - self.min) * self.inv_step;
        let i = (x.max(0.0) as usize).min(self.m - 2);
        let (a, b) = (jn.at(i), jn.at(i + 1));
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
pub(super) struct Boundary {
    pub(super) soc: f64,
    pub(super) cost: [f64; 2],
}

impl Boundary {
    pub(super) fn node(b: Option<Boundary>, state: usize) -> Option<(f64, f64)> {
        b.map(|b| (b.soc, b.cost[state]))
    }
}

/// Whether `J` (one engine state) never rises with SoC, the boundary node
/// included. Then a candidate with more power and no less fuel than another can
/// never be strictly better (it lands at a lower SoC), which is what makes the
/// Pareto pruning exact; the DP checks this at every stage and prunes only then.
pub(super) fn non_increasing(jn: &[f64], node: Option<(f64, f64)>) -> bool {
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
pub(super) fn boundary_step(
    p: &Problem,
    k: usize,
    next: Boundary,
    engine_state: bool,
    battery: &crate::vehicle::BatteryWeights,
) -> Option<Boundary> {
    let (soc, c, step_cost) = boundary_candidate(p, k, next.soc, battery)?;
    let st = &p.steps[k];
    let on = st.engine_on(c);
    let next_state = usize::from(on && engine_state);
    let start = if engine_state {
        p.engine_start_fuel_g
    } else {
        0.0
    };
    let cost = [
        step_cost + if on { start } else { 0.0 } + next.cost[next_state],
        step_cost + next.cost[next_state],
    ];
    Some(Boundary { soc, cost })
}

/// The lowest SoC of stage k from which a candidate lands on `next_soc` (the
/// boundary of stage k+1) within every limit, that candidate (solver order)
/// and its step cost; `None` when none does from within the window.
pub(super) fn boundary_candidate(
    p: &Problem,
    k: usize,
    next_soc: f64,
    battery: &crate::vehicle::BatteryWeights,
) -> Option<(f64, usize, f64)> {
    let st = &p.steps[k];
    let kappa = p.battery.soc_per_amp(st.dt_s);
    let mut found: Option<(f64, usize, f64)> = None;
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
            let mut s = next_soc;
            let mut ok = true;
            for _ in 0..BOUNDARY_ITERATIONS {
                let (voc, r) = p.battery.voc_r(s, pw);
                match current_a(voc, r, pw) {
                    Some(i) => {
                        let s_new = next_soc + i * kappa;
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
            let i = match current_a(voc, r, pw) {
                Some(i)
                    if i <= p.battery.current_max_discharge_a
                        && -i <= p.battery.current_max_charge_a =>
                {
                    i
                }
                _ => continue,
            };
            hit = Some(pw);
            // The step's cost: its fuel, and with battery weights their price.
            let cost = if battery.is_zero() {
                st.fuel_g[c]
            } else {
                st.fuel_g[c] + battery.cost_g(r * i * i, i, st.dt_s)
            };
            let better = match found {
                None => true,
                Some((bs, _, bcost)) => {
                    s.total_cmp(&bs).then(cost.total_cmp(&bcost)) == Ordering::Less
                }
            };
            if better {
                found = Some((s, c, cost));
            }
        }
    }
    let (soc, c, step_cost) = found?;
    if soc < p.soc.min {
        return None;
    }
    Some((soc, c, step_cost))
}

#[inline(always)]
pub(super) fn min(a: f64, b: f64) -> f64 {
    if a.total_cmp(&b) == Ordering::Less {
        a
    } else {
        b
    }
}
