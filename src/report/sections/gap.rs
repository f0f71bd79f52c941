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
use crate::report::score::{Score, MIN_DP_FUEL_G};

/// A strategy's headline over the cycles scored in % (see
/// [`crate::report::score`]): the gap of its total corrected fuel, the mean
/// and the largest per-cycle gap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GapAverage {
    /// Strategy.
    pub strategy: String,
    /// The headline: gap of the total corrected fuel over the cycles [%].
    pub total_pct: Option<f64>,
    /// Mean of the per-cycle gaps [%].
    pub mean_pct: Option<f64>,
    /// Largest gap [%].
    pub max_pct: Option<f64>,
    /// Cycles with a result (of those scored).
    pub cycles: usize,
}

impl GapAverage {
    /// As a [`Score`].
    pub fn as_score(&self) -> Score {
        Score {
            total_pct: self.total_pct,
            mean_pct: self.mean_pct,
            max_pct: self.max_pct,
            cycles: self.cycles,
        }
    }
}

/// The headline of each scored strategy over `cycles` (the report's: those
/// scored in %).
pub fn gap_averages(c: &Cases, cycles: &[&str]) -> Vec<GapAverage> {
    c.scored()
        .into_iter()
        .map(|s| {
            let sc = c.score(s, cycles);
            GapAverage {
                strategy: s.to_string(),
                total_pct: sc.total_pct,
                mean_pct: sc.mean_pct,
                max_pct: sc.max_pct,
                cycles: sc.cycles,
            }
        })
        .collect()
}

/// The cases below the DP's proven lower bound, as the report's DEFECT
/// section (empty when there are none): what `study` reports the same way.
pub fn defect_section(c: &Cases) -> String {
    let below = c.below_bound();
    if below.is_empty() {
        return String::new();
    }
    let mut md = String::new();
    let _ = writeln!(
        md,
        "## DEFECT: below the DP's proven lower bound\n\n{} case(s) burn less corrected fuel than \
         the proven lower bound on the optimum of their cycle. That cannot happen if the bound \
         and the one candidate table are right: it is a defect, the run exits with status 2, \
         and the gap tables mark these cells **DEFECT**. Please report it with `run.json`.\n",
        below.len()
    );
    let rows: Vec<Vec<String>> = below
        .iter()
        .map(|r| {
            vec![
                md_escape(&r.cycle),
                md_escape(&r.strategy),
                f(r.fuel_corrected_g, 2),
                f(r.dp_lower_g, 2),
                signed(r.gap_pct, 2),
            ]
        })
        .collect();
    table(
        &mut md,
        &[
            "cycle".into(),
            "strategy".into(),
            "corrected g".into(),
            "DP lower bound g".into(),
            "gap to the DP %".into(),
        ],
        &rows,
    );
    md
}

/// Why a strategy has no result on a cycle, for the n/a list under a chart.
fn na_reason(c: &Cases, cycle: &str, strategy: &str) -> String {
    format!("{strategy} on {cycle}: {}", status_of(c, cycle, strategy))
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
            row.extend(c.scored().iter().map(|s| match c.row(cy, s) {
                Some(r) if r.below_bound => {
                    format!("{} **DEFECT**", signed(gap(r), decimals))
                }
                Some(r) => signed(gap(r), decimals),
                // No result: say which status, never a blank.
                None => format!("n/a ({})", status_of(c, cy, s)),
            }));
            row
        })
        .collect()
}

fn status_of(c: &Cases, cycle: &str, strategy: &str) -> String {
    c.status(cycle, strategy)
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
        band: bracket_pct
            .filter(|_| pct)
            .map(|b| (-b, 0.0, format!("DP bracket (optimum ≤ {b:.2} % below)"))),
        y_max,
        title: if pct {
            format!(
                "Gap to the DP optimum, corrected fuel (the DP ends on the SoC target and burns ≥ {MIN_DP_FUEL_G:.0} g)"
            )
        } else {
            format!(
                "Gap to the DP optimum, corrected fuel (within the electric range, or the DP < {MIN_DP_FUEL_G:.0} g)"
            )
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

/// The n/a list under a gap chart: every cycle × strategy without a bar.
fn na_list(md: &mut String, c: &Cases, cycles: &[&str]) {
    let na: Vec<String> = cycles
        .iter()
        .flat_map(|cy| c.scored().into_iter().map(move |s| (*cy, s)))
        .filter(|(cy, s)| c.row(cy, s).is_none())
        .map(|(cy, s)| na_reason(c, cy, s))
        .collect();
    if !na.is_empty() {
        let _ = writeln!(
            md,
            "n/a in the chart (a hatched slot: no result to score; the status says why, \
             see *Every case*): {}.\n",
            md_escape(&na.join("; "))
        );
    }
}

pub(in crate::report) fn write<'a>(doc: &mut Doc<'a>, sh: &'a Shared<'a>) -> Vec<GapAverage> {
    let md = &mut doc.md;
    let c = &sh.c;
    let pct = c.pct_cycles();
    let grams = c.gram_cycles();
    let small = c.small_active_cycles();
    let scored = &sh.scored;
    md.push_str(&defect_section(c));
    md.push_str("## Gap to the optimum\n\n");
    let averages = gap_averages(c, &pct);
    let _ = writeln!(
        md,
        "**The headline rule.** A strategy's figure over several cycles is the gap of its \
         *total* corrected fuel to the DP's total over the same cycles, so that every cycle \
         weighs by its fuel and one cycle cannot tip it; the mean of the per-cycle gaps is \
         shown beside it where the two differ. A cycle is scored in % only where the DP ends \
         on the SoC target and burns at least {MIN_DP_FUEL_G:.0} g; the others (within the \
         electric range, or beyond it by so little that the DP burns less) are given in \
         grams.\n"
    );
    if pct.is_empty() {
        md.push_str(
            "No cycle of this run is scored in % (all are within the electric range, the DP \
             burns less than the minimum, or the DP did not run); see the gap in grams \
             below.\n\n",
        );
    } else {
        let b = &sh.r.model.vehicle.config.battery;
        let _ = writeln!(
            md,
            "{} Gap of the corrected fuel to the DP [%]:\n",
            if b.soc_final >= b.soc_init {
                "A charge-sustaining problem: every cycle must end at or above its start SoC, \
                 so the DP ends on the SoC target on every cycle."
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
        let mut rows = gap_rows(c, &pct, &dp_columns, |r| r.gap_pct, 2);
        // A strategy without a result on a cycle is scored over fewer: say so.
        let of = |a: &GapAverage, m: String| {
            if a.cycles == pct.len() {
                m
            } else {
                format!("{m} ({} of {})", a.cycles, pct.len())
            }
        };
        let blank = || vec![String::new(), String::new(), String::new()];
        let mut total_row = vec!["**total**".to_string()];
        total_row.extend(blank());
        total_row.extend(
            averages
                .iter()
                .map(|a| of(a, format!("**{}**", signed(a.total_pct, 2)))),
        );
        let mut mean_row = vec!["mean".to_string()];
        mean_row.extend(blank());
        mean_row.extend(averages.iter().map(|a| of(a, signed(a.mean_pct, 2))));
        let mut max_row = vec!["max".to_string()];
        max_row.extend(blank());
        max_row.extend(averages.iter().map(|a| signed(a.max_pct, 2)));
        rows.push(total_row);
        rows.push(mean_row);
        rows.push(max_row);
        table(md, &head, &rows);
        md.push_str(
            "**total**: the gap of the strategy's summed corrected fuel to the DP's over the \
             same cycles (the headline); mean: of the per-cycle gaps. \"(k of n)\": the \
             strategy has a result on k of the n cycles (on the others its case did not end \
             `ok`, e.g. a PMP that missed its target: n/a in the table, its status in *Every \
             case*), and both figures are over those k, against the DP on the same k.\n\n",
        );
        if !small.is_empty() {
            let _ = writeln!(
                md,
                "Beyond the electric range but scored in grams (the DP burns less than \
                 {MIN_DP_FUEL_G:.0} g): {}.\n",
                md_escape(&small.join(", "))
            );
        }
        let file = chart_path("gap_pct");
        md.push_str(
            "The grey band is the DP's largest bracket over these cycles: the optimum lies \
             between the DP's fuel and its proven lower bound, so a gap inside the band \
             (PMP's, mostly) may be the optimum itself, and one below it is a defect \
             (marked **DEFECT** in the table, listed above it, exit status 2). Each bar ends \
             in a mark so that one near zero still shows.\n\n",
        );
        image(md, "gap to DP per cycle [%]", &file);
        na_list(md, c, &pct);
        let bars = gap_bars(c, &pct, true, c.largest_bracket_pct(&pct));
        doc.jobs
            .push((file, Box::new(move |p| plot::bar_chart(&bars, p))));
    }
    if !grams.is_empty() {
        let _ = writeln!(
            md,
            "Cycles within the electric range (the DP ends above the target and burns little \
             or no fuel), and any beyond it where the DP burns less than {MIN_DP_FUEL_G:.0} g: \
             the gap in grams of corrected fuel:\n"
        );
        let mut head = vec!["cycle".into(), "km".into(), "DP g".into()];
        head.extend(scored.iter().map(|s| format!("{s} g")));
        let dp_columns: [(RowField, usize); 2] =
            [(|r| r.distance_km, 1), (|r| r.fuel_corrected_g, 1)];
        let rows = gap_rows(c, &grams, &dp_columns, |r| r.gap_g, 1);
        table(md, &head, &rows);
        let file = chart_path("gap_g");
        md.push_str(
            "In the chart, where one strategy's gaps dwarf the others', its bars are cut at \
             1.3 × the next strategy's largest: a cut bar ends in a break mark (two slanted \
             white strokes) and carries its value.\n\n",
        );
        image(md, "gap to DP per cycle [g]", &file);
        na_list(md, c, &grams);
        let bars = gap_bars(c, &grams, false, None);
        doc.jobs
            .push((file, Box::new(move |p| plot::bar_chart(&bars, p))));
    }
    averages
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::{Case, CaseStatus, Row};

    fn row(cycle: &str, strategy: &str, fuel: Option<f64>, status: CaseStatus) -> Case {
        Case {
            row: Row {
                cycle: cycle.into(),
                strategy: strategy.into(),
                status,
                message: None,
                distance_km: Some(10.0),
                fuel_g: fuel,
                fuel_l_per_100km: fuel.map(|f| f / 74.5),
                fuel_corrected_g: fuel,
                soc_final: Some(0.15),
                gap_pct: None,
                gap_g: None,
                dp_lower_g: Some(990.0),
                gap_max_pct: None,
                below_bound: false,
                battery_loss_kj: None,
                ah_throughput: None,
                engine_starts: None,
                ev_share: None,
                s_mean: None,
                s0: None,
                runtime_s: 0.0,
            },
            trajectory: None,
        }
    }

    #[test]
    fn a_strategy_below_the_bound_is_a_defect_section_and_small_cycles_go_to_grams() {
        let mut cases = vec![
            row("a", "dp", Some(1000.0), CaseStatus::Ok),
            row("a", "pmp", Some(980.0), CaseStatus::Ok),
            row("a", "rule-cdcs", Some(1100.0), CaseStatus::Ok),
            // The DP burns 79 g here: beyond the range, but scored in grams.
            row("b", "dp", Some(79.0), CaseStatus::Ok),
            row("b", "pmp", None, CaseStatus::TargetMissed),
            row("b", "rule-cdcs", Some(1240.0), CaseStatus::Ok),
        ];
        cases[1].row.below_bound = true;
        let c = Cases::new(&cases, 0.15);
        let d = defect_section(&c);
        assert!(
            d.starts_with("## DEFECT: below the DP's proven lower bound"),
            "{d}"
        );
        assert!(d.contains("| a | pmp | 980.00 | 990.00 |"), "{d}");
        assert_eq!(c.pct_cycles(), vec!["a"]);
        assert_eq!(c.gram_cycles(), vec!["b"]);
        assert_eq!(c.small_active_cycles(), vec!["b"]);
        let avg = gap_averages(&c, &c.pct_cycles());
        let rule = avg.iter().find(|a| a.strategy == "rule-cdcs").unwrap();
        assert!((rule.total_pct.unwrap() - 10.0).abs() < 1e-9, "{rule:?}");
        assert_eq!(na_reason(&c, "b", "pmp"), "pmp on b: target_missed");
        // No defect: no section.
        let mut fine = cases.clone();
        fine[1].row.below_bound = false;
        assert!(defect_section(&Cases::new(&fine, 0.15)).is_empty());
    }
}
