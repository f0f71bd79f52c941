//! The backward recursion over the stages: per stage, the grid points in
//! parallel (32-point chunks, one rayon task each, a fixed order within: the same
//! bits with any number of threads) beside the stage's serial work (the boundary
//! node, the f32 history, the next stage's padded candidates).

use std::time::Instant;

use rayon::prelude::*;

use super::super::problem::Problem;
use super::grid::{boundary_step, non_increasing, Boundary, Grid, Outside, Row};
use super::kernel::{fill_padded, Padded, Stage};
use super::simd::{Kernel, Token};
use super::{DpSettings, CHUNK};

/// What the backward pass leaves for the forward pass.
pub(super) struct Backward {
    /// The SoC grid.
    pub(super) grid: Grid,
    /// Engine states carried (1 or 2).
    pub(super) states: usize,
    /// Cost-to-go per stage in f32, over each stage's band: `[k][state][j −
    /// first_k]`.
    pub(super) history: Vec<f32>,
    /// Per stage: where its rows start in `history`, its first grid point and
    /// how many it stores (the whole grid without a band).
    pub(super) rows: Vec<(usize, usize, usize)>,
    /// The boundary node per stage.
    pub(super) boundaries: Vec<Option<Boundary>>,
    /// Stages where the pruning rule held.
    pub(super) pruned_stages: usize,
    /// The kernel that ran.
    pub(super) kernel: Kernel,
    /// Steps × grid points × states × candidates.
    pub(super) evaluations: u64,
    /// Wall time \[s\].
    pub(super) backward_s: f64,
    /// The start fuel the recursion charges (0 without the engine state).
    pub(super) start_fuel: f64,
}

impl Backward {
    /// `J_k` of engine state `state`: the stored points, and outside them the
    /// coarse pass `outside` (a refinement's) or `+∞`.
    pub(super) fn stage<'a>(
        &'a self,
        k: usize,
        state: usize,
        outside: Option<&'a Backward>,
    ) -> Row<'a> {
        let (start, first, len) = self.rows[k];
        Row {
            first,
            values: &self.history[start + state * len..start + (state + 1) * len],
            outside: outside.map(|c| Outside {
                grid: &c.grid,
                values: c.stage(k, state, None).values,
                node: Boundary::node(c.boundaries[k], state),
                soc: &self.grid.soc,
            }),
        }
    }
}

/// A refinement's band: per stage `0..=N` the SoC range whose points the fine
/// grid stores. Outside it the cost-to-go is the coarse pass's (so no path is
/// lost at the band's edge: a forced charge that leaves the band lands on the
/// coarse values, not on `+∞`). The path is simulated on the true dynamics
/// either way, so its fuel stays an upper bound of the optimum.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Lowest SoC of each stage's band.
    pub lo: Vec<f64>,
    /// Highest SoC of each stage's band.
    pub hi: Vec<f64>,
}

impl Band {
    /// The grid points stage `k` stores on grid `g`: the band's, widened to
    /// the whole chunks that hold them (the chunks the unbanded solve uses).
    pub(super) fn stored(&self, g: &Grid, k: usize) -> (usize, usize) {
        let first = ((self.lo[k] - g.min) * g.inv_step).ceil().max(0.0) as usize;
        let last = (((self.hi[k] - g.min) * g.inv_step).floor().max(0.0) as usize).min(g.m - 1);
        let first = first.min(last);
        (
            first / CHUNK * CHUNK,
            ((last / CHUNK + 1) * CHUNK).min(g.m) - 1,
        )
    }
}

/// Per stage `1..=N`, the grid points the candidates of stage `k − 1` can
/// reach from its stored points (two cells of slack; stage 0: its own). A
/// refinement fills these with values (stored or coarse) and leaves the rest
/// `+∞`, which no candidate reads.
fn reached(p: &Problem, g: &Grid, stored: &[(usize, usize)]) -> Vec<(usize, usize)> {
    let n = p.steps.len();
    let mut out = vec![stored[0]; n + 1];
    for k in 1..=n {
        let st = &p.steps[k - 1];
        let (lo, hi) = stored[k - 1];
        let ends = |s: f64| {
            (0..st.len())
                .filter_map(|c| p.battery.step(s, st.power_w[c], st.dt_s).ok())
                .map(|b| b.soc_next)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(x), b.max(x))
                })
        };
        let (low, _) = ends(g.soc[lo]);
        let (_, high) = ends(g.soc[hi]);
        let idx = |s: f64, up: bool| -> usize {
            if !s.is_finite() {
                return if up { g.m - 1 } else { 0 };
            }
            let x = (s - g.min) * g.inv_step;
            if up {
                ((x.ceil().max(0.0) as usize) + 2).min(g.m - 1)
            } else {
                (x.floor().max(0.0) as usize).saturating_sub(2)
            }
        };
        // A step none of whose candidates the battery takes from an end: the
        // whole window (the recursion then finds no path there, as it should).
        let (a, b) = (idx(low, false), idx(high, true));
        out[k] = (a.min(b), b.max(a));
    }
    out
}

/// Runs the recursion; `progress(done)` after each stage. With `band` (a
/// refinement: the band and the coarse pass it refines), only the band's
/// points are solved and stored, the coarse pass's values standing in around
/// them.
pub(super) fn backward(
    p: &Problem,
    settings: &DpSettings,
    token: Token,
    band: Option<(&Band, &Backward)>,
    progress: &(dyn Fn(usize) + Sync),
) -> Backward {
    let n = p.steps.len();
    let g = Grid::new(p, settings.soc_step);
    let m = g.m;
    let states = if settings.engine_state { 2 } else { 1 };
    // Each stage's stored points (the whole grid without a band) and the
    // points its predecessor's candidates reach from them.
    let stored: Vec<(usize, usize)> = (0..=n)
        .map(|k| band.map_or((0, m - 1), |(b, _)| b.stored(&g, k)))
        .collect();
    let reach = match band {
        None => vec![(0, m - 1); n + 1],
        Some(_) => reached(p, &g, &stored),
    };
    let start_fuel = if settings.engine_state {
        p.engine_start_fuel_g
    } else {
        0.0
    };
    let evaluations: u64 = p
        .steps
        .iter()
        .zip(&stored)
        .map(|(s, &(a, z))| ((z + 1 - a) * states * s.len()) as u64)
        .sum();

    let t0 = Instant::now();
    // Cost-to-go per stage in f32, over its stored points: [k][state][j].
    let mut rows = Vec::with_capacity(n + 1);
    let mut total = 0usize;
    for &(first, last) in &stored {
        let len = last + 1 - first;
        rows.push((total, first, len));
        total += states * len;
    }
    let mut history = vec![0f32; total];
    let mut boundaries: Vec<Option<Boundary>> = vec![None; n + 1];
    let mut jn: Vec<f64> = g.terminal(p.soc.final_min);
    if states == 2 {
        jn.extend_from_within(..m);
    }
    boundaries[n] = Some(Boundary {
        soc: p.soc.final_min,
        cost: [0.0, 0.0],
    });
    let store = |history: &mut [f32], k: usize, j: &[f64]| {
        let (start, first, len) = rows[k];
        for s in 0..states {
            for (h, &v) in history[start + s * len..start + (s + 1) * len]
                .iter_mut()
                .zip(&j[s * m + first..s * m + first + len])
            {
                *h = v as f32;
            }
        }
    };
    let mut jc = vec![f64::INFINITY; states * m];
    // The points of `jc` a band's stage last wrote (it holds stage k + 2 when
    // stage k is solved): reset to +∞ where this stage does not write.
    let mut written_jc: Option<(usize, usize)> = None;
    let mut written_jn = (0, m - 1);
    let mut pruned_stages = 0usize;
    let weighted = !settings.battery.is_zero();
    // The weighted objective runs on the same kernel as fuel alone.
    let token = token.for_grid(m);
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
        let (lo, hi) = stored[k];
        let bn = boundaries[k + 1];
        let (jn_off, jn_on) = if states == 2 {
            jn.split_at(m)
        } else {
            (&jn[..], &jn[..])
        };
        let jn_of = [jn_off, jn_on];
        let nodes = [Boundary::node(bn, 0), Boundary::node(bn, states - 1)];
        // Pruning needs J_{k+1} non-increasing where the candidates land (the
        // whole grid, or what a band's points reach).
        let (ra, rz) = reach[k + 1];
        let prune = settings.prune
            && !weighted
            && non_increasing(&jn_off[ra..=rz], nodes[0])
            && non_increasing(&jn_on[ra..=rz], nodes[1]);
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
            battery: weighted.then_some((settings.battery, st.dt_s)),
            // Past what a band's points reach J is +∞ for want of values, not
            // for the window: the low-side test takes that as the top.
            top: if rz + 1 == m { p.soc.max } else { g.soc[rz] },
        };
        let (jc_off, jc_on) = jc.split_at_mut(m);
        // The stage's serial work (its boundary node, J_{k+1} into the history,
        // the next stage's candidates) runs beside its grid points rather than
        // between stages, where the other threads would wait for it.
        let ((), bk) = rayon::join(
            || {
                if states == 2 {
                    jc_off[lo..=hi]
                        .par_chunks_mut(CHUNK)
                        .zip(jc_on[lo..=hi].par_chunks_mut(CHUNK))
                        .enumerate()
                        .with_max_len(1)
                        .for_each(|(ci, (o_off, o_on))| {
                            stage.run(token, lo + ci * CHUNK, o_off, Some(o_on));
                        });
                } else {
                    jc_off[lo..=hi]
                        .par_chunks_mut(CHUNK)
                        .enumerate()
                        .with_max_len(1)
                        .for_each(|(ci, o)| stage.run(token, lo + ci * CHUNK, o, None));
                }
            },
            || {
                store(&mut history, k + 1, &jn);
                if k > 0 {
                    fill_padded(&mut padded_next, &p.steps[k - 1]);
                }
                match band {
                    // Without a boundary at k+1 (the final constraint no
                    // longer binds there) the lowest feasible grid node stands
                    // in for it: where a step must discharge whatever the
                    // control, the edge of the feasible region then moves by
                    // the true SoC change rather than by a whole grid cell per
                    // step (which, over a long shortfall, made a feasible
                    // problem infeasible).
                    None => bn.or_else(|| lowest_finite_node(&g, &jn, states, m)),
                    // A band's lowest finite point is its own edge, not the
                    // problem's: without a boundary the coarse pass's.
                    Some((_, coarse)) if bn.is_none() => return coarse.boundaries[k],
                    Some(_) => bn,
                }
                .and_then(|b| boundary_step(p, k, b, settings.engine_state, &settings.battery))
            },
        );
        boundaries[k] = bk;
        if let Some((_, coarse)) = band {
            // Around the stored points, what stage k − 1's candidates reach:
            // the coarse pass's values; elsewhere (what the buffer held two
            // stages on included) +∞.
            let (ra, rz) = reach[k];
            let (wa, wz) = written_jc.map_or((ra.min(lo), rz.max(hi)), |(a, z)| {
                (a.min(ra).min(lo), z.max(rz).max(hi))
            });
            for s in 0..states {
                let outside = Outside {
                    grid: &coarse.grid,
                    values: coarse.stage(k, s, None).values,
                    node: Boundary::node(coarse.boundaries[k], s),
                    soc: &g.soc,
                };
                let row = &mut jc[s * m..(s + 1) * m];
                for j in (wa..=wz).filter(|j| !(lo..=hi).contains(j)) {
                    row[j] = if (ra..=rz).contains(&j) {
                        outside.at(j)
                    } else {
                        f64::INFINITY
                    };
                }
            }
            written_jc = Some(written_jn);
            written_jn = (ra.min(lo), rz.max(hi));
        }
        std::mem::swap(&mut jn, &mut jc);
        std::mem::swap(&mut padded, &mut padded_next);
        progress(n - k);
    }
    store(&mut history, 0, &jn);
    Backward {
        grid: g,
        states,
        history,
        rows,
        boundaries,
        pruned_stages,
        kernel: token.kernel(),
        evaluations,
        backward_s: t0.elapsed().as_secs_f64(),
        start_fuel,
    }
}

/// The lowest grid node where either engine state's cost-to-go is finite, as a
/// boundary node (costs per state; an infinite one stays infinite).
fn lowest_finite_node(g: &Grid, j: &[f64], states: usize, m: usize) -> Option<Boundary> {
    let cost = |state: usize, i: usize| j[state.min(states - 1) * m + i];
    let i = (0..m).find(|&i| cost(0, i) < f64::INFINITY || cost(1, i) < f64::INFINITY)?;
    Some(Boundary {
        soc: g.soc[i],
        cost: [cost(0, i), cost(1, i)],
    })
}
