//! The report's charts, built from the run's cases.

use plotters::prelude::{RGBColor, SeriesLabelPosition, BLACK};

use super::tables::{cumulative_fuel, cumulative_loss, Cases, EstimateTable, FactorValidation};
use crate::model::Model;
use crate::plot::{Bars, Chart, MapPanel, Mark, PALETTE};
use crate::sim::Trajectory;
use crate::vehicle::RPM;

/// The colour of a strategy, the same in every chart.
pub fn color_of(strategy: &str) -> RGBColor {
    match strategy {
        "dp" => BLACK,
        "pmp" => PALETTE[9],
        "ecms-blended" => PALETTE[0],
        "ecms-cdcs" => PALETTE[1],
        "aecms" => PALETTE[2],
        "rule-cdcs" => PALETTE[3],
        "ecms-const" => PALETTE[4],
        _ => PALETTE[5],
    }
}

/// Adds a series in a strategy's colour (the DP drawn bold).
fn add(chart: &mut Chart, strategy: &str, name: String, points: Vec<(f64, f64)>) {
    let mark = if strategy == "dp" {
        Mark::Bold
    } else {
        Mark::Line
    };
    chart.add(name, points, mark);
    if let Some(s) = chart.series.last_mut() {
        s.color = color_of(strategy);
    }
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
pub fn cycle_panels(c: &Cases, model: &Model, cycle: &str) -> Vec<Chart> {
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
    // One legend, on the fuel panel (its curves rise from the lower left, so
    // the upper left is free); the panels share the strategies' colours.
    soc.legend = None;
    fuel.legend = Some(SeriesLabelPosition::UpperLeft);
    loss.legend = None;
    fuel.y_from_zero = true;
    loss.y_from_zero = true;
    for s in drawing_order(c) {
        let Some(t) = c.trajectory(cycle, s) else {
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
    vec![soc, fuel, loss]
}

/// s(t) of every strategy that has one against the DP's co-state as s and PMP's s0.
pub fn factor_chart(c: &Cases, cycle: &str, s_sustain: Option<f64>) -> Chart {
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
            match s {
                "pmp" => {
                    last.mark = Mark::Wide;
                    last.color = RGBColor(175, 175, 175);
                }
                "dp" => last.mark = Mark::Line,
                _ => {}
            }
        }
    }
    if let (Some(v), Some(first)) = (s_sustain, ch.series.first()) {
        let x0 = first.points.first().map_or(0.0, |p| p.0);
        let x1 = first.points.last().map_or(1.0, |p| p.0);
        ch.add(
            format!("sweep s_sustain = {v:.3}"),
            vec![(x0, v), (x1, v)],
            Mark::Line,
        );
        if let Some(s) = ch.series.last_mut() {
            s.color = PALETTE[4];
        }
    }
    ch.y_range = Some((0.0, (hi * 1.05).clamp(1.0, 8.0)));
    ch.legend = Some(SeriesLabelPosition::LowerRight);
    ch
}

/// The reference line of a vehicle's engine map: a series genset's
/// best-efficiency line (engine and generator), or the engine's own (rpm, Nm).
pub fn best_line(model: &crate::model::Model) -> (String, Vec<(f64, f64)>) {
    let v = &model.vehicle;
    match &model.powertrain {
        crate::powertrain::Powertrain::Series(s) => (
            "genset best-efficiency line".to_string(),
            s.line
                .iter()
                .filter(|g| g.power_w > 0.0)
                .map(|g| (g.engine_radps / RPM, g.engine_torque_nm))
                .collect(),
        ),
        _ => (
            "engine best-efficiency line".to_string(),
            v.engine
                .best_efficiency_line(60)
                .into_iter()
                .map(|(w, t)| (w / RPM, t))
                .collect(),
        ),
    }
}

/// Engine-on operating points of every strategy on a cycle, with the map's
/// reference line.
/// Each panel's title gives the points' mean distance to the engine's own
/// best-efficiency line at equal power (in speed and in fuel).
pub fn map_panels(
    c: &Cases,
    cycle: &str,
    line: &Option<(String, Vec<(f64, f64)>)>,
    engine: &crate::vehicle::Engine,
) -> Vec<MapPanel> {
    c.strategies()
        .into_iter()
        .filter_map(|s| {
            let t = c.trajectory(cycle, s)?;
            let points: Vec<(f64, f64)> = t
                .points
                .iter()
                .filter(|p| p.engine_on)
                .map(|p| (p.engine_radps / RPM, p.engine_torque_nm))
                .collect();
            let si: Vec<(f64, f64)> = points.iter().map(|&(n, t)| (n * RPM, t)).collect();
            let distance =
                engine
                    .distance_to_best_line(&si)
                    .map_or(String::new(), |(dw, extra)| {
                        format!(
                            " (mean {:.0} rpm from the best line, {:+.1} % fuel)",
                            dw / RPM,
                            100.0 * extra
                        )
                    });
            Some(MapPanel {
                title: format!("{cycle}: {s}: engine-on points{distance}"),
                points,
                line: line.clone(),
            })
        })
        .collect()
}

/// Traction power below which a step counts as neither machine driving [W].
const TRACTION_MIN_W: f64 = 1e3;

/// Which machine drives, on the speed profile (thesis figure 6.1): a step is
/// "EM" when the electric machines deliver at least twice the engine's shaft
/// power, "ICE" for the reverse, "both" otherwise.
pub fn machine_use_panels(c: &Cases, cycle: &str) -> Vec<Chart> {
    c.strategies()
        .into_iter()
        .filter_map(|s| {
            let t = c.trajectory(cycle, s)?;
            let mut ch = Chart::new(
                format!("{cycle}: {s}: which machine drives"),
                "Distance [km]",
                "Speed [km/h]",
            );
            let (mut em, mut ice, mut both) = (Vec::new(), Vec::new(), Vec::new());
            for (x, p) in t.samples.iter().zip(&t.points) {
                let e = p.electric_traction_w();
                let i = (p.engine_torque_nm * p.engine_radps).max(0.0);
                if e + i < TRACTION_MIN_W {
                    continue;
                }
                let pt = (x.distance_m / 1e3, x.speed_mps * 3.6);
                if e >= 2.0 * i {
                    em.push(pt);
                } else if i >= 2.0 * e {
                    ice.push(pt);
                } else {
                    both.push(pt);
                }
            }
            ch.add(
                "speed",
                t.samples
                    .iter()
                    .map(|x| (x.distance_m / 1e3, x.speed_mps * 3.6))
                    .collect(),
                Mark::Line,
            );
            ch.series[0].color = RGBColor(200, 200, 200);
            for (name, pts, color) in [
                ("EM ≥ 2 × ICE", em, PALETTE[0]),
                ("ICE ≥ 2 × EM", ice, PALETTE[3]),
                ("both (neither twice the other)", both, PALETTE[4]),
            ] {
                // The counts say it when a class is empty (as "both" usually is:
                // the machines rarely share the traction power evenly).
                ch.add(format!("{name}: {} steps", pts.len()), pts, Mark::Dots);
                if let Some(last) = ch.series.last_mut() {
                    last.color = color;
                }
            }
            ch.y_from_zero = true;
            ch.legend = Some(SeriesLabelPosition::UpperLeft);
            Some(ch)
        })
        .collect()
}

/// The gap bars per cycle and strategy: in % (with the DP's grid tolerance as
/// a band, `tolerance_pct`) or in grams. Where one strategy's bars dwarf the
/// others' (its largest is more than 3 × the next strategy's), the axis stops
/// at 1.3 × the next one's and the cut bars carry their values.
pub fn gap_bars(c: &Cases, cycles: &[&str], pct: bool, tolerance_pct: f64) -> Bars {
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
        band: pct.then(|| {
            (
                -tolerance_pct,
                tolerance_pct,
                format!("DP grid tolerance ±{tolerance_pct:.2} %"),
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

/// The trip-distance experiment: gap against the estimate's error, per cycle.
pub fn estimate_chart(t: &EstimateTable) -> Chart {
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

/// The equivalence-factor estimates per cycle against PMP's s0.
pub fn validation_chart(v: &FactorValidation) -> Chart {
    let mut ch = Chart::new(
        "Equivalence-factor estimates against PMP's s0 (bars: ± 1 std over the trip)",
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
        s.color = BLACK;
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
                    format!("{} (mean {err:+.1} %, ±{sd:.2} within a trip)", e.name)
                }
                (Some(err), None) => format!("{} (mean {err:+.1} %)", e.name),
                _ => e.name.clone(),
            },
            pts,
            Mark::Points,
        );
        if let Some(s) = ch.series.last_mut() {
            s.color = PALETTE[k % PALETTE.len()];
            s.spread = spread;
        }
    }
    // Head room above the points for the legend.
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
        ch.y_range = Some((lo - 0.05 * span, hi + 0.45 * span));
    }
    ch.legend = Some(SeriesLabelPosition::UpperRight);
    ch
}
