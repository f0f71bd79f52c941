//! *Per cycle*: SoC, cumulative fuel and accumulated battery losses against
//! distance for every strategy, and s(t) on the cycles beyond the electric
//! range: the paths behind every number of the tables.

use std::fmt::Write as _;

use plotters::prelude::{RGBColor, SeriesLabelPosition};

use crate::model::Model;
use crate::plot::{self, Chart, Mark};
use crate::report::cases::Cases;
use crate::report::context::{Doc, Shared};
use crate::report::markdown::{chart_path, file_stem, image, md_escape};
use crate::sim::Trajectory;

/// Per step the time step [s] of a trajectory (the last sample has none).
fn step_durations(t: &Trajectory) -> impl Iterator<Item = f64> + '_ {
    t.samples.windows(2).map(|w| w[1].time_s - w[0].time_s)
}

/// `∫ rate dt` at every sample against distance [km]; `rate(k, dt)` is what
/// step k adds.
fn cumulative(t: &Trajectory, rate: impl Fn(usize, f64) -> f64) -> Vec<(f64, f64)> {
    let km = |k: usize| t.samples[k].distance_m / 1e3;
    let mut acc = 0.0;
    let mut out = Vec::with_capacity(t.samples.len());
    out.push((km(0), 0.0));
    for (k, dt) in step_durations(t).enumerate() {
        acc += rate(k, dt);
        out.push((km(k + 1), acc));
    }
    out
}

/// Cumulative fuel including start fuel \[g\] at every sample, against distance \[km\].
pub fn cumulative_fuel(t: &Trajectory, start_fuel_g: f64) -> Vec<(f64, f64)> {
    cumulative(t, |k, dt| {
        let start = if t.starts.get(k).copied().unwrap_or(false) {
            start_fuel_g
        } else {
            0.0
        };
        t.samples[k].fuel_gps * dt + start
    })
}

/// Accumulated battery losses `∫ R·i² dt` \[kJ\] against distance \[km\] (thesis eq. 6.7).
pub fn cumulative_loss(t: &Trajectory) -> Vec<(f64, f64)> {
    cumulative(t, |k, dt| t.battery[k].loss_w * dt / 1e3)
}

/// Adds a series in a strategy's colour (the DP drawn bold).
fn add(chart: &mut Chart, strategy: &str, name: String, points: Vec<(f64, f64)>) {
    chart.add_strategy(strategy, name, points, Mark::Line);
}

/// Strategies in drawing order: the DP first, bold, beneath the others (a
/// strategy on the optimum's path, PMP most of all, stays visible on it).
fn drawing_order<'a>(c: &Cases<'a>) -> Vec<&'a str> {
    let mut s = Vec::new();
    if c.strategies().contains(&"dp") {
        s.push("dp");
    }
    s.extend(c.scored());
    s
}

/// The three stacked panels of a cycle: SoC, cumulative fuel and accumulated
/// battery losses against distance, every strategy and the DP.
fn cycle_panels(c: &Cases, model: &Model, cycle: &str) -> Vec<Chart> {
    let start_fuel = model.vehicle.engine.start_fuel_g;
    let target = model.vehicle.config.battery.soc_final;
    let mut soc = Chart::new(
        format!(
            "{cycle}: state of charge (DP = optimum, bold black; grey: SoC target {target:.2})"
        ),
        "Distance [km]",
        "SoC [-]",
    );
    let mut fuel = Chart::new(
        format!("{cycle}: cumulative fuel, starts included (before SoC correction)"),
        "Distance [km]",
        "Fuel [g]",
    );
    let mut loss = Chart::new(
        format!("{cycle}: accumulated battery losses ∫R·i² dt"),
        "Distance [km]",
        "Battery losses [kJ]",
    );
    // One legend, beside the fuel panel; the panels share the strategies'
    // colours and the legend's column, so their distance axes line up.
    soc.legend = None;
    fuel.legend = Some(SeriesLabelPosition::UpperLeft);
    loss.legend = None;
    fuel.y_from_zero = true;
    loss.y_from_zero = true;
    for s in drawing_order(c) {
        let Some(t) = c.trajectory(cycle, s) else {
            // No result: kept in the legend, said as n/a with its status.
            let name = format!("{s}: n/a ({})", c.status(cycle, s));
            add(&mut soc, s, name.clone(), Vec::new());
            add(&mut fuel, s, name.clone(), Vec::new());
            add(&mut loss, s, name, Vec::new());
            continue;
        };
        let fuel_g = c.row(cycle, s).and_then(|r| r.fuel_corrected_g);
        let km = |x: &crate::sim::Sample| x.distance_m / 1e3;
        add(
            &mut soc,
            s,
            s.to_string(),
            t.samples.iter().map(|x| (km(x), x.soc)).collect(),
        );
        add(
            &mut fuel,
            s,
            match fuel_g {
                Some(g) => format!("{s} ({g:.0} g corrected)"),
                None => s.to_string(),
            },
            cumulative_fuel(t, start_fuel),
        );
        add(&mut loss, s, s.to_string(), cumulative_loss(t));
    }
    if let Some(t) = c.strategies().iter().find_map(|s| c.trajectory(cycle, s)) {
        let end = t.samples.last().map_or(1.0, |x| x.distance_m / 1e3);
        soc.add(
            format!("SoC target {target:.2}"),
            vec![(0.0, target), (end, target)],
            Mark::Line,
        );
        if let Some(last) = soc.series.last_mut() {
            last.color = RGBColor(160, 160, 160);
        }
    }
    let width = plot::legend::column_width(fuel.series.iter().map(|s| s.name.as_str()));
    for ch in [&mut soc, &mut fuel, &mut loss] {
        ch.legend_column = Some(width);
    }
    // The SoC target's line is named in the title.
    vec![soc, fuel, loss]
}

/// s(t) of every strategy that has one against the DP's co-state as s and PMP's s0.
fn factor_chart(c: &Cases, cycle: &str, s_sustain: Option<f64>) -> Chart {
    let mut ch = Chart::new(
        format!("{cycle}: equivalence factor s along the trip"),
        "Distance [km]",
        "s [-]",
    );
    let km =
        |t: &Trajectory| -> Vec<f64> { t.samples.iter().map(|x| x.distance_m / 1e3).collect() };
    let mut hi: f64 = 0.0;
    // PMP's constant s0 first, as a wide band the DP's co-state is drawn inside of.
    let mut order = drawing_order(c);
    order.sort_by_key(|&s| s != "pmp");
    for s in order {
        let Some(t) = c.trajectory(cycle, s) else {
            add(
                &mut ch,
                s,
                format!("{s}: n/a ({})", c.status(cycle, s)),
                Vec::new(),
            );
            continue;
        };
        let d = km(t);
        let steps = t.samples.len().saturating_sub(1);
        let pts: Vec<(f64, f64)> = t.samples[..steps]
            .iter()
            .zip(&d)
            .filter_map(|(x, &d)| x.s.map(|s| (d, s)))
            .collect();
        if pts.is_empty() {
            continue;
        }
        hi = pts.iter().map(|p| p.1).fold(hi, f64::max);
        let name = match s {
            "dp" => "DP co-state as s".to_string(),
            "pmp" => match c.row(cycle, s).and_then(|r| r.s0) {
                Some(s0) => format!("PMP's s (wide band; constant s0 = {s0:.3})"),
                None => "PMP's s (wide band)".to_string(),
            },
            _ => s.to_string(),
        };
        add(&mut ch, s, name, pts);
        if let Some(last) = ch.series.last_mut() {
            if s == "pmp" {
                last.mark = Mark::Wide;
            }
        }
    }
    if let (Some(v), Some(first)) = (s_sustain, ch.series.iter().find(|s| !s.points.is_empty())) {
        let x0 = first.points.first().map_or(0.0, |p| p.0);
        let x1 = first.points.last().map_or(1.0, |p| p.0);
        ch.add(
            format!("sweep s_sustain = {v:.3}"),
            vec![(x0, v), (x1, v)],
            Mark::Line,
        );
        if let Some(s) = ch.series.last_mut() {
            // Not a strategy: a grey reference line.
            s.color = RGBColor(110, 110, 110);
        }
    }
    ch.y_range = Some((0.0, (hi * 1.05).clamp(1.0, 8.0)));
    ch.legend = Some(SeriesLabelPosition::LowerRight);
    ch
}

pub(in crate::report) fn write<'a>(doc: &mut Doc<'a>, sh: &'a Shared<'a>) {
    let md = &mut doc.md;
    let r = sh.r;
    let c = &sh.c;
    let s_sustain = sh.s_sustain;
    md.push_str("## Per cycle\n\n");
    md.push_str(
        "SoC, cumulative fuel and accumulated battery losses against distance for every \
         strategy (DP bold, black, drawn beneath the others so that a strategy on its \
         path — PMP most of all — stays visible; the legend beside the fuel panel names \
         the colours of all three, and a strategy without a result is listed there as \
         n/a with its status); for cycles beyond the electric range also the \
         equivalence factor along the trip.\n\n",
    );
    for cy in c.cycles() {
        if c.strategies().iter().all(|s| c.trajectory(cy, s).is_none()) {
            continue;
        }
        let _ = writeln!(md, "### {}\n", md_escape(cy));
        let file = chart_path(&format!("cycle_{}", file_stem(cy)));
        image(md, &format!("{}: SoC, fuel, losses", md_escape(cy)), &file);
        let charts = cycle_panels(c, r.model, cy);
        doc.jobs.push((
            file,
            Box::new(move |p| plot::panels(&charts, (3, 1), (1100, 430), p)),
        ));
        if c.target_active(cy) {
            let file = chart_path(&format!("s_{}", file_stem(cy)));
            image(md, &format!("{}: s(t)", md_escape(cy)), &file);
            let chart = factor_chart(c, cy, s_sustain);
            doc.jobs
                .push((file, Box::new(move |p| plot::line_chart(&chart, p))));
        }
    }
}
