//! *Equivalence-factor validation*: the estimates of s (the DP's co-state, the
//! sweep's s_sustain, the s(t) the causal ECMS variants used) against PMP's
//! optimal s0 per trip, and the sweep's s_dis and s_chg beside the thesis's:
//! how close a causal strategy's factor comes to the optimal one.

use std::fmt::Write as _;

use plotters::prelude::{RGBColor, SeriesLabelPosition, BLACK};
use serde::Serialize;

use crate::plot::{self, Chart, Mark};
use crate::report::cases::Cases;
use crate::report::context::{Doc, Shared};
use crate::report::markdown::{chart_path, f, image, md_escape, signed, table};
use crate::report::stats::{change_pct, mean, std_dev};
use crate::run::TARGET_ACTIVE_TOL;
use crate::sim::Trajectory;

/// The thesis's sweep on NEDC (section 6.1): s_dis, s_chg, s_sustain.
pub const THESIS_SWEEP: (f64, f64, f64) = (2.75, 1.85, 2.3);

/// Mean and standard deviation of a strategy's `s` over the steps where it has
/// one; `from_soc` restricts it to steps at or below that SoC (the
/// charge-sustaining phase of a CDCS strategy).
pub fn s_stats(t: &Trajectory, below_soc: Option<f64>) -> Option<(f64, f64)> {
    let steps = t.samples.len().saturating_sub(1);
    let s: Vec<Option<f64>> = t.samples[..steps]
        .iter()
        .filter(|x| below_soc.is_none_or(|b| x.soc <= b))
        .map(|x| x.s)
        .collect();
    Some((mean(s.iter().copied())?, std_dev(s.iter().copied())?))
}

/// One estimate of the equivalence factor on one cycle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FactorEstimate {
    /// What it is.
    pub name: String,
    /// Per active cycle: mean value and spread (standard deviation over the trip).
    pub values: Vec<Option<(f64, f64)>>,
    /// Mean over cycles.
    pub mean: Option<f64>,
    /// Mean within-trip spread.
    pub spread: Option<f64>,
    /// Standard deviation of the per-cycle means across cycles.
    pub across: Option<f64>,
    /// Mean signed error against PMP's s0 [%].
    pub error_pct: Option<f64>,
    /// Largest absolute error against PMP's s0 [%].
    pub max_abs_error_pct: Option<f64>,
}

impl FactorEstimate {
    fn new(name: &str, values: Vec<Option<(f64, f64)>>, reference: &[Option<f64>]) -> Self {
        let errors: Vec<Option<f64>> = values
            .iter()
            .zip(reference)
            .map(|(v, r)| change_pct(v.map(|v| v.0), *r))
            .collect();
        FactorEstimate {
            name: name.to_string(),
            mean: mean(values.iter().map(|v| v.map(|v| v.0))),
            spread: mean(values.iter().map(|v| v.map(|v| v.1))),
            across: std_dev(values.iter().map(|v| v.map(|v| v.0))),
            error_pct: mean(errors.iter().copied()),
            max_abs_error_pct: errors.iter().flatten().map(|e| e.abs()).reduce(f64::max),
            values,
        }
    }
}

/// The equivalence-factor validation over the target-active cycles.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FactorValidation {
    /// The cycles.
    pub cycles: Vec<String>,
    /// PMP's optimal s0 per cycle (the reference).
    pub pmp_s0: Vec<Option<f64>>,
    /// The estimates: the DP co-state as s, the sweep, the ECMS variants.
    pub estimates: Vec<FactorEstimate>,
}

/// Compares the estimates of s with PMP's s0 on each of `cycles` (the report's:
/// those whose DP ends on the target):
/// the DP's co-state converted to s (mean over the trip), the sweep's
/// s_sustain, ecms-blended's s(t), ecms-cdcs's s(t) in its charge-sustaining
/// phase (in charge depletion it is pushed to 0 by design) and aecms's s(t).
pub fn factor_validation(c: &Cases, cycles: &[&str], s_sustain: Option<f64>) -> FactorValidation {
    let pmp_s0: Vec<Option<f64>> = cycles
        .iter()
        .map(|cy| c.row(cy, "pmp").and_then(|r| r.s0))
        .collect();
    let from = |strategy: &str, below: Option<f64>| -> Vec<Option<(f64, f64)>> {
        cycles
            .iter()
            .map(|cy| c.trajectory(cy, strategy).and_then(|t| s_stats(t, below)))
            .collect()
    };
    let mut estimates = vec![FactorEstimate::new(
        "DP co-state as s",
        from("dp", None),
        &pmp_s0,
    )];
    if let Some(s) = s_sustain {
        estimates.push(FactorEstimate::new(
            "sweep s_sustain",
            vec![Some((s, 0.0)); cycles.len()],
            &pmp_s0,
        ));
    }
    let cs_phase = Some(c.soc_target() + TARGET_ACTIVE_TOL);
    for (strategy, below, name) in [
        ("ecms-blended", None, "ecms-blended s(t)"),
        ("ecms-cdcs", cs_phase, "ecms-cdcs s(t) sustaining"),
        ("aecms", None, "aecms s(t)"),
    ] {
        if c.strategies().contains(&strategy) {
            estimates.push(FactorEstimate::new(name, from(strategy, below), &pmp_s0));
        }
    }
    FactorValidation {
        cycles: cycles.iter().map(|s| s.to_string()).collect(),
        pmp_s0,
        estimates,
    }
}

/// The equivalence-factor estimates per cycle against PMP's s0.
fn validation_chart(v: &FactorValidation) -> Chart {
    let mut ch = Chart::new(
        "Equivalence-factor estimates against PMP's s0 (legend: mean error, ± 1 std over the trip, the bars)",
        "Cycle",
        "s [-]",
    );
    ch.x_names = Some(v.cycles.clone());
    let idx = |i: usize| i as f64;
    ch.add(
        "PMP s0 (optimal)",
        v.pmp_s0
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.map(|s| (idx(i), s)))
            .collect(),
        Mark::Bold,
    );
    if let Some(s) = ch.series.last_mut() {
        s.color = plot::strategy_color("pmp");
    }
    // Each estimate a little to the side of the cycle's slot, with its spread
    // over the trip (± one standard deviation) as a bar.
    let n = v.estimates.len().max(1) as f64;
    for (k, e) in v.estimates.iter().enumerate() {
        let offset = 0.5 * ((k as f64 + 0.5) / n - 0.5);
        let (pts, spread): (Vec<(f64, f64)>, Vec<f64>) = e
            .values
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.map(|s| ((idx(i) + offset, s.0), s.1)))
            .unzip();
        ch.add(
            match (e.error_pct, e.spread) {
                (Some(err), Some(sd)) => {
                    // Short enough for the legend beside the plot: mean error, spread.
                    format!("{}: {err:+.1} %, ±{sd:.2}", e.name)
                }
                (Some(err), None) => format!("{}: {err:+.1} %", e.name),
                _ => e.name.clone(),
            },
            pts,
            Mark::Points,
        );
        if let Some(s) = ch.series.last_mut() {
            // Each strategy in its colour; the DP's co-state black, the
            // sweep's s_sustain (not a strategy) grey.
            let first = e.name.split_whitespace().next().unwrap_or("");
            s.color = match first {
                "DP" => BLACK,
                "sweep" => RGBColor(110, 110, 110),
                other => plot::strategy_color(other),
            };
            s.spread = spread;
        }
    }
    // The legend is beside the plot: a small margin only.
    let (lo, hi) = ch
        .series
        .iter()
        .flat_map(|s| {
            s.points.iter().enumerate().map(move |(i, p)| {
                let e = s.spread.get(i).copied().unwrap_or(0.0);
                (p.1 - e, p.1 + e)
            })
        })
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), (a, b)| {
            (l.min(a), h.max(b))
        });
    if lo.is_finite() {
        let span = (hi - lo).max(0.1);
        ch.y_range = Some((lo - 0.05 * span, hi + 0.05 * span));
    }
    ch.legend = Some(SeriesLabelPosition::UpperRight);
    ch
}

pub(in crate::report) fn write<'a>(doc: &mut Doc<'a>, sh: &'a Shared<'a>) {
    let md = &mut doc.md;
    let r = sh.r;
    let c = &sh.c;
    let s_sustain = sh.s_sustain;
    md.push_str("## Equivalence-factor validation\n\n");
    let v = factor_validation(c, &sh.active, s_sustain);
    if v.cycles.is_empty() || v.pmp_s0.iter().all(Option::is_none) {
        md.push_str("Needs PMP and at least one cycle beyond the electric range.\n\n");
    } else {
        md.push_str(
            "PMP's s0 is the optimal constant co-state of each trip (as an equivalence \
             factor, `λ = −s·3600·Q·Voc/Q_lhv`). The estimates: the DP's own co-state along \
             its optimal path converted to s (a check of both solvers), the sweep's \
             s_sustain (one number for every trip), and the s(t) the causal ECMS variants \
             actually used — ecms-cdcs only in its charge-sustaining phase, since in charge \
             depletion its s is driven to 0 on purpose. *Spread* is the standard deviation \
             of s(t) within a trip (averaged over trips), *across* that of the per-trip \
             means; *error* is against PMP's s0.\n\n",
        );
        let head: Vec<String> = [
            "estimate",
            "mean s",
            "spread within trip",
            "across trips",
            "mean error %",
            "max |error| %",
        ]
        .map(String::from)
        .to_vec();
        let mut rows = vec![vec![
            "PMP s0 (reference)".to_string(),
            f(mean(v.pmp_s0.iter().copied()), 3),
            "0".into(),
            f(std_dev(v.pmp_s0.iter().copied()), 3),
            "0".into(),
            "0".into(),
        ]];
        rows.extend(v.estimates.iter().map(|e| {
            vec![
                e.name.clone(),
                f(e.mean, 3),
                f(e.spread, 3),
                f(e.across, 3),
                signed(e.error_pct, 1),
                f(e.max_abs_error_pct, 1),
            ]
        }));
        table(md, &head, &rows);
        let mut head = vec!["cycle".to_string(), "PMP s0".to_string()];
        head.extend(v.estimates.iter().map(|e| e.name.clone()));
        let rows: Vec<Vec<String>> = v
            .cycles
            .iter()
            .enumerate()
            .map(|(i, cy)| {
                let mut row = vec![md_escape(cy), f(v.pmp_s0[i], 3)];
                row.extend(v.estimates.iter().map(|e| {
                    e.values[i].map_or("—".into(), |(m, sd)| format!("{m:.3} ± {sd:.3}"))
                }));
                row
            })
            .collect();
        table(md, &head, &rows);
        let file = chart_path("ef_validation");
        image(md, "equivalence-factor estimates", &file);
        let chart = validation_chart(&v);
        doc.jobs
            .push((file, Box::new(move |p| plot::line_chart(&chart, p))));
    }
    if let Some(sw) = r.sweep {
        let _ = writeln!(
            md,
            "### The sweep ({}, {} constant-s runs from SoC {:.2})\n",
            sw.cycle,
            sw.points.len(),
            sw.soc_start
        );
        md.push_str(
            "Constant-s ECMS runs give (battery energy, fuel energy) points; the slope of \
             the charging runs' line is s_dis, that of the discharging runs' line s_chg, and \
             s_sustain = (s_dis + s_chg)/2 (thesis figure 4.2). The thesis found its values \
             for its own model; ours are the model's.\n\n",
        );
        let head: Vec<String> = ["", "s_dis", "s_chg", "s_sustain"]
            .map(String::from)
            .to_vec();
        let rows = vec![
            vec![
                "this model".into(),
                format!("{:.3}", sw.s_dis),
                format!("{:.3}", sw.s_chg),
                format!("{:.3}", sw.s_sustain),
            ],
            vec![
                "thesis".into(),
                format!("{:.2}", THESIS_SWEEP.0),
                format!("{:.2}", THESIS_SWEEP.1),
                format!("{:.2}", THESIS_SWEEP.2),
            ],
        ];
        table(md, &head, &rows);
        let file = chart_path("sweep");
        image(md, "equivalence-factor sweep", &file);
        let sw = sw.clone();
        doc.jobs.push((
            file,
            Box::new(move |p| crate::analysis::sweep_chart(&sw, p)),
        ));
    }
}
