//! A proven lower bound on the optimum of the continuous-SoC problem (the
//! argument, with its measured tightness, is in docs/certified-dp.md).
//!
//! **Weak duality.** For any price `λ ≥ 0` of the battery's chemical energy
//! `y(SoC) = 3600·Q·∫Voc dSoC` \[J\], every control sequence that meets the
//! target (`y_N ≥ y_T`) and stays in the window burns at least
//! `F − λ·(y_N − y_T)`; so the least of that over *all* sequences within the
//! current limits — target and window dropped, a relaxation — is below the
//! optimum `J*`:
//!
//! ```text
//! J* ≥ Φ_λ = min over sequences within the current limits of  F − λ·(y(SoC_N) − y_T)
//! ```
//!
//! `Φ_λ` is the value of a DP with a linear terminal cost and no state
//! constraint, so its cost-to-go has no feasibility thresholds: for each
//! sequence its cost is smooth in the SoC, and the only SoC dependence left is
//! that of the battery's losses. A coarse grid of cells bounds it tightly.
//!
//! **The cell recursion.** On stage `k` the bound is `B_k(x) = a_c + s_c·(y(x)
//! − y(x_c))` on grid cell `c = [x_c, x_{c+1}]` (the grid covers the window and
//! a margin beyond it), and beyond the grid the per-step relaxation (each
//! remaining step's least fuel plus price of the energy it draws at its most
//! favourable SoC). If `B_{k+1} ≤
//! Φ_{k+1}` everywhere, then `T B_{k+1} ≤ Φ_k`, `T` the exact Bellman operator
//! at continuous SoC (the fuel of a candidate does not depend on SoC, its next
//! SoC does), and on each cell `B_k` is an affine minorant (in `y`) of `T
//! B_{k+1}`: the offset is the least of `T B_{k+1} − s·(y − y(x_c))` over the
//! cell. For one candidate that function is affine in `y` between the points
//! where its next SoC crosses a cell edge of stage `k+1` — up to the curvature
//! of its energy drop over the cell, measured at every stage and taken off —
//! so its least value over the cell is at the cell's ends or at those
//! crossings: a finite set, all evaluated. A candidate counts on a cell if its
//! current is within the limits at either end (the limits are linear in SoC
//! between the battery tables' breakpoints; on a cell that holds one, every
//! candidate counts). By induction `B_0(SoC_init) ≤ Φ_λ ≤ J*`; the bound
//! reported is the best over a search of `λ` (every evaluated `λ` gives one).
//!
//! Checked at run time, making the bound *unavailable* (with the reason, never
//! a number) where it fails: the next SoC rises with the SoC at every cell and
//! candidate; the battery's power limit `Voc²/4R` never binds before its current
//! limits. The dominance pruning is used on a stage only where `B_{k+1}` is
//! non-increasing in SoC (checked), where it is exact, as in the DP.

use std::cmp::Ordering;

use rayon::prelude::*;

use super::super::problem::{Problem, SolverStep};
use super::DpSettings;
use crate::vehicle::Battery;

/// Relative rounding margin taken off each cell's offset per stage: a stage's
/// sums are of a handful of terms, so their rounding is far below `1e-12` of
/// their magnitude.
const REL_MARGIN: f64 = 1e-12;
/// Absolute part of the rounding margin \[g\] per stage.
const ABS_MARGIN_G: f64 = 1e-12;
/// The safety factor on the measured curvature of the candidates' energy drop
/// over a cell (the most any candidate's deviates from affine is taken at the
/// mid-point of the extreme candidates, where it peaks; see `curvature`).
const CURVATURE_SAFETY: f64 = 4.0;
/// Fine cell of the bound in SoC at first: its cost-to-go is smooth in the
/// chemical energy, so a coarse grid loses little (measured in
/// docs/certified-dp.md).
pub const BOUND_CELL: f64 = 0.01;
/// The finest cell a certified solve refines the bound's grid to (each halving
/// doubles its cost; the curvature margin and the dips shrink with the cell).
pub const BOUND_CELL_MIN: f64 = 0.0025;
/// How far beyond the window the fine cells reach (SoC).
const FINE_BEYOND: f64 = 0.1;
/// How far beyond the fine cells the coarse ones reach (SoC): the relaxed
/// problem may leave the window, and beyond the grid only the crude tail holds,
/// so the grid must reach where no path profits from getting to it.
const COARSE_BEYOND: f64 = 1.0;
/// Coarse cell (SoC), at most.
const COARSE_CELL: f64 = 0.1;
/// The price the search starts from without a guess \[g/J\] (an equivalence
/// factor of about 2.6 at a fuel's 43 MJ/kg).
const FALLBACK_PRICE: f64 = 6e-5;
/// Most prices evaluated in the search for the best bound.
const PRICE_EVALUATIONS: usize = 8;
/// First step of the bracket's widening from the guess (relative).
const PRICE_STEP: f64 = 0.03;
/// The search stops when its bracket is this narrow (relative).
const PRICE_TOL: f64 = 1e-4;

/// The lower bound of one problem.
#[derive(Debug, Clone, PartialEq)]
pub struct LowerBound {
    /// No control sequence of the continuous-SoC problem (same candidates, same
    /// constraints) burns less \[g\].
    pub lower_bound_g: f64,
    /// The price of chemical energy that gave it \[g/J\].
    pub price_g_per_j: f64,
    /// Prices evaluated.
    pub prices: usize,
    /// Stages where the pruning rule held, over all prices.
    pub pruned_stages: usize,
    /// Cells × candidates, over all prices.
    pub evaluations: u64,
    /// Wall time \[s\].
    pub seconds: f64,
    /// The fine cell of the grid that gave it (SoC).
    pub cell_soc: f64,
}

impl LowerBound {
    /// The bound of a problem whose optimum burns nothing: fuel is never
    /// negative.
    pub fn zero() -> Self {
        LowerBound {
            lower_bound_g: 0.0,
            price_g_per_j: 0.0,
            prices: 0,
            pruned_stages: 0,
            evaluations: 0,
            seconds: 0.0,
            cell_soc: 0.0,
        }
    }
}

/// Why no bound is reported for a solve (a figure would not be proven).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Unavailable {
    /// The battery could not deliver some power before its current limit binds.
    #[error("the battery's power limit Voc²/4R ({limit_w:.0} W at SoC {soc:.3}) can bind before its current limit; the bound assumes it never does")]
    PowerLimit {
        /// Where.
        soc: f64,
        /// The power limit \[W\].
        limit_w: f64,
    },
    /// The DP found no path (its problem is infeasible): nothing to bracket.
    #[error("the DP found no path: there is nothing to bracket")]
    NoPath,
    /// The objective prices the battery; the bound is for fuel alone.
    #[error("the bound is proven for the least-fuel objective; with battery weights the DP minimises another")]
    Weighted,
    /// A slow state divides the fuel by more than 1 somewhere (it would burn
    /// less than the warm map), so the warm problem's bound is no relaxation.
    #[error("at step {step} a slow state divides the fuel by {divisor} > 1 (less than the warm map): the warm map's bound needs every divisor ≤ 1")]
    SlowDivisor {
        /// The step.
        step: usize,
        /// The divisor found.
        divisor: f64,
    },
    /// The next SoC was not increasing in the SoC somewhere.
    #[error("at step {step} the next SoC falls as the SoC rises (κ·∂i/∂SoC ≥ 1): the bound's argument needs it rising")]
    NotMonotone {
        /// The step.
        step: usize,
    },
}

/// The chemical energy `y(x) = 3600·Q·∫₀ˣ Voc` \[J\], exact for the piecewise
/// linear (and clamped) `Voc` table.
struct Energy {
    xs: Vec<f64>,
    vs: Vec<f64>,
    /// `y` at each breakpoint.
    ys: Vec<f64>,
    scale: f64,
}

impl Energy {
    fn new(b: &Battery) -> Self {
        let (xs, vs) = (b.voc.x().to_vec(), b.voc.y().to_vec());
        let scale = 3600.0 * b.capacity_ah;
        // Below the first breakpoint Voc is clamped: y = v0·x there.
        let mut ys = vec![scale * vs[0] * xs[0]];
        for i in 1..xs.len() {
            let d = xs[i] - xs[i - 1];
            ys.push(ys[i - 1] + scale * d * 0.5 * (vs[i] + vs[i - 1]));
        }
        Energy { xs, vs, ys, scale }
    }

    /// The stretch `[a, b]` around `x` where Voc is linear, and its slope.
    fn segment(&self, x: f64) -> ((f64, f64), f64) {
        let n = self.xs.len();
        if x <= self.xs[0] {
            return ((f64::NEG_INFINITY, self.xs[0]), 0.0);
        }
        if x >= self.xs[n - 1] {
            return ((self.xs[n - 1], f64::INFINITY), 0.0);
        }
        let i = self.xs.partition_point(|&b| b <= x) - 1;
        let slope = (self.vs[i + 1] - self.vs[i]) / (self.xs[i + 1] - self.xs[i]);
        ((self.xs[i], self.xs[i + 1]), slope)
    }

    #[inline]
    fn at(&self, x: f64) -> f64 {
        let n = self.xs.len();
        if x <= self.xs[0] {
            return self.scale * self.vs[0] * x;
        }
        if x >= self.xs[n - 1] {
            return self.ys[n - 1] + self.scale * self.vs[n - 1] * (x - self.xs[n - 1]);
        }
        let i = self.xs.partition_point(|&b| b <= x) - 1;
        let d = x - self.xs[i];
        let slope = (self.vs[i + 1] - self.vs[i]) / (self.xs[i + 1] - self.xs[i]);
        self.ys[i] + self.scale * d * (self.vs[i] + 0.5 * slope * d)
    }
}

/// A SoC with what the battery step needs there.
#[derive(Clone, Copy)]
struct Point {
    x: f64,
    y: f64,
    voc: f64,
    r_dis: f64,
    r_chg: f64,
    /// The stretch of the Voc table around `x` where Voc is linear, and its
    /// slope: within it the energy of a nearby SoC follows from `y` exactly.
    seg: (f64, f64),
    voc_slope: f64,
}

impl Point {
    fn at(b: &Battery, e: &Energy, x: f64) -> Self {
        let (seg, voc_slope) = e.segment(x);
        Point {
            x,
            y: e.at(x),
            voc: b.voc.eval(x),
            r_dis: b.r_discharge.eval(x),
            r_chg: b.r_charge.eval(x),
            seg,
            voc_slope,
        }
    }

    /// The energy at SoC `s` near this point: exact within the point's linear
    /// stretch of Voc (`y(s) − y(x) = 3600·Q·∫ₓˢ Voc`), the table otherwise.
    #[inline(always)]
    fn energy_at(&self, e: &Energy, s: f64) -> f64 {
        if s >= self.seg.0 && s <= self.seg.1 {
            let d = s - self.x;
            self.y + e.scale * d * (self.voc + 0.5 * self.voc_slope * d)
        } else {
            e.at(s)
        }
    }

    /// Current and next SoC of power `pw` over a step with `kappa = dt/(3600·Q)`.
    #[inline(always)]
    fn step(&self, b: &Battery, pw: f64, kappa: f64) -> (f64, f64) {
        let r = if pw < 0.0 { self.r_chg } else { self.r_dis };
        let (i, s1, _) = b.transition_unchecked(self.x, self.voc, r, pw, kappa);
        (i, s1)
    }
}

/// The grid of the bound: fine cells over the window and a margin beyond it,
/// coarse cells further out (where the relaxed problem seldom goes), beyond
/// them the tail. Every breakpoint of the battery's tables is a node, so that
/// on every cell `Voc` and `R` are linear: the current limits are then linear
/// in SoC on a cell, and a candidate's next energy departs from affine only
/// by the (tiny) curvature of the battery step.
struct Grid {
    m: usize,
    nodes: Vec<Point>,
    energy: Energy,
}

impl Grid {
    fn new(p: &Problem, fine: f64) -> Self {
        let b = &p.battery;
        let energy = Energy::new(b);
        let (lo, hi) = (p.soc.min - FINE_BEYOND, p.soc.max + FINE_BEYOND);
        let (bottom, top) = (lo - COARSE_BEYOND, hi + COARSE_BEYOND);
        // Edges: the three regions' ends and every table breakpoint; between
        // consecutive edges, equal cells of at most the region's width.
        let mut edges: Vec<f64> = b
            .voc
            .x()
            .iter()
            .chain(b.r_discharge.x())
            .chain(b.r_charge.x())
            .copied()
            .chain([bottom, lo, hi, top])
            .filter(|&x| x >= bottom && x <= top)
            .collect();
        edges.sort_by(f64::total_cmp);
        edges.dedup_by(|a, b| (*a - *b).abs() <= 1e-9);
        let mut xs = vec![edges[0]];
        for w in edges.windows(2) {
            let (a, z) = (w[0], w[1]);
            let width = if a >= lo - 1e-12 && z <= hi + 1e-12 {
                fine
            } else {
                COARSE_CELL
            };
            let n = ((z - a) / width).ceil().max(1.0) as usize;
            xs.extend((1..=n).map(|j| {
                if j == n {
                    z
                } else {
                    a + (z - a) * j as f64 / n as f64
                }
            }));
        }
        let m = xs.len();
        let nodes: Vec<Point> = xs.iter().map(|&x| Point::at(b, &energy, x)).collect();
        Grid { m, nodes, energy }
    }

    fn cells(&self) -> usize {
        self.m - 1
    }

    /// [`Grid::of`] for `x` near cell `c` (a step's next SoC is a few cells
    /// from its SoC): a walk instead of a search.
    #[inline]
    fn of_near(&self, x: f64, mut c: usize) -> Option<usize> {
        let (first, last) = (self.nodes[0].x, self.nodes[self.m - 1].x);
        if !(x >= first && x <= last) {
            return None;
        }
        while c > 0 && x < self.nodes[c].x {
            c -= 1;
        }
        while c + 2 < self.m && x > self.nodes[c + 1].x {
            c += 1;
        }
        Some(c)
    }

    /// The cell holding `x`, `None` beyond the grid.
    fn of(&self, x: f64) -> Option<usize> {
        let (first, last) = (self.nodes[0].x, self.nodes[self.m - 1].x);
        if !(x >= first && x <= last) {
            return None;
        }
        Some(
            self.nodes
                .partition_point(|q| q.x <= x)
                .saturating_sub(1)
                .min(self.m - 2),
        )
    }
}

/// The bound on one stage: per engine state, its value `ℓ_j` at every node,
/// linear in the energy `y` between nodes (continuous: a jump between cells
/// would be met at its lower side by every stage before, and carried whole);
/// beyond the grid the tail.
struct Stage {
    l: [Vec<f64>; 2],
    /// The tail beyond the grid is `tail − λ·y(x)`.
    tail: f64,
    price: f64,
}

impl Stage {
    fn new(m: usize, tail: f64, price: f64) -> Self {
        Stage {
            l: [vec![0.0; m], vec![0.0; m]],
            tail,
            price,
        }
    }

    #[inline]
    fn tail_at(&self, yw: f64) -> f64 {
        self.tail - self.price * yw
    }

    /// `B(w)` of engine state `e`, with `y(w)` given.
    #[inline]
    fn eval(&self, g: &Grid, e: usize, w: f64, yw: f64) -> f64 {
        match g.of(w) {
            Some(c) => {
                let (l0, l1) = (self.l[e][c], self.l[e][c + 1]);
                let (y0, y1) = (g.nodes[c].y, g.nodes[c + 1].y);
                l0 + (l1 - l0) * ((yw - y0) / (y1 - y0))
            }
            None => self.beyond(g, e, w, yw),
        }
    }

    /// `B` beyond the grid: the end node's value continued with the price's
    /// slope. The end nodes are no higher than the tail there, and the tail
    /// has that slope, so this is no higher than the tail (a bound at any
    /// SoC) and `B` is continuous where it leaves the grid (a step there would
    /// be met at its lower side, and carried, by every stage before).
    #[inline]
    fn beyond(&self, g: &Grid, e: usize, w: f64, yw: f64) -> f64 {
        let j = if w < g.nodes[0].x { 0 } else { g.m - 1 };
        self.l[e][j] - self.price * (yw - g.nodes[j].y)
    }

    /// [`Stage::eval`] for a SoC near cell `hint` (found by walking from it).
    #[inline]
    fn eval_near(&self, g: &Grid, e: usize, w: f64, yw: f64, hint: usize) -> f64 {
        match g.of_near(w, hint) {
            Some(c) => {
                let (l0, l1) = (self.l[e][c], self.l[e][c + 1]);
                let (y0, y1) = (g.nodes[c].y, g.nodes[c + 1].y);
                l0 + (l1 - l0) * ((yw - y0) / (y1 - y0))
            }
            None => self.beyond(g, e, w, yw),
        }
    }

    /// The largest |slope| of `B` of state `e` (per joule) between SoCs `x0`
    /// and `x1` (the tail's beyond the grid), `hint` a nearby cell.
    #[inline]
    fn steepest(&self, g: &Grid, e: usize, x0: f64, x1: f64, hint: usize) -> f64 {
        let slope = |c: usize| {
            ((self.l[e][c + 1] - self.l[e][c]) / (g.nodes[c + 1].y - g.nodes[c].y)).abs()
        };
        let mut s: f64 = 0.0;
        let c0 = match g.of_near(x0, hint) {
            Some(c) => c,
            None if x0 < g.nodes[0].x => {
                s = self.price.abs();
                0
            }
            None => return self.price.abs(),
        };
        let c1 = match g.of_near(x1, hint) {
            Some(c) => c,
            None if x1 > g.nodes[g.m - 1].x => {
                s = s.max(self.price.abs());
                g.m - 2
            }
            None => return s.max(self.price.abs()),
        };
        for c in c0..=c1 {
            s = s.max(slope(c));
        }
        s
    }

    /// Whether `B` of state `e` never rises with SoC on the grid: then a
    /// candidate with more power and no less fuel than another, landing on the
    /// grid, is never strictly better.
    fn non_increasing(&self, e: usize) -> bool {
        self.l[e].windows(2).all(|w| w[1] <= w[0])
    }
}

/// One candidate at one node of a stage.
#[derive(Clone, Copy, Default)]
struct At {
    /// Next SoC and its energy.
    next: f64,
    y_next: f64,
    /// Its current is within the limits here.
    ok: bool,
    /// Fuel plus `B_{k+1}` at the next SoC, regardless of `ok`.
    value: f64,
}

/// One evaluation of the dual function.
struct Evaluated {
    /// `B_0(SoC_init) ≤ Φ_λ` \[g\].
    value: f64,
    /// How far the relaxed path's final energy is above the target \[J\].
    surplus_j: f64,
    evaluations: u64,
    pruned: usize,
}

/// What is fixed for a problem whatever the price.
struct Setup<'a> {
    p: &'a Problem,
    g: Grid,
    /// The least chemical energy each candidate of each step draws at any SoC
    /// (negative: the most it stores) \[J\], candidates in solver order.
    drawn: Vec<Vec<f64>>,
    /// The curvature margin of each step and cell per unit of slope \[J\].
    curvature: Vec<Vec<f32>>,
    start_fuel: f64,
}

/// The best lower bound over a search of the price, starting from `guess`
/// \[g/J\] (the DP's co-state as a price, say); `Err` says why no bound can be
/// proven for this problem.
pub fn lower_bound(
    p: &Problem,
    settings: &DpSettings,
    guess: f64,
) -> Result<LowerBound, Unavailable> {
    let mut search = BoundSearch::new(p, settings, guess)?;
    while search.improve()? {}
    Ok(search.best())
}

/// The search of the price for the best bound, one evaluation at a time, so
/// that a certified solve stops it as soon as its bracket is within its
/// tolerance (every evaluated price gives a valid bound; the best one counts).
///
/// `Φ_λ` is concave in `λ`, its slope minus the relaxed path's final surplus:
/// the top is where the surplus changes sign. The search brackets it from the
/// guess, widening, then closes in by regula falsi (Illinois).
pub struct BoundSearch<'a> {
    setup: Setup<'a>,
    settings: DpSettings,
    cell: f64,
    seconds: f64,
    /// The next price to evaluate, `None` when the search is over.
    next: Option<f64>,
    /// The highest price with a surplus ≤ 0 and the lowest with one > 0
    /// (price, surplus; NaN: none yet).
    lo: (f64, f64),
    hi: (f64, f64),
    factor: f64,
    side: i8,
    /// Prices evaluated on the current cell.
    evaluated_at_cell: usize,
    best: LowerBound,
}

impl<'a> BoundSearch<'a> {
    /// The search from `guess` \[g/J\] (0 where the target does not bind; a
    /// fixed fallback where it is not a number ≥ 0); `Err` where no bound can
    /// be proven.
    pub fn new(p: &'a Problem, settings: &DpSettings, guess: f64) -> Result<Self, Unavailable> {
        let t0 = std::time::Instant::now();
        let setup = Setup::new(p, settings, BOUND_CELL)?;
        let price = if guess.is_finite() && guess >= 0.0 {
            guess
        } else {
            FALLBACK_PRICE
        };
        Ok(BoundSearch {
            setup,
            settings: settings.clone(),
            cell: BOUND_CELL,
            seconds: t0.elapsed().as_secs_f64(),
            next: Some(price),
            lo: (f64::NAN, f64::NAN),
            hi: (f64::NAN, f64::NAN),
            factor: PRICE_STEP,
            side: 0,
            evaluated_at_cell: 0,
            best: LowerBound {
                lower_bound_g: f64::NEG_INFINITY,
                ..LowerBound::zero()
            },
        })
    }

    /// The search again on cells half as wide, from the best price so far (the
    /// best bound so far kept: it stays proven); `Ok(false)` when the cell is
    /// already the finest.
    pub fn refine_cell(&mut self) -> Result<bool, Unavailable> {
        if self.cell / 2.0 < BOUND_CELL_MIN * (1.0 - 1e-9) {
            return Ok(false);
        }
        let t = std::time::Instant::now();
        self.cell /= 2.0;
        self.setup = Setup::new(self.setup.p, &self.settings, self.cell)?;
        self.seconds += t.elapsed().as_secs_f64();
        self.next = Some(self.best.price_g_per_j).filter(|x| x.is_finite());
        self.lo = (f64::NAN, f64::NAN);
        self.hi = (f64::NAN, f64::NAN);
        self.factor = PRICE_STEP / 4.0;
        self.side = 0;
        self.evaluated_at_cell = 0;
        Ok(self.next.is_some())
    }

    /// Prices evaluated on the current cells.
    pub fn evaluated_at_cell(&self) -> usize {
        self.evaluated_at_cell
    }

    /// The best bound so far (`−∞` before the first evaluation).
    pub fn best(&self) -> LowerBound {
        self.best.clone()
    }

    /// Evaluates the next price; `Ok(false)` when the search is over (nothing
    /// evaluated).
    pub fn improve(&mut self) -> Result<bool, Unavailable> {
        if self.evaluated_at_cell >= PRICE_EVALUATIONS {
            return Ok(false);
        }
        let Some(price) = self.next else {
            return Ok(false);
        };
        let t = std::time::Instant::now();
        let r = self.setup.value(price)?;
        self.seconds += t.elapsed().as_secs_f64();
        self.evaluated_at_cell += 1;
        let b = &mut self.best;
        b.prices += 1;
        b.evaluations += r.evaluations;
        b.pruned_stages += r.pruned;
        b.seconds = self.seconds;
        if r.value > b.lower_bound_g {
            b.lower_bound_g = r.value;
            b.price_g_per_j = price;
            b.cell_soc = self.cell;
        }
        self.next = self.after(price, r.surplus_j);
        Ok(true)
    }

    /// The price to evaluate after `price`, whose relaxed path ended `h` \[J\]
    /// above the target.
    fn after(&mut self, price: f64, h: f64) -> Option<f64> {
        if h > 0.0 {
            if self.side == 1 {
                self.lo.1 *= 0.5;
            }
            self.hi = (price, h);
            self.side = if self.lo.1.is_nan() { 0 } else { 1 };
        } else {
            if self.side == -1 {
                self.hi.1 *= 0.5;
            }
            self.lo = (price, h);
            self.side = if self.hi.1.is_nan() { 0 } else { -1 };
        }
        let (lo, hi) = (self.lo, self.hi);
        if lo.1.is_nan() {
            // Every surplus so far > 0: a lower price (down to 0, where the
            // target does not bind and Φ_0 is the bound).
            if price == 0.0 {
                return None;
            }
            let lam = price / (1.0 + self.factor);
            self.factor *= 2.0;
            return Some(if lam < 1e-3 * hi.0 { 0.0 } else { lam });
        }
        if hi.1.is_nan() {
            if price == 0.0 {
                // The target binds in the relaxation after all: from a
                // typical price (an equivalence factor of about 2.6).
                return Some(FALLBACK_PRICE);
            }
            let lam = price * (1.0 + self.factor);
            self.factor *= 2.0;
            return Some(lam);
        }
        if lo.1 >= 0.0 || (hi.0 - lo.0) <= PRICE_TOL * hi.0 {
            return None;
        }
        let lam = lo.0 - lo.1 * (hi.0 - lo.0) / (hi.1 - lo.1);
        (lam > lo.0 && lam < hi.0).then_some(lam)
    }
}

impl<'a> Setup<'a> {
    fn new(p: &'a Problem, settings: &DpSettings, cell: f64) -> Result<Self, Unavailable> {
        check_power_limit(p)?;
        let g = Grid::new(p, cell);
        let n = p.steps.len();
        let curvature = (0..n).map(|k| curvature(p, &g, k)).collect();
        let corners = Corners::new(p);
        let drawn = p
            .steps
            .iter()
            .map(|st| {
                st.power_w
                    .iter()
                    .map(|&pw| corners.drawn(pw) * st.dt_s)
                    .collect()
            })
            .collect();
        // Without the engine state no start is charged (a relaxation of the
        // problem with starts), and both states' bounds are the same.
        let start_fuel = if settings.engine_state {
            p.engine_start_fuel_g
        } else {
            0.0
        };
        Ok(Setup {
            p,
            g,
            drawn,
            curvature,
            start_fuel,
        })
    }

    /// `B_0(SoC_init)` of the recursion with the target priced at `price`, the
    /// evaluations made and the stages pruned.
    fn value(&self, price: f64) -> Result<Evaluated, Unavailable> {
        let (p, g) = (self.p, &self.g);
        let n = p.steps.len();
        let (m, cells) = (g.m, g.cells());
        let y_target = g.energy.at(p.soc.final_min);
        // Beyond the grid, the per-step relaxation: each step's least
        // `fuel + λ·(energy it draws)`, the energy drawn at its most favourable
        // SoC ([`Setup::drawn`]), starts dropped; `tail_k − λ·y` bounds Φ_k at
        // any SoC.
        let mut tails = vec![price * y_target; n + 1];
        for k in (0..n).rev() {
            let st = &p.steps[k];
            let least = st
                .fuel_g
                .iter()
                .zip(&self.drawn[k])
                .map(|(&f, &h)| f + price * h)
                .fold(f64::INFINITY, f64::min);
            tails[k] = tails[k + 1] + least;
        }
        // Stage N: −λ·(y − y_T), exactly linear in y.
        let mut next = Stage::new(m, tails[n], price);
        for e in 0..2 {
            for j in 0..m {
                next.l[e][j] = -price * (g.nodes[j].y - y_target);
            }
        }
        for e in 0..2 {
            for j in [0, m - 1] {
                next.l[e][j] = next.l[e][j].min(next.tail_at(g.nodes[j].y));
            }
        }
        let (mut evaluations, mut pruned) = (0u64, 0usize);
        let mut cur = Stage::new(m, 0.0, price);
        // Every stage's bound (f32: it only steers the relaxed path below),
        // for the path whose final energy is the dual function's slope.
        let mut history = vec![0f32; (n + 1) * 2 * m];
        let store = |history: &mut [f32], k: usize, s: &Stage| {
            for e in 0..2 {
                for (h, &v) in history[(k * 2 + e) * m..(k * 2 + e + 1) * m]
                    .iter_mut()
                    .zip(&s.l[e])
                {
                    *h = v as f32;
                }
            }
        };
        store(&mut history, n, &next);
        // T B_{k+1} at every node (or the tail where no candidate is within
        // its limits there) and every cell's dip below its chord, per state.
        let mut tb = [vec![0.0; m], vec![0.0; m]];
        // (One entry more than there are cells, so that the chunks of both
        // arrays pair up: the last node has no cell after it.)
        let mut dip = [vec![0.0; m], vec![0.0; m]];
        for k in (0..n).rev() {
            let st = &p.steps[k];
            let kappa = p.battery.soc_per_amp(st.dt_s);
            let prune = (0..2).all(|e| next.non_increasing(e));
            pruned += usize::from(prune);
            evaluations += (cells * st.len()) as u64;
            cur.tail = tails[k];
            let curv = &self.curvature[k];
            let nxt = &next;
            let tails_k = tails[k];
            let [tb_off, tb_on] = &mut tb;
            let [dip_off, dip_on] = &mut dip;
            // Nodes in chunks, one task each (a chunk's cells are those after
            // each of its nodes), every value computed by one task in a fixed
            // order: the bits do not depend on the thread count.
            let chunk = 16;
            let failed = tb_off
                .par_chunks_mut(chunk)
                .zip(tb_on.par_chunks_mut(chunk))
                .zip(
                    dip_off
                        .par_chunks_mut(chunk)
                        .zip(dip_on.par_chunks_mut(chunk)),
                )
                .enumerate()
                .with_max_len(1)
                .map(|(ci, ((t0, t1), (d0, d1)))| {
                    let mut scratch = Scratch::default();
                    self.chunk(
                        nxt,
                        st,
                        kappa,
                        prune,
                        tails_k,
                        ci * chunk,
                        t0.len(),
                        curv,
                        &mut scratch,
                        |l, tbv, dipv| {
                            (t0[l], t1[l]) = (tbv[0], tbv[1]);
                            if let Some(d) = dipv {
                                (d0[l], d1[l]) = (d[0], d[1]);
                            }
                        },
                    )
                })
                .find_first(Option::is_none);
            if failed.is_some() {
                return Err(Unavailable::NotMonotone { step: k });
            }
            // Each node lowered by the larger dip of its two cells: then on
            // every cell the line between its nodes lies below T B_{k+1}.
            for e in 0..2 {
                for j in 0..m {
                    let left = if j > 0 { dip[e][j - 1] } else { 0.0 };
                    let right = if j < cells { dip[e][j] } else { 0.0 };
                    let v = tb[e][j] - left.max(right);
                    cur.l[e][j] = v - REL_MARGIN * v.abs() - ABS_MARGIN_G;
                }
            }
            // The grid's end nodes no higher than the tail there: B is then
            // continuous where the grid meets the tail (a step between them
            // would be met at its lower side, and carried, by every stage
            // before).
            for e in 0..2 {
                for j in [0, m - 1] {
                    cur.l[e][j] = cur.l[e][j].min(cur.tail_at(g.nodes[j].y));
                }
            }
            std::mem::swap(&mut cur, &mut next);
            store(&mut history, k, &next);
        }
        let y0 = g.energy.at(p.soc.init);
        Ok(Evaluated {
            value: next.eval(g, 0, p.soc.init, y0),
            surplus_j: self.relaxed_surplus(&history, price) - y_target,
            evaluations,
            pruned,
        })
    }

    /// The final energy of the relaxed problem's path at `price`: from
    /// `SoC_init` each step takes the candidate least in fuel, start and the
    /// bound at its next SoC (exact battery step, current limits, no window).
    /// Its excess over the target is the slope of `−Φ_λ` the search follows.
    fn relaxed_surplus(&self, history: &[f32], price: f64) -> f64 {
        let (p, g) = (self.p, &self.g);
        let (m, b) = (g.m, &p.battery);
        let bound = |k: usize, e: usize, x: f64, y: f64| -> f64 {
            match g.of(x) {
                Some(c) => {
                    let row = &history[(k * 2 + e) * m..(k * 2 + e + 1) * m];
                    let (l0, l1) = (f64::from(row[c]), f64::from(row[c + 1]));
                    let (y0, y1) = (g.nodes[c].y, g.nodes[c + 1].y);
                    l0 + (l1 - l0) * ((y - y0) / (y1 - y0))
                }
                None => {
                    let j = if x < g.nodes[0].x { 0 } else { m - 1 };
                    let row = &history[(k * 2 + e) * m..(k * 2 + e + 1) * m];
                    f64::from(row[j]) - price * (y - g.nodes[j].y)
                }
            }
        };
        let (mut x, mut on_prev) = (p.soc.init, false);
        for (k, st) in p.steps.iter().enumerate() {
            let q = Point::at(b, &g.energy, x);
            let kappa = b.soc_per_amp(st.dt_s);
            let mut best: Option<(f64, f64, bool)> = None;
            for c in 0..st.len() {
                let (i, s1) = q.step(b, st.power_w[c], kappa);
                if !(i <= b.current_max_discharge_a && -i <= b.current_max_charge_a) {
                    continue;
                }
                let on = st.engine_on(c);
                let start = if on && !on_prev { self.start_fuel } else { 0.0 };
                let cost = st.fuel_g[c]
                    + start
                    + bound(k + 1, usize::from(on), s1, q.energy_at(&g.energy, s1));
                if best.is_none_or(|(bc, _, _)| cost < bc) {
                    best = Some((cost, s1, on));
                }
            }
            match best {
                Some((_, s1, on)) => {
                    x = s1;
                    on_prev = on;
                }
                None => break,
            }
        }
        g.energy.at(x)
    }

    /// Nodes `j0..j0 + len` of stage k: `T B_{k+1}` at each and the dip of the
    /// cell after it (both previous engine states), handed to `out(l, tb,
    /// dip)`; `None` where the next SoC falls as the SoC rises.
    #[allow(clippy::too_many_arguments)]
    fn chunk(
        &self,
        next: &Stage,
        st: &SolverStep,
        kappa: f64,
        prune: bool,
        tail: f64,
        j0: usize,
        len: usize,
        curv: &[f32],
        scratch: &mut Scratch,
        mut out: impl FnMut(usize, [f64; 2], Option<[f64; 2]>),
    ) -> Option<()> {
        let (p, g) = (self.p, &self.g);
        let b = &p.battery;
        let blocks = [(0, st.n_off), (st.n_off, st.len())];
        let pa = &st.pareto;
        let pareto_blocks = [(0, pa.n_off), (pa.n_off, pa.fuel_g.len())];
        // The chunk's nodes and the one after its last (its last cell's end).
        let last = (j0 + len).min(g.m - 1);
        let nodes = &g.nodes[j0..=last];
        // Per block, the Pareto staircase where (with `prune`) its lowest-power
        // candidate is within the charge limit at every node of the chunk (then
        // every candidate of the block is, and the discharge limit only ever
        // admits less power), and every candidate lands on the grid (where B
        // is non-increasing): then dominance is exact.
        let mut lists: [(&[f64], &[f64]); 2] = [(&[], &[]); 2];
        for (bk, &(s0, s1)) in blocks.iter().enumerate() {
            let free = prune
                && s1 > s0
                && nodes.iter().all(|q| {
                    let (i_lo, x_hi) = q.step(b, st.power_w[s0], kappa);
                    let (_, x_lo) = q.step(b, st.power_w[s1 - 1], kappa);
                    -i_lo <= b.current_max_charge_a
                        && x_lo >= g.nodes[0].x
                        && x_hi <= g.nodes[g.m - 1].x
                });
            lists[bk] = if free {
                let (a0, a1) = pareto_blocks[bk];
                (&pa.fuel_g[a0..a1], &pa.power_w[a0..a1])
            } else {
                (&st.fuel_g[s0..s1], &st.power_w[s0..s1])
            };
        }
        let start = [self.start_fuel, 0.0];
        let mut tb_prev = [f64::INFINITY; 2];
        for (l, q) in nodes.iter().enumerate() {
            let hint = (j0 + l).min(g.m - 2);
            let mut tbv = [f64::INFINITY; 2];
            for (bk, &(fuel, power)) in lists.iter().enumerate() {
                let row = &mut scratch.rows[l % 2][bk];
                row.clear();
                let mut least = f64::INFINITY;
                for (&f, &pw) in fuel.iter().zip(power) {
                    let (i, s1) = q.step(b, pw, kappa);
                    let ok = i <= b.current_max_discharge_a && -i <= b.current_max_charge_a;
                    let y1 = q.energy_at(&g.energy, s1);
                    let value = f + next.eval_near(g, bk, s1, y1, hint);
                    if ok && value < least {
                        least = value;
                    }
                    row.push(At {
                        next: s1,
                        y_next: y1,
                        ok,
                        value,
                    });
                }
                for e in 0..2 {
                    let cost = least + if bk == 1 { start[e] } else { 0.0 };
                    tbv[e] = min(tbv[e], cost);
                }
            }
            // Where no candidate is within its limits at the node, the tail
            // (a bound at any SoC) stands in: the cell's line then starts
            // there, and its dip covers the candidates inside.
            for v in tbv.iter_mut() {
                if *v == f64::INFINITY {
                    *v = tail - next.price * q.y;
                }
            }
            if l > 0 {
                let (r0, r1) = if l % 2 == 1 {
                    let [r0, r1] = &scratch.rows;
                    (r0, r1)
                } else {
                    let [r1, r0] = &scratch.rows;
                    (r0, r1)
                };
                let c = j0 + l - 1;
                let d = self.dip(next, &lists, r0, r1, [tb_prev, tbv], c, f64::from(curv[c]))?;
                out(l - 1, tb_prev, Some(d));
            }
            if l == len && j0 + len < g.m {
                // The chunk's extra node: only its cell's far end.
                break;
            }
            if l + 1 == nodes.len() {
                out(l, tbv, None);
            }
            tb_prev = tbv;
        }
        Some(())
    }

    /// The dip of cell `c` per previous engine state: how far the least over
    /// the cell of every allowed candidate's cost lies below the chord of `T
    /// B_{k+1}` between the cell's ends (`tb[end][state]`), from the
    /// candidates at both ends (`r0`, `r1`).
    #[allow(clippy::too_many_arguments)]
    fn dip(
        &self,
        next: &Stage,
        lists: &[(&[f64], &[f64]); 2],
        r0: &[Vec<At>; 2],
        r1: &[Vec<At>; 2],
        tb: [[f64; 2]; 2],
        c: usize,
        curvature: f64,
    ) -> Option<[f64; 2]> {
        let g = &self.g;
        let rise = [tb[1][0] - tb[0][0], tb[1][1] - tb[0][1]];
        // The least of (cost − chord rise·t) per state, the ends first.
        let mut a = [
            min(tb[0][0], tb[1][0] - rise[0]),
            min(tb[0][1], tb[1][1] - rise[1]),
        ];
        let start = [self.start_fuel, 0.0];
        // The steepest B_{k+1} that an allowed candidate's next SoC meets.
        let mut lip = next.price.abs();
        for bk in 0..2 {
            let fuel = lists[bk].0;
            let extra = if bk == 1 { start } else { [0.0, 0.0] };
            for (i, (u0, u1)) in r0[bk].iter().zip(&r1[bk]).enumerate() {
                if !(u0.ok || u1.ok) {
                    continue;
                }
                if u1.next < u0.next {
                    return None;
                }
                lip = lip.max(next.steepest(g, bk, u0.next, u1.next, c));
                candidate_min(g, next, c, fuel[i], u0, u1, bk, &rise, &extra, &mut a);
            }
        }
        // The affine approximation of a candidate's next energy over the cell
        // errs by at most the measured curvature (with its safety factor),
        // times the steepest slope it meets.
        let margin = CURVATURE_SAFETY * curvature * lip;
        Some([
            (tb[0][0] - a[0]).max(0.0) + margin,
            (tb[0][1] - a[1]).max(0.0) + margin,
        ])
    }
}

/// Per-task buffers: each block's candidates at the last two nodes.
#[derive(Default)]
struct Scratch {
    rows: [[Vec<At>; 2]; 2],
}

/// Lowers `a[e]`, the least over a cell of `T B_{k+1} − rise[e]·t` (`t ∈
/// [0, 1]` the place in the cell by energy) for previous engine state `e`, by
/// one candidate's contribution: its value at both ends and wherever its next
/// SoC crosses a node of stage `k+1` (the next energy taken affine between the
/// ends), `extra[e]` (a start) added.
#[inline]
#[allow(clippy::too_many_arguments)]
fn candidate_min(
    g: &Grid,
    next: &Stage,
    hint: usize,
    f: f64,
    u0: &At,
    u1: &At,
    b: usize,
    rise: &[f64; 2],
    extra: &[f64; 2],
    a: &mut [f64; 2],
) {
    let mut visit = |t: f64, v: f64| {
        for e in 0..2 {
            a[e] = min(a[e], v + extra[e] - rise[e] * t);
        }
    };
    visit(0.0, u0.value);
    visit(1.0, u1.value);
    let span = u1.y_next - u0.y_next;
    if span > 0.0 {
        // Nodes of stage k+1 strictly inside the image (the grid's ends
        // included; B is continuous there, the end nodes no higher than the
        // tail).
        let j0 = match g.of_near(u0.next, hint) {
            Some(c) => c + 1,
            None if u0.next < g.nodes[0].x => 0,
            None => return,
        };
        let j1 = match g.of_near(u1.next, hint) {
            Some(c) => c,
            None if u1.next > g.nodes[g.m - 1].x => g.m - 1,
            None => return,
        };
        for j in j0..=j1 {
            let w = g.nodes[j].x;
            if w > u0.next && w < u1.next {
                let y = g.nodes[j].y;
                visit((y - u0.y_next) / span, f + next.l[b][j]);
            }
        }
    }
}

/// How far, per unit of slope, the energy at the next SoC departs from affine
/// in the energy at the SoC over a cell of step `k` \[J\]: measured at the
/// mid-point of every cell for the step's candidates of extreme power, where
/// the curvature of the drop (which grows with the power) peaks.
fn curvature(p: &Problem, g: &Grid, k: usize) -> Vec<f32> {
    let st = &p.steps[k];
    let b = &p.battery;
    let kappa = b.soc_per_amp(st.dt_s);
    let lo = st.power_w.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = st.power_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (0..g.cells())
        .map(|c| {
            let (q0, q1) = (g.nodes[c], g.nodes[c + 1]);
            let mid = Point::at(b, &g.energy, 0.5 * (q0.x + q1.x));
            let mut worst = 0.0f64;
            for pw in [lo, hi] {
                let y = |q: &Point| g.energy.at(q.step(b, pw, kappa).1);
                let (y0, y1, ym) = (y(&q0), y(&q1), y(&mid));
                // The next energy against the energy, at the mid-point's place.
                let t = (mid.y - q0.y) / (q1.y - q0.y);
                let affine = y0 + t * (y1 - y0);
                worst = worst.max((ym - affine).abs());
            }
            // Rounded up into f32 (a hair above the figure is still a bound).
            (worst * (1.0 + 1e-6) + 1e-30) as f32
        })
        .collect()
}

/// The battery's extreme parameters on each stretch where its tables are
/// linear (and beyond them, where they are constant): the least chemical
/// power a terminal power can draw anywhere, for the tail.
struct Corners {
    /// Per stretch: (Voc max, discharge R min, discharge R max, charge R min,
    /// charge R max).
    stretches: Vec<[f64; 5]>,
    /// How much Voc can change over one step, relative: the energy a step
    /// moves is its chemical power times the step times between `1 − δ` and
    /// `1 + δ` (Voc at the step's start against its mean over the step).
    delta: f64,
}

impl Corners {
    fn new(p: &Problem) -> Self {
        let b = &p.battery;
        let mut xs: Vec<f64> = b
            .voc
            .x()
            .iter()
            .chain(b.r_discharge.x())
            .chain(b.r_charge.x())
            .copied()
            .collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        // The stretches between breakpoints, and the two clamped ends (their
        // values those at the end breakpoints).
        let mut stretches = Vec::new();
        let mut add = |a: f64, z: f64| {
            let at = |x: f64| [b.voc.eval(x), b.r_discharge.eval(x), b.r_charge.eval(x)];
            let (u, v) = (at(a), at(z));
            stretches.push([
                u[0].max(v[0]),
                u[1].min(v[1]),
                u[1].max(v[1]),
                u[2].min(v[2]),
                u[2].max(v[2]),
            ]);
        };
        add(xs[0], xs[0]);
        for w in xs.windows(2) {
            add(w[0], w[1]);
        }
        add(xs[xs.len() - 1], xs[xs.len() - 1]);
        let (v_min, v_slope) = (
            b.voc.y().iter().copied().fold(f64::INFINITY, f64::min),
            b.voc
                .x()
                .windows(2)
                .zip(b.voc.y().windows(2))
                .map(|(x, y)| ((y[1] - y[0]) / (x[1] - x[0])).abs())
                .fold(0.0, f64::max),
        );
        let i_max = b.current_max_discharge_a.max(b.current_max_charge_a);
        let kappa_max = p
            .steps
            .iter()
            .map(|st| b.soc_per_amp(st.dt_s))
            .fold(0.0, f64::max);
        Corners {
            stretches,
            delta: kappa_max * i_max * v_slope / v_min,
        }
    }

    /// The least chemical power terminal power `pw` draws at any SoC (its most
    /// stored, negated, when charging) \[W\], the change of Voc over the step
    /// included: a discharge draws `P + R·i²`, least at the highest Voc and
    /// lowest R (its current smallest); a charge stores `|P| − R·i²`, most at
    /// the lowest loss, `|i|` at least that at the highest Voc and R.
    fn drawn(&self, pw: f64) -> f64 {
        let current = |v: f64, r: f64| 2.0 * pw / (v + (v * v - 4.0 * r * pw).max(0.0).sqrt());
        if pw >= 0.0 {
            let least = self
                .stretches
                .iter()
                .map(|&[v, rd_min, ..]| {
                    let i = current(v, rd_min);
                    pw + rd_min * i * i
                })
                .fold(f64::INFINITY, f64::min);
            least * (1.0 - self.delta)
        } else {
            let most = self
                .stretches
                .iter()
                .map(|&[v, _, _, rc_min, rc_max]| {
                    let i = current(v, rc_max);
                    -pw - rc_min * i * i
                })
                .fold(f64::NEG_INFINITY, f64::max);
            -most * (1.0 + self.delta)
        }
    }
}

/// The bound's assumption that the current limits bind before the power limit
/// `Voc²/4R`: `I ≤ Voc/(2R)` with a margin, checked at the tables' breakpoints
/// (between them Voc and R are linear, beyond them constant), so at any SoC
/// the grid reaches.
fn check_power_limit(p: &Problem) -> Result<(), Unavailable> {
    let b = &p.battery;
    let xs: Vec<f64> = b
        .voc
        .x()
        .iter()
        .chain(b.r_discharge.x())
        .chain(b.r_charge.x())
        .copied()
        .collect();
    for x in xs {
        let voc = b.voc.eval(x);
        for (r, i) in [
            (b.r_discharge.eval(x), b.current_max_discharge_a),
            (b.r_charge.eval(x), b.current_max_charge_a),
        ] {
            if i > 0.9 * voc / (2.0 * r) {
                return Err(Unavailable::PowerLimit {
                    soc: x,
                    limit_w: voc * voc / (4.0 * r),
                });
            }
        }
    }
    Ok(())
}

#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if a.total_cmp(&b) == Ordering::Less {
        a
    } else {
        b
    }
}
