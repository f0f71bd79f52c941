//! *Gap to the optimum*, the benchmark's headline: each scored strategy's
//! corrected fuel against the DP's. In % on the cycles where the DP ends on the
//! SoC target; in grams on those within the electric range, where the DP burns
//! little or nothing and a relative gap would divide by almost zero. Its
//! averages are also the report's result ([`crate::report::Report::gap_averages`]).

use std::fmt::Write as _;

use plotters::prelude::RGBColor;
use serde::Serialize;

use crate::plot::{self, Bars};
use crate::report::cases::Cases;
use crate::report::context::{color_of, Doc, Shared};
use crate::report::markdown::{chart_path, f, image, md_escape, signed, table};
use crate::report::stats::mean;

/// A strategy's average gap over the cycles whose DP ends on the target.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GapAverage {
    /// Strategy.
    pub strategy: String,
    /// Mean gap [%].
    pub mean_pct: Option<f64>,
    /// Largest gap [%].
    pub max_pct: Option<f64>,
    /// Cycles averaged.
    pub cycles: usize,
}

/// Mean and largest gap of each scored strategy over `cycles` (the report's:
/// those whose DP ends on the target).
pub fn gap_averages(c: &Cases, cycles: &[&str]) -> Vec<GapAverage> {
    c.scored()
        .into_iter()
        .map(|s| {
            let gaps: Vec<Option<f64>> = cycles
                .iter()
                .map(|cy| c.row(cy, s).and_then(|r| r.gap_pct))
                .collect();
            GapAverage {
                strategy: s.to_string(),
                mean_pct: mean(gaps.iter().copied()),
                max_pct: gaps.iter().flatten().copied().reduce(f64::max),
                cycles: gaps.iter().flatten().count(),
            }
        })
        .collect()
}

/// A figure of a summary row.
type RowField = fn(&crate::run::Row) -> Option<f64>;

/// Rows of a gap table: the cycle, the DP's `dp_columns` (with their decimals),
/// then every scored strategy's `gap` (signed, `decimals`).
fn gap_rows(
    c: &Cases,
    cycles: &[&str],
    dp_columns: &[(RowField, usize)],
    gap: RowField,
    decimals: usize,
) -> Vec<Vec<String>> {
    cycles
        .iter()
        .map(|cy| {
            let dp = c.row(cy, "dp");
            let mut row = vec![md_escape(cy)];
            row.extend(
                dp_columns
                    .iter()
                    .map(|&(field, p)| f(dp.and_then(field), p)),
            );
            row.extend(
                c.scored()
                    .iter()
                    .map(|s| signed(c.row(cy, s).and_then(gap), decimals)),
            );
            row
        })
        .collect()
}

/// The gap bars per cycle and strategy: in % (with the DP's largest bracket
/// as a band below zero, `bracket_pct`) or in grams. Where one strategy's bars dwarf the
/// others' (its largest is more than 3 × the next strategy's), the axis stops
/// at 1.3 × the next one's and the cut bars carry their values.
fn gap_bars(c: &Cases, cycles: &[&str], pct: bool, bracket_pct: Option<f64>) -> Bars {
    let series: Vec<(String, Vec<Option<f64>>, RGBColor)> = c
        .scored()
        .into_iter()
        .map(|s| {
            let v = cycles
                .iter()
                .map(|cy| {
                    c.row(cy, s)
                        .and_then(|r| if pct { r.gap_pct } else { r.gap_g })
                })
                .collect();
            (s.to_string(), v, color_of(s))
        })
        .collect();
    let mut peaks: Vec<f64> = series
        .iter()
        .map(|(_, v, _)| v.iter().flatten().copied().fold(0.0, f64::max))
        .collect();
    peaks.sort_by(|a, b| b.total_cmp(a));
    let y_max = match peaks.as_slice() {
        [a, b, ..] if *b > 0.0 && *a > 3.0 * b => Some(1.3 * b),
        _ => None,
    };
    Bars {
        band: bracket_pct.filter(|_| pct).map(|b| {
            (
                -b,
                0.0,
                format!("DP bracket: the optimum lies within {b:.2} % below the DP"),
            )
        }),
        y_max,
        title: if pct {
            "Gap to the DP optimum, corrected fuel (cycles where the DP ends on the SoC target)"
                .into()
        } else {
            "Gap to the DP optimum, corrected fuel (cycles within the electric range)".into()
        },
        x_label: "Cycle".into(),
        y_label: if pct {
            "Gap to DP [%]".into()
        } else {
            "Gap to DP [g]".into()
        },
        groups: cycles.iter().map(|s| s.to_string()).collect(),
        series,
    }
}

pub(in crate::report) fn write<'a>(doc: &mut Doc<'a>, sh: &'a Shared<'a>) -> Vec<GapAverage> {
    let md = &mut doc.md;
    let c = &sh.c;
    let active = &sh.active;
    let inactive = &sh.inactive;
    let scored = &sh.scored;
    md.push_str("## Gap to the optimum\n\n");
    let averages = gap_averages(c, active);
    if active.is_empty() {
        md.push_str(
            "No cycle of this run ends on the SoC target under the DP (all are within the \
             electric range, or the DP did not run), so there is no relative gap; see the \
             gap in grams below.\n\n",
        );
    } else {
        let b = &sh.r.model.vehicle.config.battery;
        let _ = writeln!(
            md,
            "{} Gap of the corrected fuel to the DP [%]:\n",
            if b.soc_final >= b.soc_init {
                "A charge-sustaining problem: every cycle must end at or above its start SoC, \
                 so every cycle is scored (the DP ends on the SoC target)."
            } else {
                "Cycles longer than the electric range (the DP ends on the SoC target)."
            }
        );
        let mut head = vec![
            "cycle".into(),
            "km".into(),
            "DP g".into(),
            "DP L/100 km".into(),
        ];
        head.extend(scored.iter().map(|s| format!("{s} %")));
        let dp_columns: [(RowField, usize); 3] = [
            (|r| r.distance_km, 1),
            (|r| r.fuel_corrected_g, 1),
            (|r| r.fuel_l_per_100km, 2),
        ];
        let mut rows = gap_rows(c, active, &dp_columns, |r| r.gap_pct, 2);
        let mut mean_row = vec![
            "**mean**".into(),
            String::new(),
            String::new(),
            String::new(),
        ];
        // A strategy that failed on a cycle is averaged over fewer: say so.
        mean_row.extend(averages.iter().map(|a| {
            let m = format!("**{}**", signed(a.mean_pct, 2));
            if a.cycles == active.len() {
                m
            } else {
                format!("{m} ({} of {})", a.cycles, active.len())
            }
        }));
        let mut max_row = vec!["max".into(), String::new(), String::new(), String::new()];
        max_row.extend(averages.iter().map(|a| signed(a.max_pct, 2)));
        rows.push(mean_row);
        rows.push(max_row);
        table(md, &head, &rows);
        let file = chart_path("gap_pct");
        md.push_str(
            "The grey band is the DP's largest bracket over these cycles: the optimum lies \
             between the DP's fuel and its proven lower bound, so a gap inside the band \
             (PMP's, mostly) may be the optimum itself, and one below it would be a defect \
             (flagged in the tables). Each bar ends in a mark so that one near zero still \
             shows.\n\n",
        );
        image(md, "gap to DP per cycle [%]", &file);
        let bars = gap_bars(c, active, true, c.largest_bracket_pct(active));
        doc.jobs
            .push((file, Box::new(move |p| plot::bar_chart(&bars, p))));
    }
    if !inactive.is_empty() {
        md.push_str(
            "Cycles within the electric range: the DP ends above the target and burns little \
             or no fuel, so the gap is given in grams of corrected fuel:\n\n",
        );
        let mut head = vec!["cycle".into(), "km".into(), "DP g".into()];
        head.extend(scored.iter().map(|s| format!("{s} g")));
        let dp_columns: [(RowField, usize); 2] =
            [(|r| r.distance_km, 1), (|r| r.fuel_corrected_g, 1)];
        let rows = gap_rows(c, inactive, &dp_columns, |r| r.gap_g, 1);
        table(md, &head, &rows);
        let file = chart_path("gap_g");
        md.push_str(
            "In the chart, where one strategy's gaps dwarf the others', its bars are cut at \
             1.3 × the next strategy's largest and carry their value (↑).\n\n",
        );
        image(md, "gap to DP per cycle [g]", &file);
        let bars = gap_bars(c, inactive, false, None);
        doc.jobs
            .push((file, Box::new(move |p| plot::bar_chart(&bars, p))));
    }
    averages
}
