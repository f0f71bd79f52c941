//! *How the engine and the motors are used* on one featured cycle: each
//! strategy's engine-on points over the fuel map with the best-efficiency line
//! and their distance to it, and which machine drives along the speed profile
//! (thesis figure 6.1): where a strategy's fuel gap arises.

use std::fmt::Write as _;

use plotters::prelude::{RGBColor, SeriesLabelPosition};

use crate::plot::{self, Chart, MapPanel, Mark, PALETTE};
use crate::report::cases::Cases;
use crate::report::context::{Doc, Shared};
use crate::report::markdown::{chart_path, file_stem, image, md_escape};
use crate::vehicle::RPM;

/// Cycle the single-cycle figures (operating points, machine use) are drawn for:
/// trip1 (the thesis's figure 6.1) if it ran, else the first cycle beyond the
/// electric range (of `active`, the run's), else the first cycle with a DP.
fn featured<'a>(c: &Cases<'a>, active: &[&'a str]) -> Option<&'a str> {
    let cycles = c.cycles();
    cycles
        .iter()
        // trip1 where the engine runs on it (beyond the electric range), else
        // the first cycle that is.
        .find(|&&n| n == "trip1" && c.case(n, "dp").is_some() && active.contains(&n))
        .or_else(|| active.first())
        .or_else(|| cycles.iter().find(|n| c.case(n, "dp").is_some()))
        .or_else(|| cycles.first())
        .copied()
}

/// The reference line of a vehicle's engine map: a series genset's
/// best-efficiency line (engine and generator), or the engine's own (rpm, Nm).
fn best_line(model: &crate::model::Model) -> (String, Vec<(f64, f64)>) {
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
fn map_panels(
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
fn machine_use_panels(c: &Cases, cycle: &str) -> Vec<Chart> {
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
                // "both": neither twice the other (said in the section's text).
                ("both", both, PALETTE[4]),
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

pub(in crate::report) fn write<'a>(doc: &mut Doc<'a>, sh: &'a Shared<'a>) {
    let md = &mut doc.md;
    let r = sh.r;
    let c = &sh.c;
    let Some(cy) = featured(c, &sh.active) else {
        return;
    };
    let panels = map_panels(c, cy, &Some(best_line(r.model)), &r.model.vehicle.engine);
    // No case on it finished: there is nothing to show.
    if panels.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "## How the engine and the motors are used ({})\n",
        md_escape(cy)
    );
    md.push_str(
        "Engine-on operating points of each strategy over the fuel map's brake-efficiency \
         contours with the best-efficiency line (the least-fuel speed and torque at each \
         power; for a series genset, of engine and generator together), and the speed \
         profile coloured by which machine delivers the traction \
         power (thesis figure 6.1: EM where it gives at least twice the engine's power, \
         ICE for the reverse).\n\n",
    );
    md.push_str(
        "Distance of each strategy's engine-on points to the engine's own \
         best-efficiency line at equal shaft power: the mean speed distance, and the \
         fuel burnt above what the line's points would burn for the same powers.\n\n\
         | strategy | engine-on steps | mean distance [rpm] | fuel above the line |\n\
         |---|---|---|---|\n",
    );
    for s in c.strategies() {
        let Some(t) = c.trajectory(cy, s) else {
            continue;
        };
        let on: Vec<(f64, f64)> = t
            .points
            .iter()
            .filter(|p| p.engine_on)
            .map(|p| (p.engine_radps, p.engine_torque_nm))
            .collect();
        if let Some((dw, extra)) = r.model.vehicle.engine.distance_to_best_line(&on) {
            let _ = writeln!(
                md,
                "| {} | {} | {:.0} | {:+.2} % |",
                md_escape(s),
                on.len(),
                dw / RPM,
                100.0 * extra
            );
        }
    }
    md.push('\n');
    let n = panels.len().max(1);
    let cols = if n > 1 { 2 } else { 1 };
    let grid_rows = n.div_ceil(cols);
    let file = chart_path(&format!("engine_map_{}", file_stem(cy)));
    image(md, "engine operating points", &file);
    let grid = plot::EfficiencyGrid::of(&r.model.vehicle.engine);
    doc.jobs.push((
        file,
        Box::new(move |p| plot::engine_map_panels(&grid, &panels, (grid_rows, cols), p)),
    ));
    let charts = machine_use_panels(c, cy);
    let file = chart_path(&format!("machine_use_{}", file_stem(cy)));
    image(md, "which machine drives", &file);
    doc.jobs.push((
        file,
        Box::new(move |p| plot::panels(&charts, (grid_rows, cols), (800, 450), p)),
    ));
}
