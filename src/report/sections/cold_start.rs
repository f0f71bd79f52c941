//! *Cold start* (a car with an engine thermal model): per cycle the DP from
//! the run's start temperature and from a hot engine, the fuel the cold start
//! costs, each strategy's gap cold and hot, and per cycle a chart of the
//! engine's temperature and its use against distance (the DP against the
//! others) — where a strategy loses to a cold engine, and whether the optimum
//! warms the engine up early or keeps it off.

use std::fmt::Write as _;

use crate::plot::{self, Chart, Mark};
use crate::report::cases::Cases;
use crate::report::context::{Doc, Shared};
use crate::report::markdown::{chart_path, f, file_stem, image, md_escape, signed, table};
use crate::report::stats::change_pct;
use crate::sim::Trajectory;

/// The engine's temperature \[K\] at every sample against distance \[km\]
/// (samples without one are left out).
fn temperature(t: &Trajectory) -> Vec<(f64, f64)> {
    t.samples
        .iter()
        .filter_map(|x| x.engine_temp_k.map(|k| (x.distance_m / 1e3, k)))
        .collect()
}

/// Cumulative engine-on time \[min\] at every sample against distance \[km\].
fn engine_on_minutes(t: &Trajectory) -> Vec<(f64, f64)> {
    let mut acc = 0.0;
    let mut out = Vec::with_capacity(t.samples.len());
    if let Some(first) = t.samples.first() {
        out.push((first.distance_m / 1e3, 0.0));
    }
    for w in t.samples.windows(2) {
        if w[0].engine_on {
            acc += (w[1].time_s - w[0].time_s) / 60.0;
        }
        out.push((w[1].distance_m / 1e3, acc));
    }
    out
}

/// The two panels of a cycle: temperature, and engine-on time, of every
/// strategy from the run's start, with the hot DP's temperature beside them.
fn panels(cold: &Cases, hot: &Cases, cycle: &str, start_k: f64, hot_k: f64) -> Vec<Chart> {
    let mut temp = Chart::new(
        format!("{cycle}: engine temperature from {start_k:.0} K (DP bold; grey: the DP from {hot_k:.0} K)"),
        "Distance [km]",
        "Engine temperature [K]",
    );
    let mut on = Chart::new(
        format!("{cycle}: cumulative engine-on time from {start_k:.0} K"),
        "Distance [km]",
        "Engine on [min]",
    );
    on.y_from_zero = true;
    temp.legend = None;
    on.legend = Some(plotters::prelude::SeriesLabelPosition::UpperLeft);
    let mut order: Vec<&str> = Vec::new();
    if cold.strategies().contains(&"dp") {
        order.push("dp");
    }
    order.extend(cold.scored());
    for s in order {
        match cold.trajectory(cycle, s) {
            Some(t) => {
                temp.add_strategy(s, s.to_string(), temperature(t), Mark::Line);
                on.add_strategy(s, s.to_string(), engine_on_minutes(t), Mark::Line);
            }
            None => {
                let name = format!("{s}: n/a ({})", cold.status(cycle, s));
                temp.add_strategy(s, name.clone(), Vec::new(), Mark::Line);
                on.add_strategy(s, name, Vec::new(), Mark::Line);
            }
        }
    }
    if let Some(t) = hot.trajectory(cycle, "dp") {
        temp.add(format!("dp from {hot_k:.0} K"), temperature(t), Mark::Line);
        if let Some(last) = temp.series.last_mut() {
            last.color = plotters::prelude::RGBColor(150, 150, 150);
        }
    }
    let width = plot::legend::column_width(on.series.iter().map(|s| s.name.as_str()));
    temp.legend_column = Some(width);
    on.legend_column = Some(width);
    vec![temp, on]
}

/// A strategy's gap on `cycle` [%], or its status where it did not finish.
fn gap(c: &Cases, cycle: &str, strategy: &str) -> String {
    match c.row(cycle, strategy) {
        Some(r) => signed(r.gap_pct, 2),
        None => c.status(cycle, strategy),
    }
}

pub(in crate::report) fn write<'a>(doc: &mut Doc<'a>, sh: &'a Shared<'a>) {
    let r = sh.r;
    let Some(th) = &r.model.vehicle.engine.thermal else {
        return;
    };
    let md = &mut doc.md;
    let start_k = th.temp_start_k;
    md.push_str("## Cold start\n\n");
    let Some(hot_k) = r.hot_start_k.filter(|_| !r.hot.is_empty()) else {
        let _ = writeln!(
            md,
            "This car has an engine thermal model, but the cold-start experiment (every case \
             again from a hot engine) did not run: it runs with the experiments (not \
             `--no-experiments`) when the engine starts below {:.0} K.\n",
            crate::run::HOT_START_K
        );
        return;
    };
    let cold = &sh.c;
    let hot = Cases::new(r.hot, r.model.vehicle.config.battery.soc_final);
    let _ = writeln!(
        md,
        "Every case ran twice: from the run's start temperature ({start_k:.1} K, ambient \
         {:.1} K) and from a hot engine ({hot_k:.0} K), on the same candidate tables; each \
         gap is against the DP of the same start. The cold start's cost is what the optimum \
         pays for it, `DP cold − DP hot` (`hot.csv` has the hot rows).\n",
        th.ambient_k
    );
    let head: Vec<String> = [
        "cycle",
        "DP cold g",
        "DP hot g",
        "cold start g",
        "cold start %",
        "bracket cold %",
        "bracket hot %",
    ]
    .map(String::from)
    .to_vec();
    let cycles = cold.cycles();
    let fuel = |c: &Cases, cy: &str| c.row(cy, "dp").and_then(|r| r.fuel_corrected_g);
    let rows: Vec<Vec<String>> = cycles
        .iter()
        .map(|cy| {
            let (c, h) = (fuel(cold, cy), fuel(&hot, cy));
            vec![
                md_escape(cy),
                f(c, 1),
                f(h, 1),
                f(c.zip(h).map(|(c, h)| c - h), 1),
                signed(change_pct(c, h), 2),
                f(cold.bracket_pct(cy), 2),
                f(hot.bracket_pct(cy), 2),
            ]
        })
        .collect();
    table(md, &head, &rows);
    let scored = cold.scored();
    if !scored.is_empty() {
        md.push_str(
            "Each strategy's gap to the DP of its start, cold / hot [%] (its status where it did \
             not finish):\n\n",
        );
        let mut head = vec!["cycle".to_string()];
        head.extend(scored.iter().map(|s| s.to_string()));
        let rows: Vec<Vec<String>> = cycles
            .iter()
            .map(|cy| {
                let mut row = vec![md_escape(cy)];
                row.extend(
                    scored
                        .iter()
                        .map(|s| format!("{} / {}", gap(cold, cy, s), gap(&hot, cy, s))),
                );
                row
            })
            .collect();
        table(md, &head, &rows);
    }
    md.push_str(
        "The engine's temperature and its cumulative running time against distance, from \
         the run's start, every strategy and the DP (bold), with the DP from the hot start in \
         grey:\n\n",
    );
    for cy in cycles {
        if cold
            .strategies()
            .iter()
            .all(|s| cold.trajectory(cy, s).is_none())
        {
            continue;
        }
        let file = chart_path(&format!("cold_start_{}", file_stem(cy)));
        image(
            md,
            &format!("{}: engine temperature and use", md_escape(cy)),
            &file,
        );
        let charts = panels(cold, &hot, cy, start_k, hot_k);
        doc.jobs.push((
            file,
            Box::new(move |p| plot::panels(&charts, (2, 1), (1100, 430), p)),
        ));
    }
}
