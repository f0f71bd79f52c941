//! What the sections share: the run as they read it ([`Shared`]), the charts
//! they ask for ([`Job`]), the baseline they compare with, and each strategy's
//! colour (the same in every chart, so a reader learns it once).

use std::path::Path;

use plotters::prelude::RGBColor;

use super::cases::Cases;
use super::ReportInput;
use crate::analysis::losses::{self, ModeSplit};
use crate::plot::PlotError;

/// The baseline the thesis compares against.
pub(super) const BASELINE: &str = "rule-cdcs";

/// One chart to draw: its file (relative) and how.
pub(super) type Job<'a> = (
    String,
    Box<dyn Fn(&Path) -> Result<(), PlotError> + Send + Sync + 'a>,
);

/// The document as the sections write it: the markdown, and the charts it
/// links to, drawn after the last section.
#[derive(Default)]
pub(super) struct Doc<'a> {
    /// The markdown so far.
    pub(super) md: String,
    /// The charts the markdown links to.
    pub(super) jobs: Vec<Job<'a>>,
}

/// What every section of the report reads: the run and its cases, sorted.
pub(super) struct Shared<'a> {
    /// The run.
    pub(super) r: &'a ReportInput<'a>,
    /// Its cases, by cycle and strategy.
    pub(super) c: Cases<'a>,
    /// Cycles whose DP ends on the SoC target.
    pub(super) active: Vec<&'a str>,
    /// The strategies scored against the DP.
    pub(super) scored: Vec<&'a str>,
    /// The sweep's `s_sustain`, when it ran.
    pub(super) s_sustain: Option<f64>,
    /// Each finished case's battery figures by operating mode, by cycle and
    /// strategy: the losses and the layout sections both read them.
    splits: Vec<(&'a str, &'a str, ModeSplit)>,
}

impl<'a> Shared<'a> {
    pub(super) fn new(r: &'a ReportInput<'a>) -> Self {
        let c = Cases::new(r.cases, r.model.vehicle.config.battery.soc_final);
        let mut splits = Vec::new();
        for cy in c.cycles() {
            for s in c.strategies() {
                if let Some(t) = c.trajectory(cy, s) {
                    splits.push((cy, s, losses::split(t)));
                }
            }
        }
        Shared {
            active: c.active_cycles(),
            scored: c.scored(),
            s_sustain: r.sweep.map(|s| s.s_sustain),
            splits,
            r,
            c,
        }
    }

    /// The battery figures by mode of a finished case (one with a trajectory).
    pub(super) fn split(&self, cycle: &str, strategy: &str) -> Option<&ModeSplit> {
        self.splits
            .iter()
            .find(|(cy, s, _)| *cy == cycle && *s == strategy)
            .map(|(_, _, m)| m)
    }
}

/// The colour of a strategy: the one palette's ([`crate::plot::strategy_color`]).
pub(super) fn color_of(strategy: &str) -> RGBColor {
    crate::plot::strategy_color(strategy)
}
