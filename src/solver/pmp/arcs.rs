//! The state-constrained shooting: where the one-co-state path rides a limit
//! of the SoC window, the co-state of the constrained problem jumps there
//! (Kim, Cha & Peng, TCST 2011), and the optimum is a sequence of
//! unconstrained two-point problems between the contacts (van Keulen et al.,
//! Automatica 50, 2014): on each arc the co-state is constant (or follows its
//! dynamics), and an arc that meets a limit ends on it.
//!
//! Here, as van Keulen's: the problem is shot with the SoC window relaxed
//! (to [`RELAXED_SOC`]: the same model, the same candidates, only the
//! battery's window wider), so that the path shows where it would leave the
//! window instead of riding it. Where it leaves, the arc is cut at the
//! deepest point outside, and the two parts are shot in turn: the first from
//! the arc's start state to the limit there (one tolerance above the lower
//! limit's margin, two below the upper's: the shooting lands within one
//! tolerance above its target), the second from the state the first left
//! (SoC, engine state, engine temperature: a resumed [`crate::sim::Episode`])
//! to the arc's own end; each part is cut again where it leaves the window.
//! An arc too short to cut ([`MIN_ARC_STEPS`]) is shot on the real window:
//! the battery held on the limit there is a boundary arc. Every accepted arc
//! stays within the real window, so the relaxed runs are the real model's.
//!
//! The result follows each arc's path in turn; `s(t)` in the trajectory is
//! the arc's `s0`. It is `optimal` when every arc's shooting met its end SoC,
//! no arc is a boundary arc, the co-state jumps at every contact with the
//! sign of the constraint's multiplier ([`jump_has_its_sign`], a necessary
//! condition of the optimum), and it burns no more than the one-co-state
//! path; otherwise the (better) path is returned `state_constrained`; where
//! the arcs fail the first shooting's result stands.

use serde::Serialize;

use super::{PmpSolution, PmpStatus, Shooter, Splice, State, SOC_LIMIT_MARGIN};
use crate::error::SimError;
use crate::model::Model;
use crate::sim::SimResult;

/// The relaxed SoC window of the arcs' shooting: wide enough that no path of
/// a cycle meets it, so the path shows where and how far it would leave the
/// real window. Beyond [0, 1] `Voc` and `R` hold their end values (the
/// tables are constant beyond their breakpoints): a device to find the
/// contacts, never a state of an accepted arc.
const RELAXED_SOC: (f64, f64) = (-10.0, 11.0);

/// The shortest arc that is cut again (steps).
const MIN_ARC_STEPS: usize = 10;

/// Deepest nesting of cuts.
const MAX_DEPTH: usize = 32;

/// Relative tolerance of the co-state's jump sign (the shooting's `s0` are
/// converged to about 1e-6; the grid of candidates blurs them more).
const JUMP_RTOL: f64 = 1e-3;

/// Most arcs accepted before a part is cut again (the parts still pending
/// may add up to [`MAX_DEPTH`] more): beyond, the rest is shot as boundary
/// arcs and the result says `state_constrained`.
const MAX_ARCS: usize = 64;

/// A limit of the SoC window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Limit {
    /// `soc_min`.
    Lower,
    /// `soc_max`.
    Upper,
}

/// One arc of the state-constrained solution.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PmpArc {
    /// First step.
    pub start_step: usize,
    /// Step where it ends (exclusive): the next arc's first.
    pub end_step: usize,
    /// The arc's equivalence factor.
    pub s0: f64,
    /// The limit it ends on (`None`: the last arc, which ends at the target).
    pub ends_at: Option<Limit>,
    /// The SoC it was shot to at `end_step`.
    pub soc_target: f64,
    /// The SoC it reached there.
    pub soc_end: f64,
    /// Whether it was shot on the real window (too short to cut: the battery
    /// held on a limit).
    pub boundary: bool,
    /// Simulations of its shooting.
    pub iterations: usize,
}

/// The model with its battery's SoC window relaxed to [`RELAXED_SOC`].
pub(super) fn relaxed(model: &Model) -> Model {
    let mut m = model.clone();
    m.vehicle.battery.soc_min = RELAXED_SOC.0;
    m.vehicle.battery.soc_max = RELAXED_SOC.1;
    m
}

/// The deepest point of `r` outside the real window (`model`'s) after sample
/// `from` up to sample `to`, and the limit it passes.
fn violation(model: &Model, r: &SimResult, from: usize, to: usize) -> Option<(usize, Limit)> {
    let b = &model.vehicle.battery;
    let samples = &r.trajectory.samples;
    let mut worst: Option<(f64, usize, Limit)> = None;
    for (k, sample) in samples
        .iter()
        .enumerate()
        .take(to.min(samples.len() - 1) + 1)
        .skip(from + 1)
    {
        let (depth, limit) = if sample.soc < b.soc_min {
            (b.soc_min - sample.soc, Limit::Lower)
        } else if sample.soc > b.soc_max {
            (sample.soc - b.soc_max, Limit::Upper)
        } else {
            continue;
        };
        if worst.is_none_or(|(d, _, _)| depth > d) {
            worst = Some((depth, k, limit));
        }
    }
    worst.map(|(_, k, l)| (k, l))
}

/// Whether the co-state jumps with the constraint multiplier's sign where
/// `before` ends on a limit and the next arc starts, `s` read from the run's
/// samples on either side of the contact (with the SoC-dependent co-state
/// `s` drifts along an arc): at a lower contact charge before it is worth at
/// least as much as after (`s` does not rise: were it cheaper before,
/// discharging less before and more after would save fuel and keep the SoC
/// above the limit), at an upper contact at most as much. Within
/// [`JUMP_RTOL`] of equal counts as no jump; a missing `s` as a wrong sign.
fn jump_has_its_sign(before: &PmpArc, run: &SimResult) -> bool {
    let Some(limit) = before.ends_at else {
        return true;
    };
    let samples = &run.trajectory.samples;
    let at = |k: usize| samples.get(k).and_then(|s| s.s);
    let (Some(s_before), Some(s_after)) =
        (at(before.end_step.wrapping_sub(1)), at(before.end_step))
    else {
        return false;
    };
    let tol = JUMP_RTOL * s_before.abs().max(s_after.abs());
    match limit {
        Limit::Lower => s_before >= s_after - tol,
        Limit::Upper => s_before <= s_after + tol,
    }
}

/// The SoC an arc ending on `limit` is shot to.
fn arc_target(model: &Model, limit: Limit, tol: f64) -> f64 {
    let b = &model.vehicle.config.battery;
    match limit {
        Limit::Lower => b.soc_min + SOC_LIMIT_MARGIN + tol,
        Limit::Upper => b.soc_max - SOC_LIMIT_MARGIN - 2.0 * tol,
    }
}

/// The state-constrained solution from `start` (on the relaxed model of
/// `relaxed`) to the problem's `target`; `first` (the one-co-state shooting,
/// which rides a limit) where the arcs do not give an `optimal` result of no
/// more fuel.
pub(super) fn shoot_arcs<'a>(
    real: &Shooter<'a>,
    relaxed: &Shooter<'a>,
    start: State<'a>,
    target: f64,
    first: PmpSolution,
) -> Result<PmpSolution, SimError> {
    let n = real.tables.len();
    let mut solver = Arcs {
        real,
        relaxed,
        arcs: Vec::new(),
        history: first.history.clone(),
    };
    let end = solver.solve(start, n, target, None, 0)?;
    let Arcs { arcs, history, .. } = solver;
    if let Some(end) = end {
        let run = end.rebind(real.model).finish("pmp", real.started);
        let residual = run.metrics.soc_final - target;
        if (0.0..=real.tol).contains(&residual)
            && run.metrics.fuel_corrected_g <= first.run.metrics.fuel_corrected_g
        {
            // The co-state's jump at each contact has the multiplier's sign
            // only at true contacts; a cut elsewhere gives a better path
            // than the first shooting's, but not the optimum.
            // A boundary arc (the battery held on a limit by the real
            // window's clipping, at a co-state of its own) is not shown to
            // be the constrained optimum's: the path stands, not the claim.
            let proven =
                arcs.iter().all(|a| !a.boundary) && arcs.iter().all(|a| jump_has_its_sign(a, &run));
            let status = if proven {
                PmpStatus::Optimal
            } else {
                PmpStatus::StateConstrained {
                    steps: super::steps_at_limit(real.model, &run, 0),
                }
            };
            return Ok(PmpSolution {
                status,
                s0: arcs[0].s0,
                lambda0: 0.0
                    - arcs[0].s0 * super::lambda_per_s(real.model, run.trajectory.samples[0].soc),
                iterations: history.len(),
                switch_step: None,
                soc_residual: residual,
                soc_tolerance: real.tol,
                history,
                run,
                solve_s: real.started.elapsed().as_secs_f64(),
                arcs,
            });
        }
    }
    // The first shooting's result as it was (its simulations only: a
    // problem the arcs do not improve reports what it reported before).
    Ok(PmpSolution {
        solve_s: real.started.elapsed().as_secs_f64(),
        ..first
    })
}

/// The recursion's state: both shooters, the arcs accepted so far (in time
/// order) and every simulation's `(s0, SoC at the arc's end)`.
struct Arcs<'s, 'a> {
    real: &'s Shooter<'a>,
    relaxed: &'s Shooter<'a>,
    arcs: Vec<PmpArc>,
    history: Vec<(f64, f64)>,
}

impl<'a> Arcs<'_, 'a> {
    /// Shoots from `state` (relaxed) to step `to`, SoC `target` there, cutting
    /// where the path leaves the real window; the state at `to`, or `None`
    /// where an arc's shooting does not meet its end SoC.
    fn solve(
        &mut self,
        state: State<'a>,
        to: usize,
        target: f64,
        ends_at: Option<Limit>,
        depth: usize,
    ) -> Result<Option<State<'a>>, SimError> {
        let from = state.step();
        let relaxed = self.shoot(self.relaxed, &state, to, target);
        // No constant co-state meets the arc's end on the relaxed window
        // either: a boundary arc.
        let cut = match relaxed {
            Some(sol) => match violation(self.real.model, &sol.run, from, to) {
                None => return self.accept(self.relaxed, state, to, target, ends_at, sol, false),
                cut => cut,
            },
            None => None,
        };
        if let Some((c, limit)) = cut.filter(|_| depth < MAX_DEPTH).filter(|&(c, _)| {
            self.arcs.len() + 2 <= MAX_ARCS && c >= from + MIN_ARC_STEPS && c + MIN_ARC_STEPS <= to
        }) {
            let part_target = arc_target(self.real.model, limit, self.real.tol);
            let Some(mid) = self.solve(state, c, part_target, Some(limit), depth + 1)? else {
                return Ok(None);
            };
            return self.solve(mid, to, target, ends_at, depth + 1);
        }
        // Too short to cut, or no constant co-state reaches its end: on the
        // real window, which holds the battery on its limit (a boundary arc).
        let state = state.rebind(self.real.model);
        let Some(sol) = self.shoot(self.real, &state, to, target) else {
            return Ok(None);
        };
        let end = self.accept(self.real, state, to, target, ends_at, sol, true)?;
        Ok(end.map(|e| e.rebind(self.relaxed.model)))
    }

    /// One arc's shooting, `None` where it fails or misses its end SoC.
    fn shoot(
        &mut self,
        sh: &Shooter<'a>,
        state: &State<'a>,
        to: usize,
        target: f64,
    ) -> Option<PmpSolution> {
        let sol = sh.segment(state, to, target, Vec::new()).ok()?;
        self.history.extend_from_slice(&sol.history);
        let solved = matches!(
            sol.status,
            PmpStatus::Optimal | PmpStatus::Inactive | PmpStatus::StateConstrained { .. }
        );
        (solved && (0.0..=sh.tol).contains(&sol.soc_residual)).then_some(sol)
    }

    /// Records the arc `sol` from `state` to `to` and returns the state its
    /// path leaves there.
    #[allow(clippy::too_many_arguments)]
    fn accept(
        &mut self,
        sh: &Shooter<'a>,
        state: State<'a>,
        to: usize,
        target: f64,
        ends_at: Option<Limit>,
        sol: PmpSolution,
        boundary: bool,
    ) -> Result<Option<State<'a>>, SimError> {
        self.arcs.push(PmpArc {
            start_step: state.step(),
            end_step: to,
            s0: sol.s0,
            ends_at,
            soc_target: target,
            soc_end: sol.run.metrics.soc_final,
            boundary,
            iterations: sol.history.len(),
        });
        let mut follow = sh.policy(sol.s0).with_splice(Splice {
            hi: Vec::new(),
            lo: sol.run.trajectory.path(),
            at: 0,
            edit: None,
            lo_first: false,
        });
        Ok(Some(sh.advance(&state, to, &mut follow)?))
    }
}
