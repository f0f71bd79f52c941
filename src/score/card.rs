//! The score card: per cycle and overall, the gap to the optimum with its
//! bracket, corrected fuel, final SoC and constraint violations; as JSON
//! (`score.json`) and Markdown (`report.md`).

use serde::Serialize;

use super::testset::{Generated, TestCycle};
use super::ScoreSpec;
use crate::model::Model;
use crate::report::score::{cell, score, scored_in_pct, Score, MIN_DP_FUEL_G};
use crate::run::Case;

/// Final SoC below the target by more than this is a violation [-] (the
/// simulator's and the DP's sums agree far closer).
pub const SOC_TARGET_TOL: f64 = 1e-9;

/// One cycle of the card.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CycleScore {
    /// The cycle.
    pub cycle: String,
    /// How a generated cycle was made (`None`: a standard cycle).
    pub generated: Option<Generated>,
    /// Distance \[km\].
    pub distance_km: f64,
    /// The controller's case: `ok`, `error` (it failed: `reason`),
    /// `cannot_follow` (the car cannot, whatever the control), ….
    pub status: String,
    /// Why the case failed.
    pub reason: Option<String>,
    /// The DP's fuel \[g\] (it ends on or above the target: no correction).
    pub dp_fuel_g: Option<f64>,
    /// The proven lower bound on the optimum \[g\].
    pub dp_lower_g: Option<f64>,
    /// What the DP's row says (no lower bound, not certified).
    pub dp_note: Option<String>,
    /// The controller's fuel \[g\].
    pub fuel_g: Option<f64>,
    /// Its fuel corrected for ending below the SoC target \[g\].
    pub fuel_corrected_g: Option<f64>,
    /// Its final SoC.
    pub soc_final: Option<f64>,
    /// The SoC target.
    pub soc_target: f64,
    /// Corrected fuel − the DP's \[g\].
    pub gap_g: Option<f64>,
    /// The gap to the DP's path [%] (the least the gap to the optimum can be).
    pub gap_pct: Option<f64>,
    /// The gap to the lower bound [%] (the most it can be).
    pub gap_max_pct: Option<f64>,
    /// Whether the cycle counts in the % headline (the DP burns at least
    /// [`MIN_DP_FUEL_G`]; else its gap counts in grams).
    pub scored_in_pct: bool,
    /// Steps of the cycle.
    pub steps: usize,
    /// Wall time of the controller's case \[s\] (the simulation with every
    /// decision; for a process, its start and every message).
    pub runtime_s: f64,
    /// The constraints the controller broke (the battery's limits cannot be:
    /// a choice beyond them fails the case).
    pub violations: Vec<String>,
}

/// The card's overall figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Overall {
    /// Cycles in the test set.
    pub cycles: usize,
    /// Cycles the controller finished.
    pub ok: usize,
    /// Cycles it failed on (crashed, hung, answered what is not a candidate).
    pub failed: Vec<String>,
    /// Cycles the car cannot follow whatever the control (not the controller's).
    pub cannot_follow: Vec<String>,
    /// The headline over the cycles scored in %: the gap of the total
    /// corrected fuel to the DP's total, with mean and max of the cycles.
    pub score: Score,
    /// The same total against the sum of the lower bounds [%]: the gap to the
    /// optimum lies in `score.total_pct ..= total_max_pct`.
    pub total_max_pct: Option<f64>,
    /// The sum of the gaps of the cycles not scored in % \[g\].
    pub gap_g_unscored: f64,
    /// Violations over all cycles.
    pub violations: usize,
    /// Decisions per second of the controller over the finished cycles (the
    /// cases ran on the run's threads, several at once).
    pub steps_per_s: Option<f64>,
    /// Every cycle finished, none failed.
    pub complete: bool,
}

/// The score card.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScoreCard {
    /// The controller's name (`external` for a process).
    pub controller: String,
    /// The command of an external controller.
    pub command: Option<String>,
    /// The vehicle.
    pub vehicle: String,
    /// The test set's seed.
    pub seed: u64,
    /// The standard cycles named as training (left out).
    pub train: Vec<String>,
    /// The DP's first SoC step.
    pub soc_step: f64,
    /// The DP's tolerance [%], when certified to one.
    pub tolerance_pct: Option<f64>,
    /// Start SoC.
    pub soc_init: f64,
    /// Per cycle.
    pub cycles: Vec<CycleScore>,
    /// Overall.
    pub overall: Overall,
}

impl ScoreCard {
    /// The card of a run's `cases` (cycle-major, `dp` then the controller,
    /// in the order of `test`).
    pub fn new(model: &Model, spec: &ScoreSpec, test: &[TestCycle], cases: &[Case]) -> Self {
        let b = &model.vehicle.config.battery;
        let name = spec.controller.name();
        let cycles: Vec<CycleScore> = test
            .iter()
            .zip(cases.chunks(2))
            .map(|(t, pair)| {
                let dp = pair.iter().find(|c| c.row.strategy == "dp").map(|c| &c.row);
                let r = pair.iter().find(|c| c.row.strategy == name).map(|c| &c.row);
                let dp_fuel = dp.filter(|d| d.status.is_ok()).and_then(|d| d.fuel_corrected_g);
                let ok = r.is_some_and(|r| r.status.is_ok());
                let mut violations = Vec::new();
                if let Some(soc) = r.filter(|_| ok).and_then(|r| r.soc_final) {
                    if soc < b.soc_final - SOC_TARGET_TOL {
                        violations.push(format!(
                            "final SoC {soc:.4} below the target {:.4} (the corrected fuel pays the deficit at s_dis)",
                            b.soc_final
                        ));
                    }
                }
                if r.is_some_and(|r| r.below_bound) {
                    violations.push(
                        "DEFECT: corrected fuel below the DP's proven lower bound (a bug of the bound or the model, not a win)".into(),
                    );
                }
                CycleScore {
                    cycle: t.name.clone(),
                    generated: t.generated.clone(),
                    distance_km: t.cycle.distance_m() / 1e3,
                    status: r.map_or("error".into(), |r| r.status.as_str().to_string()),
                    reason: r.filter(|_| !ok).and_then(|r| r.message.clone()),
                    dp_fuel_g: dp_fuel,
                    dp_lower_g: dp.and_then(|d| d.dp_lower_g),
                    dp_note: dp.and_then(|d| d.message.clone()),
                    fuel_g: r.and_then(|r| r.fuel_g),
                    fuel_corrected_g: r.and_then(|r| r.fuel_corrected_g),
                    soc_final: r.and_then(|r| r.soc_final),
                    soc_target: b.soc_final,
                    gap_g: r.and_then(|r| r.gap_g),
                    gap_pct: r.and_then(|r| r.gap_pct),
                    gap_max_pct: r.and_then(|r| r.gap_max_pct),
                    scored_in_pct: dp_fuel.is_some_and(scored_in_pct),
                    steps: t.cycle.steps(),
                    runtime_s: r.map_or(0.0, |r| r.runtime_s),
                    violations,
                }
            })
            .collect();
        let overall = overall(&cycles);
        ScoreCard {
            controller: name.to_string(),
            command: match &spec.controller {
                super::Controller::External(e) => Some(e.command.clone()),
                super::Controller::Strategy { .. } => None,
            },
            vehicle: model.vehicle.config.name.clone(),
            seed: spec.test_set.seed,
            train: spec.test_set.train.clone(),
            soc_step: spec.soc_step,
            tolerance_pct: spec.tolerance.map(|t| t.pct),
            soc_init: b.soc_init,
            cycles,
            overall,
        }
    }

    /// The card as Markdown (`report.md`).
    pub fn markdown(&self) -> String {
        let o = &self.overall;
        let f = |x: Option<f64>, p: usize| x.map_or("—".to_string(), |v| format!("{v:.p$}"));
        let mut md = format!(
            "# Score card: {}\n\n{}Vehicle `{}`, start SoC {:.2}, target ≥ {:.2}. Test set of seed {}: {} cycles{}. \
             Reference: the DP (SoC step {}{}), with its proven lower bound.\n\n",
            self.controller,
            self.command.as_ref().map_or(String::new(), |c| format!("Command: `{c}`.\n\n")),
            self.vehicle,
            self.soc_init,
            self.cycles.first().map_or(0.0, |c| c.soc_target),
            self.seed,
            o.cycles,
            if self.train.is_empty() {
                String::new()
            } else {
                format!(" (trained on, left out: {})", self.train.join(", "))
            },
            self.soc_step,
            self.tolerance_pct.map_or(String::new(), |t| format!(", certified to {t} %")),
        );
        md.push_str("## Overall\n\n");
        md.push_str(&format!(
            "- **Gap to the optimum: {}** over the {} cycle(s) where the DP burns ≥ {MIN_DP_FUEL_G:.0} g \
             (the gap of the total corrected fuel; the optimum lies between the DP's path and its lower \
             bound, so the gap lies in {} … {} %).\n",
            cell(&o.score),
            o.score.cycles,
            f(o.score.total_pct, 2),
            f(o.total_max_pct, 2)
        ));
        md.push_str(&format!(
            "- Cycles where the DP burns less (inside the electric range): {:+.1} g in all.\n",
            o.gap_g_unscored
        ));
        md.push_str(&format!(
            "- Finished {} of {} cycles{}{}.\n- Constraint violations: {}.\n- Controller speed: {} steps/s per case.\n\n",
            o.ok,
            o.cycles,
            if o.failed.is_empty() {
                String::new()
            } else {
                format!("; **failed on {}**", o.failed.join(", "))
            },
            if o.cannot_follow.is_empty() {
                String::new()
            } else {
                format!(
                    "; the car cannot follow {} (no control can)",
                    o.cannot_follow.join(", ")
                )
            },
            o.violations,
            o.steps_per_s.map_or("—".into(), |v| format!("{v:.0}"))
        ));
        md.push_str(
            "## Per cycle\n\n| cycle | km | status | DP g | lower bound g | fuel g | corrected g | SoC end | gap g | gap % (to bound) | violations |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for c in &self.cycles {
            md.push_str(&format!(
                "| {}{} | {:.2} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                c.cycle,
                c.generated
                    .as_ref()
                    .map_or(String::new(), |g| format!(" (like {})", g.like.join("+"))),
                c.distance_km,
                c.status,
                f(c.dp_fuel_g, 1),
                f(c.dp_lower_g, 1),
                f(c.fuel_g, 1),
                f(c.fuel_corrected_g, 1),
                f(c.soc_final, 4),
                c.gap_g.map_or("—".into(), |g| format!("{g:+.1}")),
                match (c.scored_in_pct, c.gap_pct, c.gap_max_pct) {
                    (true, Some(g), Some(m)) => format!("{g:+.2} ({m:+.2})"),
                    (true, Some(g), None) => format!("{g:+.2}"),
                    _ => "— (g)".into(),
                },
                c.violations.len()
            ));
        }
        let failed: Vec<&CycleScore> = self.cycles.iter().filter(|c| c.reason.is_some()).collect();
        if !failed.is_empty() {
            md.push_str("\n## Failures\n\n");
            for c in failed {
                md.push_str(&format!(
                    "- `{}` ({}): {}\n",
                    c.cycle,
                    c.status,
                    c.reason.as_deref().unwrap_or("")
                ));
            }
        }
        let v: Vec<(&str, &String)> = self
            .cycles
            .iter()
            .flat_map(|c| c.violations.iter().map(move |v| (c.cycle.as_str(), v)))
            .collect();
        if !v.is_empty() {
            md.push_str("\n## Violations\n\n");
            for (c, v) in v {
                md.push_str(&format!("- `{c}`: {v}\n"));
            }
        }
        let notes: Vec<(&str, &String)> = self
            .cycles
            .iter()
            .filter_map(|c| c.dp_note.as_ref().map(|n| (c.cycle.as_str(), n)))
            .collect();
        if !notes.is_empty() {
            md.push_str("\n## Notes of the DP\n\n");
            for (c, n) in notes {
                md.push_str(&format!("- `{c}`: {n}\n"));
            }
        }
        md.push_str(
            "\nHow it is scored: every cycle runs the DP and the controller on the same candidate tables and \
             battery step; corrected fuel charges a final SoC below the target at the vehicle's s_dis \
             (no credit above it); a cycle counts in % where the DP burns at least 100 g, in grams \
             below. The generated cycles are in `cycles/` beside this file.\n",
        );
        md
    }
}

fn overall(cycles: &[CycleScore]) -> Overall {
    let scored: Vec<&CycleScore> = cycles.iter().filter(|c| c.scored_in_pct).collect();
    let s = score(scored.iter().map(|c| {
        (
            c.dp_fuel_g.unwrap_or(0.0),
            c.fuel_corrected_g.filter(|_| c.status == "ok"),
        )
    }));
    let (mut lower, mut fuel) = (0.0, 0.0);
    let mut all_bounds = true;
    for c in scored.iter().filter(|c| c.status == "ok") {
        match (c.dp_lower_g, c.fuel_corrected_g) {
            (Some(l), Some(f)) => {
                lower += l;
                fuel += f;
            }
            _ => all_bounds = false,
        }
    }
    let failed: Vec<String> = cycles
        .iter()
        .filter(|c| c.status != "ok" && c.status != "cannot_follow")
        .map(|c| c.cycle.clone())
        .collect();
    Overall {
        cycles: cycles.len(),
        ok: cycles.iter().filter(|c| c.status == "ok").count(),
        complete: failed.is_empty(),
        failed,
        cannot_follow: cycles
            .iter()
            .filter(|c| c.status == "cannot_follow")
            .map(|c| c.cycle.clone())
            .collect(),
        score: s,
        total_max_pct: (all_bounds && lower > 0.0).then(|| 100.0 * (fuel - lower) / lower),
        gap_g_unscored: cycles
            .iter()
            .filter(|c| !c.scored_in_pct && c.status == "ok")
            .filter_map(|c| c.gap_g)
            .sum(),
        violations: cycles.iter().map(|c| c.violations.len()).sum(),
        steps_per_s: {
            let ok = cycles.iter().filter(|c| c.status == "ok");
            let (n, t) = ok.fold((0usize, 0.0), |(n, t), c| (n + c.steps, t + c.runtime_s));
            (t > 0.0).then(|| n as f64 / t)
        },
    }
}
