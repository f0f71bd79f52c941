//! The backward recursion over the stages: per stage, the grid points in
//! parallel (32-point chunks, one rayon task each, a fixed order within: the same
//! bits with any number of threads) beside the stage's serial work (the boundary
//! node, the f32 history, the next stage's padded candidates).

use std::time::Instant;

use rayon::prelude::*;

use super::super::problem::Problem;
use super::grid::{boundary_step, continued, non_increasing, Boundary, Grid, Row};
use super::kernel::{fill_padded, Avx512, Padded, Stage};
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
    /// Per stage: the lowest grid point from which the target can still be
    /// met, and how far a band's ends are continued (0 without a band).
    pub(super) reach: Vec<(usize, usize)>,
    /// The boundary node per stage.
    pub(super) boundaries: Vec<Option<Boundary>>,
    /// Stages where the pruning rule held.
    pub(super) pruned_stages: usize,
    /// Whether the AVX-512 kernel ran.
    pub(super) simd: bool,
    /// Steps × grid points × states × candidates.
    pub(super) evaluations: u64,
    /// Wall time \[s\].
    pub(super) backward_s: f64,
    /// The start fuel the recursion charges (0 without the engine state).
    pub(super) start_fuel: f64,
}

impl Backward {
    /// `J_k` of engine state `state` (`+∞` outside the stage's band).
    pub(super) fn stage(&self, k: usize, state: usize) -> Row<'_> {
        let (start, first, len) = self.rows[k];
        let (floor, reach) = self.reach[k];
        Row {
            first,
            values: &self.history[start + state * len..start + (state + 1) * len],
            floor,
            reach,
        }
    }
}

/// How many grid points beyond a band's ends its cost-to-go is continued (see
/// [`continued`]): one cell, so that a candidate landing just past the edge
/// is not lost (which would erode the band by a cell per stage) while the
/// path cannot wander off the band on extrapolated values.
const BAND_REACH: usize = 1;

/// A refinement's band: per stage `0..=N` the SoC range its grid points cover;
/// the cost-to-go is `+∞` outside (a restriction of the problem, so the path
/// found is still feasible and its fuel an upper bound).
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Lowest SoC of each stage's band.
    pub lo: Vec<f64>,
    /// Highest SoC of each stage's band.
    pub hi: Vec<f64>,
}

impl Band {
    /// The grid points `first..=last` of stage `k` on grid `g`.
    fn points(&self, g: &Grid, k: usize) -> (usize, usize) {
        let first = ((self.lo[k] - g.min) * g.inv_step).ceil().max(0.0) as usize;
        let last = (((self.hi[k] - g.min) * g.inv_step).floor().max(0.0) as usize).min(g.m - 1);
        (first.min(last), last)
    }
}

/// Runs the recursion; `progress(done)` after each stage.
pub(super) fn backward(
    p: &Problem,
    settings: &DpSettings,
    band: Option<&Band>,
    progress: &(dyn Fn(usize) + Sync),
) -> Backward {
    let n = p.steps.len();
    let g = Grid::new(p, settings.soc_step);
    let m = g.m;
    // Each stage's grid points: the band's, or the whole grid.
    let span: Vec<(usize, usize)> = (0..=n)
        .map(|k| band.map_or((0, m - 1), |b| b.points(&g, k)))
        .collect();
    // With a band, each stage's ends are continued by `BAND_REACH` points,
    // not below the lowest grid point from which the target can be met: the
    // line of those SoCs, from the target backward.
    let reach: Vec<(usize, usize)> = match band {
        None => vec![(0, 0); n + 1],
        Some(_) => {
            let floors = floor_line(p, settings);
            (0..=n)
                .map(|k| {
                    let f = ((floors[k] - g.min) * g.inv_step).ceil().max(0.0) as usize;
                    (f, BAND_REACH)
                })
                .collect()
        }
    };
    let states = if settings.engine_state { 2 } else { 1 };
    let start_fuel = if settings.engine_state {
        p.engine_start_fuel_g
    } else {
        0.0
    };
    let evaluations: u64 = p.steps.iter().map(|s| (m * states * s.len()) as u64).sum();

    let t0 = Instant::now();
    // Cost-to-go per stage in f32, over each stage's band: [k][state][j].
    let mut rows = Vec::with_capacity(n + 1);
    let mut total = 0usize;
    for &(first, last) in &span {
        let len = last + 1 - first;
        rows.push((total, first, len));
        total += states * len;
    }
    let mut history = vec![0f32; total];
    let mut boundaries: Vec<Option<Boundary>> = vec![None; n + 1];
    // Where each stage's values may be finite: the band and its continuation
    // above the floor (everywhere without a band). Outside it the working
    // arrays hold +∞, so a stage touches only its own range.
    let active: Vec<(usize, usize)> = (0..=n)
        .map(|k| match band {
            None => (0, m - 1),
            Some(_) => {
                let ((first, last), (floor, rr)) = (span[k], reach[k]);
                (first.saturating_sub(rr).max(floor).min(first), (last + rr).min(m - 1))
            }
        })
        .collect();
    let (a_n, z_n) = active[n];
    let mut jn: Vec<f64> = g
        .soc
        .iter()
        .enumerate()
        .map(|(j, &s)| {
            if s >= p.soc.final_min && (a_n..=z_n).contains(&j) {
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
    let mut pruned_stages = 0usize;
    let weighted = !settings.battery.is_zero();
    let simd = if settings.simd && !weighted {
        Avx512::detect()
    } else {
        None
    };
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
        let (first, last) = span[k];
        let (nf, nl) = span[k + 1];
        let bn = boundaries[k + 1];
        let (jn_off, jn_on) = if states == 2 {
            jn.split_at(m)
        } else {
            (&jn[..], &jn[..])
        };
        let jn_of = [jn_off, jn_on];
        let nodes = [Boundary::node(bn, 0), Boundary::node(bn, states - 1)];
        // Pruning needs J_{k+1} non-increasing where candidates land: over the
        // band and its continuation (above that the kernel's low-side test
        // takes the continuation's top as the window's).
        let (rf, rr) = reach[k + 1];
        let (nf, nl) = if band.is_some() {
            (nf.saturating_sub(rr).max(rf), (nl + rr).min(m - 1))
        } else {
            (nf, nl)
        };
        let prune = settings.prune
            && !weighted
            && non_increasing(&jn_off[nf..=nl], nodes[0])
            && non_increasing(&jn_on[nf..=nl], nodes[1]);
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
            top: g.soc[nl].min(p.soc.max),
        };
        let (jc_off, jc_on) = jc.split_at_mut(m);
        // The stage's serial work (its boundary node, J_{k+1} into the history,
        // the next stage's candidates) runs beside its grid points rather than
        // between stages, where the other threads would wait for it.
        let ((), bk) = rayon::join(
            || {
                // The band's points, in the whole chunks that hold them (the
                // chunks the unbanded solve uses, so its bits are kept).
                let lo = first / CHUNK * CHUNK;
                let hi = ((last / CHUNK + 1) * CHUNK).min(m);
                if states == 2 {
                    jc_off[lo..hi]
                        .par_chunks_mut(CHUNK)
                        .zip(jc_on[lo..hi].par_chunks_mut(CHUNK))
                        .enumerate()
                        .with_max_len(1)
                        .for_each(|(ci, (o_off, o_on))| {
                            stage.run(simd, lo + ci * CHUNK, o_off, Some(o_on));
                        });
                } else {
                    jc_off[lo..hi]
                        .par_chunks_mut(CHUNK)
                        .enumerate()
                        .with_max_len(1)
                        .for_each(|(ci, o)| stage.run(simd, lo + ci * CHUNK, o, None));
                }
            },
            || {
                store(&mut history, k + 1, &jn);
                if k > 0 {
                    fill_padded(&mut padded_next, &p.steps[k - 1]);
                }
                // Without a boundary at k+1 (the final constraint no longer
                // binds there) the lowest feasible grid node stands in for it:
                // where a step must discharge whatever the control, the edge of
                // the feasible region then moves by the true SoC change rather
                // than by a whole grid cell per step (which, over a long
                // shortfall, made a feasible problem infeasible).
                bn.or_else(|| lowest_finite_node(&g, &jn, states, m, active[k + 1].0))
                    .and_then(|b| boundary_step(p, k, b, settings.engine_state, &settings.battery))
            },
        );
        boundaries[k] = bk;
        if band.is_some() {
            // Outside the stage's active range +∞ (what the buffer held two
            // stages on, and the whole chunks' points past it); inside it, the
            // band's ends continued as the history's rows read them.
            let (a, z) = active[k];
            let (rf, rr) = reach[k];
            let lo = first / CHUNK * CHUNK;
            let hi = ((last / CHUNK + 1) * CHUNK).min(m) - 1;
            // (The buffer held stage k + 2.)
            let (old_a, old_z) = active.get(k + 2).copied().unwrap_or((a, z));
            let (from, to) = (a.min(lo).min(old_a), z.max(hi).max(old_z));
            for s in 0..states {
                let row = &mut jc[s * m..(s + 1) * m];
                let (lo_edge, lo_in) = (row[first], row[(first + 1).min(last)]);
                let (hi_edge, hi_in) = (row[last], row[last.saturating_sub(1).max(first)]);
                for (j, v) in row.iter_mut().enumerate().take(to + 1).skip(from) {
                    *v = if j < rf || j < a || j > z {
                        f64::INFINITY
                    } else if (first..=last).contains(&j) {
                        continue;
                    } else if j < first && last > first {
                        continued(lo_edge, lo_in, first - j)
                    } else if j > last && last > first && j - last <= rr {
                        continued(hi_edge, hi_in, j - last)
                    } else {
                        f64::INFINITY
                    };
                }
            }
        }
        if band.is_some() && std::env::var("BAND_TRACE").ok().and_then(|s| s.parse::<usize>().ok()).is_some_and(|kk| k.abs_diff(kk) <= 3) {
            let fin: Vec<usize> = (0..m).filter(|&j| jc[j] < f64::INFINITY).collect();
            eprintln!("stage {k}: band {}..={} ({:.4}..{:.4}) active {:?} finite {:?}..{:?} (n={}) prune {prune}", first, last, g.soc[first], g.soc[last], active[k], fin.first().map(|&j| g.soc[j]), fin.last().map(|&j| g.soc[j]), fin.len());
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
        reach,
        boundaries,
        pruned_stages,
        simd: simd.is_some(),
        evaluations,
        backward_s: t0.elapsed().as_secs_f64(),
        start_fuel,
    }
}

/// Per stage `0..=N`, the lowest SoC from which the target can still be met
/// (the boundary line, down to the window's foot where it falls below it).
fn floor_line(p: &Problem, settings: &DpSettings) -> Vec<f64> {
    let n = p.steps.len();
    let mut floors = vec![p.soc.min; n + 1];
    floors[n] = p.soc.final_min.max(p.soc.min);
    for k in (0..n).rev() {
        let next = Boundary {
            soc: floors[k + 1],
            cost: [0.0, 0.0],
        };
        floors[k] = boundary_step(p, k, next, settings.engine_state, &settings.battery)
            .map_or(p.soc.min, |b| b.soc.max(p.soc.min));
    }
    floors
}

/// The lowest grid node where either engine state's cost-to-go is finite, as a
/// boundary node (costs per state; an infinite one stays infinite).
fn lowest_finite_node(
    g: &Grid,
    j: &[f64],
    states: usize,
    m: usize,
    from: usize,
) -> Option<Boundary> {
    let cost = |state: usize, i: usize| j[state.min(states - 1) * m + i];
    let i = (from..m).find(|&i| cost(0, i) < f64::INFINITY || cost(1, i) < f64::INFINITY)?;
    Some(Boundary {
        soc: g.soc[i],
        cost: [cost(0, i), cost(1, i)],
    })
}
