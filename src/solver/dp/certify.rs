//! The certified DP: the DP's path (simulated on the true SoC dynamics, so its
//! fuel is an upper bound of the continuous-SoC optimum) beside a proven lower
//! bound ([`super::bound`]), and refinement until the bracket between them is
//! within a tolerance.
//!
//! Refinement is the iterative DP of Luus: a band of SoC around the best path
//! so far, solved on a grid `REFINE_FACTOR` times finer (the band's grid
//! points only, the rest of the window left out), repeated with the band
//! narrowing around the new path. Its cost per pass is the band's, not the
//! whole window's at the fine spacing; a band leaves paths out, so each pass's
//! path is feasible and its fuel an upper bound — the best one is kept.

use super::super::problem::Problem;
use super::backward::Band;
use super::bound::{BoundSearch, LowerBound, Unavailable};
use super::{solve_in_band, solve_keeping, DpError, DpSettings, DpSolution, DpStatus};

/// Each refinement's grid spacing against the one before.
pub const REFINE_FACTOR: f64 = 4.0;
/// Half-width of a refinement's band in grid steps of the pass before: the
/// finer path may move this far from the coarser one.
pub const BAND_STEPS: f64 = 16.0;
/// The narrowest half-width of a band (SoC).
pub const BAND_MIN: f64 = 0.002;
/// Most refinement passes.
pub const MAX_REFINEMENTS: usize = 5;
/// A refinement pass, or a halving of the bound's cells, is followed by
/// another only when it closed at least this share of what was left of the
/// bracket beyond the tolerance: where the bound's relaxation holds the
/// bracket open (a small battery riding its window, say) the grid cannot
/// close it, and each next step costs more than the last.
pub const WORTHWHILE: f64 = 0.1;
/// Most prices the bound's search evaluates for a solve without a tolerance.
pub const UNREFINED_PRICES: usize = 2;

/// How tight a certified solve's bracket must be: within `pct` % of the lower
/// bound, or within `g` grams (for trips where the optimum burns little).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Relative tolerance \[%\].
    pub pct: f64,
    /// Absolute floor \[g\].
    pub g: f64,
}

impl Tolerance {
    /// The tolerance the issue set for a run: 0.3 % or 2 g (`emsbench run
    /// --tolerance 0.3 --tolerance-g 2`; its floor is a study's default).
    pub const RUN: Tolerance = Tolerance { pct: 0.3, g: 2.0 };

    /// The bracket allowed above lower bound `l` \[g\].
    pub fn allowed_g(&self, l: f64) -> f64 {
        (self.pct / 100.0 * l.abs()).max(self.g)
    }

    /// Both figures finite and > 0 (the absolute floor ≥ 0), or what is wrong.
    pub fn check(&self) -> Result<(), String> {
        if !(self.pct.is_finite() && self.pct > 0.0) {
            return Err(format!(
                "the tolerance must be a number of percent > 0 (0.3 certifies to 0.3 %), got {}",
                self.pct
            ));
        }
        if !(self.g.is_finite() && self.g >= 0.0) {
            return Err(format!(
                "the tolerance's floor in grams must be a number ≥ 0, got {}",
                self.g
            ));
        }
        Ok(())
    }
}

/// What a certified solve reports beside its path.
#[derive(Debug, Clone, PartialEq)]
pub struct Certificate {
    /// The proven lower bound \[g\], or why none is reported.
    pub lower_bound: Result<LowerBound, Unavailable>,
    /// Refinement passes run.
    pub refinements: usize,
    /// The tolerance asked for, if any.
    pub tolerance: Option<Tolerance>,
    /// The grid spacing of the first (uniform) pass.
    pub base_step: f64,
    /// The half-width of the last pass's band (SoC), `None` when the path is
    /// the uniform grid's.
    pub band_half_width: Option<f64>,
}

impl Certificate {
    /// The lower bound \[g\], where one is proven.
    pub fn lower_bound_g(&self) -> Option<f64> {
        self.lower_bound.as_ref().ok().map(|b| b.lower_bound_g)
    }

    /// Why no lower bound is reported.
    pub fn unavailable(&self) -> Option<String> {
        self.lower_bound.as_ref().err().map(ToString::to_string)
    }
}

impl DpSolution {
    /// Fuel of the path minus the lower bound \[g\] (≥ 0 when the bound holds).
    pub fn bracket_g(&self) -> Option<f64> {
        let l = self.certificate.as_ref()?.lower_bound_g()?;
        (self.status == DpStatus::Optimal).then_some(self.fuel_g - l)
    }

    /// [`DpSolution::bracket_g`] in % of the lower bound; `None` where the bound
    /// is not positive.
    pub fn bracket_pct(&self) -> Option<f64> {
        let l = self.certificate.as_ref()?.lower_bound_g()?;
        let b = self.bracket_g()?;
        (l > 0.0).then(|| 100.0 * b / l)
    }

    /// Whether the bracket is within the certificate's tolerance.
    pub fn certified(&self) -> bool {
        let Some(c) = &self.certificate else {
            return false;
        };
        match (c.tolerance, c.lower_bound_g(), self.bracket_g()) {
            (Some(t), Some(l), Some(b)) => b <= t.allowed_g(l),
            _ => false,
        }
    }
}

/// Why a certified solve stopped short of its tolerance because of memory.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the DP's bracket is {bracket_g:.2} g ({bracket_pct:.2} %) above its lower bound after {refinements} refinement(s), beyond the tolerance of {allowed_g:.2} g, and the next refinement would not fit: {memory}")]
pub struct ToleranceUnreachable {
    /// The bracket reached \[g\].
    pub bracket_g: f64,
    /// The same in %.
    pub bracket_pct: f64,
    /// The bracket the tolerance allows \[g\].
    pub allowed_g: f64,
    /// Passes run.
    pub refinements: usize,
    /// The memory refusal.
    pub memory: String,
}

/// Why a certified solve did not finish.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CertifyError {
    /// The first solve was refused (grid, memory).
    #[error(transparent)]
    Solve(#[from] DpError),
    /// The tolerance is not a valid figure.
    #[error("{0}")]
    Tolerance(String),
    /// Memory ran out before the tolerance was met.
    #[error(transparent)]
    Unreachable(#[from] ToleranceUnreachable),
}

/// The DP with its certificate: the uniform solve at `settings.soc_step`, the
/// lower bound, and with a `tolerance` the refinement passes until the bracket
/// is within it (or, where the bound's own relaxation is what is left, until
/// the passes stop improving the path: the solution then says the bracket it
/// reached). `progress(done)` is called after each backward stage of the first
/// pass.
pub fn solve_certified(
    p: &Problem,
    settings: &DpSettings,
    tolerance: Option<Tolerance>,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<DpSolution, CertifyError> {
    if let Some(t) = tolerance {
        t.check().map_err(CertifyError::Tolerance)?;
    }
    let (mut best, coarse) = solve_keeping(p, settings, progress)?;
    let base_step = settings.soc_step;
    let mut search = if best.status != DpStatus::Optimal {
        // No path: nothing to bracket (the problem's infeasibility is the
        // result).
        Err(Unavailable::NoPath)
    } else if best.fuel_g <= 0.0 {
        // A path without fuel: nothing burns less (fuel is never negative).
        Ok(None)
    } else if !settings.battery.is_zero() {
        Err(Unavailable::Weighted)
    } else {
        BoundSearch::new(p, settings, price_guess(p, &best)).map(Some)
    };
    // Each step of the search may still find the bound unproven.
    let improve = |search: &mut Result<Option<BoundSearch>, Unavailable>| {
        advance(search, BoundSearch::improve)
    };
    let refine_cell = |search: &mut Result<Option<BoundSearch>, Unavailable>| {
        advance(search, BoundSearch::refine_cell)
    };
    let bound_of = |search: &Result<Option<BoundSearch>, Unavailable>| match search {
        Ok(Some(s)) => Ok(s.best()),
        Ok(None) => Ok(LowerBound::zero()),
        Err(e) => Err(e.clone()),
    };
    improve(&mut search);
    let mut refinements = 0;
    let mut band_half_width = None;
    let mut step = base_step;
    // The two ways to narrow the bracket, taken in turn while the tolerance is
    // not met: a refinement pass (a lower path) and a price of the bound's
    // search (a higher bound); each stops when it has nothing more to give.
    let (mut refining, mut searching) = (tolerance.is_some(), true);
    let mut turn_refine = true;
    let mut stalls = 0;
    // The bound when its cells were last halved.
    let mut cell_level_start: Option<f64> = None;
    while let Ok(b) = bound_of(&search) {
        let l = b.lower_bound_g;
        match tolerance {
            Some(t) if best.fuel_g - l <= t.allowed_g(l) => break,
            // Without a tolerance the bracket is reported, not refined: the
            // search stops once it is as tight as a run's, or after
            // `UNREFINED_PRICES`.
            None if best.fuel_g - l <= Tolerance::RUN.allowed_g(l)
                || bound_of(&search).is_ok_and(|b| b.prices >= UNREFINED_PRICES) =>
            {
                break
            }
            _ => {}
        }
        refining &= refinements < MAX_REFINEMENTS;
        if !refining && !searching {
            break;
        }
        if turn_refine && refining {
            let half = (BAND_STEPS * step).max(BAND_MIN);
            let fine_step = step / REFINE_FACTOR;
            let band = Band {
                lo: best.soc.iter().map(|s| (s - half).max(p.soc.min)).collect(),
                hi: best.soc.iter().map(|s| (s + half).min(p.soc.max)).collect(),
            };
            let fine = DpSettings {
                soc_step: fine_step,
                keep_cost_to_go: false,
                ..settings.clone()
            };
            let sol = match solve_in_band(p, &fine, &band, &coarse) {
                Ok(sol) => sol,
                Err(DpError::Memory(m)) => {
                    let (u, allowed) = (best.fuel_g, tolerance.map_or(0.0, |t| t.allowed_g(l)));
                    return Err(ToleranceUnreachable {
                        bracket_g: u - l,
                        bracket_pct: if l > 0.0 {
                            100.0 * (u - l) / l
                        } else {
                            f64::INFINITY
                        },
                        allowed_g: allowed,
                        refinements,
                        memory: m.to_string(),
                    }
                    .into());
                }
                Err(e) => return Err(e.into()),
            };
            refinements += 1;
            step = fine_step;
            if sol.status == DpStatus::Optimal && sol.fuel_g < best.fuel_g {
                let gain = best.fuel_g - sol.fuel_g;
                best = sol;
                band_half_width = Some(half);
                stalls = 0;
                // A pass that closes less than `WORTHWHILE` of what is left:
                // the grid is not what holds the bracket open (the bound's
                // relaxation is), and the next pass costs 4× as much.
                let left = best.fuel_g - l - tolerance.map_or(0.0, |t| t.allowed_g(l));
                refining = gain >= WORTHWHILE * left;
            } else {
                // Two finer bands in a row that find no better path: the grid
                // is not what is left of the bracket.
                stalls += 1;
                refining = stalls < 2;
            }
        } else if searching {
            let before = bound_of(&search).map_or(l, |b| b.lower_bound_g);
            searching = improve(&mut search);
            if let (Some(t), Ok(b)) = (tolerance, bound_of(&search)) {
                // A price that closes less than `WORTHWHILE` of what is left,
                // after the first few on these cells: the search has found
                // what this grid gives.
                let left = best.fuel_g - b.lower_bound_g - t.allowed_g(b.lower_bound_g);
                let at_cell = match &search {
                    Ok(Some(s)) => s.evaluated_at_cell(),
                    _ => 0,
                };
                if at_cell >= 3 && b.lower_bound_g - before < WORTHWHILE * left {
                    searching = false;
                }
            }
            if !searching && tolerance.is_some() {
                // The price is found on this grid: the bound's cells halved,
                // unless the last halving closed less than `WORTHWHILE` of
                // what is left (each costs twice the one before).
                let now = bound_of(&search).map_or(l, |b| b.lower_bound_g);
                let left = best.fuel_g - now - tolerance.map_or(0.0, |t| t.allowed_g(now));
                let gain = cell_level_start.map_or(f64::INFINITY, |start| now - start);
                if gain >= WORTHWHILE * left {
                    cell_level_start = Some(now);
                    searching = refine_cell(&mut search);
                }
            }
        }
        turn_refine = !turn_refine;
    }
    let cert = Certificate {
        lower_bound: bound_of(&search),
        refinements,
        tolerance,
        base_step,
        band_half_width,
    };
    if settings.keep_cost_to_go {
        // The uniform pass's history: a band's is ragged.
        best.cost_to_go = Some(coarse.into_cost_to_go(p));
    }
    best.certificate = Some(cert);
    Ok(best)
}

/// The certificate of a path found by another solve of the same problem
/// (the n-state DP's): the lower bound of `p` with its price searched to the
/// end (a path's own equivalence factor, the n-state DP's of a cold engine,
/// is no good start), no refinement.
pub(super) fn bound_of_path(p: &Problem, settings: &DpSettings, sol: &DpSolution) -> Certificate {
    let mut search = if sol.status != DpStatus::Optimal {
        Err(Unavailable::NoPath)
    } else if sol.fuel_g <= 0.0 {
        Ok(None)
    } else if !settings.battery.is_zero() {
        Err(Unavailable::Weighted)
    } else {
        BoundSearch::new(p, settings, price_guess(p, sol)).map(Some)
    };
    while advance(&mut search, BoundSearch::improve) {}
    Certificate {
        lower_bound: match search {
            Ok(Some(s)) => Ok(s.best()),
            Ok(None) => Ok(LowerBound::zero()),
            Err(e) => Err(e),
        },
        refinements: 0,
        tolerance: settings.tolerance,
        base_step: settings.soc_step,
        band_half_width: None,
    }
}

/// One step of the bound's search (`step`: a price, or the cells halved):
/// whether it can go on; a step that finds the bound unproven ends the search
/// with the reason.
fn advance<'a>(
    search: &mut Result<Option<BoundSearch<'a>>, Unavailable>,
    step: impl FnOnce(&mut BoundSearch<'a>) -> Result<bool, Unavailable>,
) -> bool {
    match search {
        Ok(Some(s)) => match step(s) {
            Ok(more) => more,
            Err(e) => {
                *search = Err(e);
                false
            }
        },
        _ => false,
    }
}

/// The price of chemical energy the bound's search starts from \[g/J\]: the DP
/// path's mean equivalence factor over the Voc-weighted energy; 0 where the
/// path ends above the target by more than two grid steps (the target does not
/// bind, and the best price is 0: the concave dual falls from there).
fn price_guess(p: &Problem, sol: &DpSolution) -> f64 {
    let end = sol.soc.last().copied().unwrap_or(p.soc.init);
    if end > p.soc.final_min + 2.0 * sol.soc_step {
        return 0.0;
    }
    let s: Vec<f64> = sol.s.iter().flatten().copied().collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.iter().sum::<f64>() / s.len() as f64 / p.fuel_lhv_j_per_g
}
