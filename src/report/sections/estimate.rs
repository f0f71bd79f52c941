//! *Trip-distance estimate*: ecms-blended rerun with estimates from −30 % to
//! +30 % of the true distance, its gap to the DP against the error: how much a
//! depletion spread by distance loses to a wrong guess of the distance.

use plotters::prelude::{SeriesLabelPosition, BLACK};
use serde::Serialize;

use crate::plot::{self, Chart, Mark};
use crate::report::cases::unique;
use crate::report::context::{Doc, Shared};
use crate::report::markdown::{chart_path, image, md_escape, signed, table};
use crate::report::stats::mean;
use crate::run::EstimatePoint;

/// The trip-distance experiment as a table: per cycle the gap at each error.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EstimateTable {
    /// Estimate errors [%].
    pub errors_pct: Vec<f64>,
    /// Per cycle: name and the gap [%] at each error.
    pub rows: Vec<(String, Vec<Option<f64>>)>,
    /// Mean gap over cycles at each error.
    pub mean: Vec<Option<f64>>,
}

/// Arranges the trip-distance experiment by cycle and error.
pub fn estimate_table(points: &[EstimatePoint]) -> EstimateTable {
    let mut errors: Vec<f64> = Vec::new();
    for p in points {
        if !errors.iter().any(|e| (e - p.error_pct).abs() < 1e-9) {
            errors.push(p.error_pct);
        }
    }
    errors.sort_by(f64::total_cmp);
    let cycles = unique(points.iter().map(|p| p.cycle.as_str()));
    let rows: Vec<(String, Vec<Option<f64>>)> = cycles
        .iter()
        .map(|cy| {
            let gaps = errors
                .iter()
                .map(|e| {
                    points
                        .iter()
                        .find(|p| p.cycle == *cy && (p.error_pct - e).abs() < 1e-9)
                        .and_then(|p| p.gap_pct)
                })
                .collect();
            (cy.to_string(), gaps)
        })
        .collect();
    let mean = (0..errors.len())
        .map(|i| mean(rows.iter().map(|r| r.1[i])))
        .collect();
    EstimateTable {
        errors_pct: errors,
        rows,
        mean,
    }
}

/// The trip-distance experiment: gap against the estimate's error, per cycle.
fn estimate_chart(t: &EstimateTable) -> Chart {
    let mut ch = Chart::new(
        "ecms-blended: gap to DP against the error of the trip-distance estimate",
        "Estimate error [% of the true distance]",
        "Gap to DP [%]",
    );
    for (cycle, gaps) in &t.rows {
        let pts = t
            .errors_pct
            .iter()
            .zip(gaps)
            .filter_map(|(&e, g)| g.map(|g| (e, g)))
            .collect();
        ch.add(cycle.clone(), pts, Mark::Line);
    }
    let pts = t
        .errors_pct
        .iter()
        .zip(&t.mean)
        .filter_map(|(&e, g)| g.map(|g| (e, g)))
        .collect();
    ch.add("mean", pts, Mark::Bold);
    if let Some(s) = ch.series.last_mut() {
        s.color = BLACK;
    }
    ch.y_from_zero = true;
    ch.legend = Some(SeriesLabelPosition::UpperLeft);
    ch
}

pub(in crate::report) fn write<'a>(doc: &mut Doc<'a>, sh: &'a Shared<'a>) {
    let md = &mut doc.md;
    let r = sh.r;
    md.push_str("## Trip-distance estimate\n\n");
    let est = estimate_table(r.estimate);
    if est.rows.is_empty() {
        md.push_str(if r.experiments {
            "Not run: it needs the DP and a cycle beyond the electric range (and is skipped \
             when the run is interrupted).\n\n"
        } else {
            "Not run: the run was started with `--no-experiments`.\n\n"
        });
    } else {
        md.push_str(
            "ecms-blended spreads the charge linearly over the distance it is told the trip \
             will last. Here it is rerun with estimates from −30 % to +30 % of the true \
             distance on every cycle beyond the electric range; the curve is its gap to the \
             DP. Too short an estimate empties the battery early and ends on the engine; too \
             long a one leaves charge unused (which the correction does not refund). The \
             errors are against the true distance: the +0 % column is the true distance, \
             while the gap table's ecms-blended runs with the cycle's own estimate (a \
             trip's is a little short, e.g. trip1's 80 km for 88.1 km: `emsbench cycles`), \
             so the two differ.\n\n",
        );
        let mut head = vec!["cycle".to_string()];
        head.extend(est.errors_pct.iter().map(|e| format!("{e:+.0} %")));
        let mut rows: Vec<Vec<String>> = est
            .rows
            .iter()
            .map(|(cy, gaps)| {
                let mut row = vec![md_escape(cy)];
                row.extend(gaps.iter().map(|g| signed(*g, 2)));
                row
            })
            .collect();
        let mut mean_row = vec!["**mean**".to_string()];
        mean_row.extend(est.mean.iter().map(|g| format!("**{}**", signed(*g, 2))));
        rows.push(mean_row);
        table(md, &head, &rows);
        let file = chart_path("estimate");
        image(md, "gap against the estimate error", &file);
        let chart = estimate_chart(&est);
        doc.jobs
            .push((file, Box::new(move |p| plot::line_chart(&chart, p))));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn estimate_table_orders_errors_and_averages() {
        let p = |cycle: &str, e: f64, gap: f64| EstimatePoint {
            cycle: cycle.into(),
            error_pct: e,
            estimate_km: 0.0,
            fuel_corrected_g: Some(1.0),
            gap_pct: Some(gap),
            soc_final: Some(0.2),
        };
        let t = estimate_table(&[p("a", 10.0, 3.0), p("a", -10.0, 1.0), p("b", 10.0, 5.0)]);
        assert_eq!(t.errors_pct, vec![-10.0, 10.0]);
        assert_eq!(t.rows[0].1, vec![Some(1.0), Some(3.0)]);
        assert_eq!(t.rows[1].1, vec![None, Some(5.0)]);
        assert_eq!(t.mean, vec![Some(1.0), Some(4.0)]);
    }
}
