//! The cases of a run by cycle and strategy: the view every section of the
//! report reads them through (and the command line's summary, `run`).

use crate::run::{Case, Row, TARGET_ACTIVE_TOL};
use crate::sim::Trajectory;

/// The cases of a run, indexed by cycle and strategy.
#[derive(Debug, Clone, Copy)]
pub struct Cases<'a> {
    cases: &'a [Case],
    soc_target: f64,
}

impl<'a> Cases<'a> {
    /// Wraps a run's cases; `soc_target` is the vehicle's final-SoC target.
    pub fn new(cases: &'a [Case], soc_target: f64) -> Self {
        Cases { cases, soc_target }
    }

    /// The vehicle's final-SoC target the cases are scored against.
    pub(super) fn soc_target(&self) -> f64 {
        self.soc_target
    }

    /// Every case.
    pub fn all(&self) -> &'a [Case] {
        self.cases
    }

    /// Cycles in run order.
    pub fn cycles(&self) -> Vec<&'a str> {
        unique(self.cases.iter().map(|c| c.row.cycle.as_str()))
    }

    /// Strategies in run order.
    pub fn strategies(&self) -> Vec<&'a str> {
        unique(self.cases.iter().map(|c| c.row.strategy.as_str()))
    }

    /// Strategies other than the DP.
    pub fn scored(&self) -> Vec<&'a str> {
        self.strategies()
            .into_iter()
            .filter(|&s| s != "dp")
            .collect()
    }

    /// The finished (`ok`) row of a case.
    pub fn row(&self, cycle: &str, strategy: &str) -> Option<&'a Row> {
        self.case(cycle, strategy).map(|c| &c.row)
    }

    /// The finished (`ok`) case.
    pub fn case(&self, cycle: &str, strategy: &str) -> Option<&'a Case> {
        self.cases
            .iter()
            .find(|c| c.row.cycle == cycle && c.row.strategy == strategy && c.row.status.is_ok())
    }

    /// The status of a case as the report says it (`not run` without a row).
    pub fn status(&self, cycle: &str, strategy: &str) -> String {
        self.cases
            .iter()
            .find(|c| c.row.cycle == cycle && c.row.strategy == strategy)
            .map_or("not run".to_string(), |c| c.row.status.to_string())
    }

    /// The trajectory of a finished case.
    pub fn trajectory(&self, cycle: &str, strategy: &str) -> Option<&'a Trajectory> {
        self.case(cycle, strategy)
            .and_then(|c| c.trajectory.as_ref())
    }

    /// Whether the cycle's DP ends on the SoC target: the trip is longer than the
    /// electric range, charge is scarce, and a relative gap is meaningful.
    pub fn target_active(&self, cycle: &str) -> bool {
        self.row(cycle, "dp")
            .and_then(|r| r.soc_final)
            .is_some_and(|soc| soc <= self.soc_target + TARGET_ACTIVE_TOL)
    }

    /// The DP's bracket on the cycle as a gap [%]: the optimum lies between
    /// the DP's fuel and this far below it (`100·(m_DP − L)/m_DP`), so a gap
    /// down to minus this is the optimum within the bracket; `None` without a
    /// proven bound.
    pub fn bracket_pct(&self, cycle: &str) -> Option<f64> {
        let r = self.row(cycle, "dp")?;
        let (u, l) = (r.fuel_corrected_g?, r.dp_lower_g?);
        (u > 0.0).then(|| 100.0 * (u - l).max(0.0) / u)
    }

    /// The largest of [`Cases::bracket_pct`] over `cycles`.
    pub fn largest_bracket_pct(&self, cycles: &[&str]) -> Option<f64> {
        cycles
            .iter()
            .filter_map(|c| self.bracket_pct(c))
            .max_by(f64::total_cmp)
    }

    /// Cycles whose DP ends on the target, in run order.
    pub fn active_cycles(&self) -> Vec<&'a str> {
        self.cycles()
            .into_iter()
            .filter(|c| self.target_active(c))
            .collect()
    }

    /// Cycles scored in %: the DP ends on the target and burns at least
    /// [`crate::report::score::MIN_DP_FUEL_G`] (the headline rule, see
    /// [`crate::report::score`]), in run order.
    pub fn pct_cycles(&self) -> Vec<&'a str> {
        self.cycles()
            .into_iter()
            .filter(|c| self.target_active(c) && self.dp_burns_enough(c))
            .collect()
    }

    /// Cycles with a DP result given in grams: within the electric range, or
    /// beyond it with the DP burning less than the minimum.
    pub fn gram_cycles(&self) -> Vec<&'a str> {
        self.cycles()
            .into_iter()
            .filter(|c| {
                self.row(c, "dp").is_some() && !(self.target_active(c) && self.dp_burns_enough(c))
            })
            .collect()
    }

    /// Cycles beyond the electric range whose DP burns less than the minimum
    /// (in the grams table although the DP ends on the target).
    pub fn small_active_cycles(&self) -> Vec<&'a str> {
        self.active_cycles()
            .into_iter()
            .filter(|c| !self.dp_burns_enough(c))
            .collect()
    }

    fn dp_burns_enough(&self, cycle: &str) -> bool {
        self.row(cycle, "dp")
            .and_then(|r| r.fuel_corrected_g)
            .is_some_and(super::score::scored_in_pct)
    }

    /// The headline score of `strategy` over `cycles` (see [`super::score`]).
    pub fn score(&self, strategy: &str, cycles: &[&str]) -> super::score::Score {
        super::score::score(cycles.iter().filter_map(|cy| {
            let dp = self.row(cy, "dp")?.fuel_corrected_g?;
            Some((dp, self.row(cy, strategy).and_then(|r| r.fuel_corrected_g)))
        }))
    }

    /// Cases below the DP's proven lower bound: defects.
    pub fn below_bound(&self) -> Vec<&'a Row> {
        self.cases
            .iter()
            .map(|c| &c.row)
            .filter(|r| r.below_bound)
            .collect()
    }

    /// Cycles with a DP result that ends above the target (within the electric range).
    pub fn inactive_cycles(&self) -> Vec<&'a str> {
        self.cycles()
            .into_iter()
            .filter(|c| self.row(c, "dp").is_some() && !self.target_active(c))
            .collect()
    }
}

/// The distinct names in first-seen order (the run's order, which the
/// report's rows and series follow).
pub(super) fn unique<'a>(it: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for s in it {
        if !out.contains(&s) {
            out.push(s);
        }
    }
    out
}
