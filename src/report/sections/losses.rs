//! *Where the battery losses come from*: each strategy's battery loss and
//! charge by operating mode over the trips beyond the electric range, so that
//! the loss direction of the baseline comparison is explained by the numbers.

use std::fmt::Write as _;
use std::path::Path;

use crate::analysis::losses;
use crate::report::context::{Doc, Shared, BASELINE};
use crate::report::markdown::{chart_path, file_stem, image, table};

/// The trips of a run whose DP ends on the SoC target, in trip order.
fn active_trips<'a>(sh: &'a Shared<'a>) -> Vec<&'a str> {
    sh.active
        .iter()
        .copied()
        .filter(|c| crate::cycle::trip_names().any(|t| t == *c))
        .collect()
}

/// Battery figures by mode, summed over `cycles`, for strategy `s`.
fn split_over(sh: &Shared, cycles: &[&str], s: &str) -> Option<losses::ModeSplit> {
    let mut total = losses::ModeSplit::zero();
    for cy in cycles {
        total.add(sh.split(cy, s)?);
    }
    Some(total)
}

/// A table of the battery loss by mode per strategy (and Ah), with the
/// change against rule-cdcs.
fn losses_table(md: &mut String, sh: &Shared, cycles: &[&str]) {
    let mut head = vec!["strategy".to_string()];
    head.extend(losses::MODES.iter().map(|m| format!("{} kJ", m.label())));
    head.extend([
        "loss kJ".to_string(),
        "Δ vs rule-cdcs kJ".to_string(),
        "Ah".to_string(),
        "Δ Ah".to_string(),
    ]);
    let c = &sh.c;
    let base = split_over(sh, cycles, BASELINE).map(|b| b.totals());
    let rows: Vec<Vec<String>> = c
        .strategies()
        .iter()
        .filter_map(|s| {
            let m = split_over(sh, cycles, s)?;
            let (l, a) = m.totals();
            let mut row = vec![s.to_string()];
            row.extend(m.loss_kj.iter().map(|v| format!("{v:.0}")));
            row.push(format!("{l:.0}"));
            row.push(base.map_or("—".into(), |(bl, _)| format!("{:+.0}", l - bl)));
            row.push(format!("{a:.1}"));
            row.push(base.map_or("—".into(), |(_, ba)| format!("{:+.1}", a - ba)));
            Some(row)
        })
        .collect();
    table(md, &head, &rows);
}

pub(in crate::report) fn write<'a>(doc: &mut Doc<'a>, sh: &'a Shared<'a>) {
    let md = &mut doc.md;
    let c = &sh.c;
    let trips = active_trips(sh);
    md.push_str("## Where the battery losses come from\n\n");
    if trips.is_empty() || !c.strategies().contains(&BASELINE) {
        md.push_str("Needs rule-cdcs and trips beyond the electric range.\n\n");
        return;
    }
    md.push_str(
        "Each step's battery loss `R·i²·dt` and charge `|i|·dt` by its operating mode: \
         electric driving below and above 100 km/h (engine off, battery discharging; \
         standstill included), assist (engine on, battery discharging), charging from the \
         engine (engine on, battery charging, not braking) and regeneration (braking, \
         battery charging). Summed over the trips beyond the electric range:\n\n",
    );
    losses_table(md, sh, &trips);
    // The explanation, from the numbers: where ECMS's extra loss arises.
    if let Some(base) = split_over(sh, &trips, BASELINE) {
        let mut said = Vec::new();
        for s in c
            .scored()
            .iter()
            .filter(|s| s.starts_with("ecms") || **s == "aecms" || **s == "dp")
        {
            let Some(m) = split_over(sh, &trips, s) else {
                continue;
            };
            let (l, _) = m.totals();
            let (bl, _) = base.totals();
            let mut d: Vec<(f64, &str)> = losses::MODES
                .iter()
                .enumerate()
                .map(|(i, mode)| (m.loss_kj[i] - base.loss_kj[i], mode.label()))
                .collect();
            d.sort_by(|a, b| b.0.total_cmp(&a.0));
            let charge = |x: &losses::ModeSplit| x.loss_kj[losses::Mode::EngineCharging.index()];
            said.push(format!(
                "{s} {:+.0} kJ ({:+.0} %): most in {} ({:+.0} kJ) and {} ({:+.0} kJ); charging from the engine {:.0} kJ against rule-cdcs's {:.0} kJ",
                l - bl,
                100.0 * (l - bl) / bl.max(1e-9),
                d[0].1,
                d[0].0,
                d[1].1,
                d[1].0,
                charge(&m),
                charge(&base)
            ));
        }
        let (hi, chg) = (
            losses::Mode::ElectricAbove100.index(),
            losses::Mode::EngineCharging.index(),
        );
        let currents: Vec<String> = c
            .scored()
            .iter()
            .filter_map(|s| {
                let m = split_over(sh, &trips, s)?;
                (m.time_s[hi] > 0.0).then(|| {
                    format!(
                        "{s} {:.0} A at ≥ 100 km/h against {:.0} A below",
                        m.mean_current_a(losses::Mode::ElectricAbove100),
                        m.mean_current_a(losses::Mode::ElectricBelow100)
                    )
                })
            })
            .collect();
        let _ = writeln!(
            md,
            "Against rule-cdcs: {}.\n\n\
             **Why the direction is the thesis's opposite.** Two modes carry the difference. \
             (1) Electric driving at or above 100 km/h: rule-cdcs has {:.0} kJ there — its \
             logic starts the engine at high speed and power — while the ECMS variants spend a \
             large part of their charge there, where the motor's power and so the current are \
             high (mean |i|: {}) and `R·i²` grows with the square of the current. (2) Charging \
             from the engine ({:.0} kJ for rule-cdcs): ECMS and the DP shift load between \
             engine and battery along the whole trip, and charge made by the engine and spent \
             later passes the resistance twice. Both save fuel — they put the battery's energy \
             where the engine would be least efficient — and both raise the loss and the Ah \
             throughput. In the thesis the ECMS variants lost less than the rule-based CDCS \
             (whose rules also hand the wheels to the engine above 100 km/h). To reproduce that \
             direction here a controller must keep the battery's current low where it spends \
             charge: keep the car's 100 km/h limit on electric driving inside ECMS, or price \
             the loss (`ecms-battery`, or the weighted DP of `emsbench pareto`, whose front \
             shows what that costs in fuel). The thesis does not say whether its ECMS kept the \
             speed limit; ours does not, and that is the largest term.\n",
            said.join("; "),
            base.loss_kj[hi],
            currents.join("; "),
            base.loss_kj[chg]
        );
    }
    // Per-trip tables for the thesis's long trip and the longest.
    for t in ["trip1", "trip4"].iter().filter(|t| trips.contains(t)) {
        let _ = writeln!(md, "**{t}**, battery loss by mode [kJ]:\n");
        losses_table(md, sh, &[t]);
    }
    // A stacked bar per trip.
    let palette = crate::plot::PALETTE;
    for t in trips {
        let strategies: Vec<&str> = c
            .strategies()
            .into_iter()
            .filter(|s| c.trajectory(t, s).is_some())
            .collect();
        let splits: Vec<&losses::ModeSplit> =
            strategies.iter().filter_map(|s| sh.split(t, s)).collect();
        let bars = crate::plot::StackedBars {
            title: format!("{t}: battery loss ∫R·i² dt by operating mode"),
            x_label: "strategy".into(),
            y_label: "battery loss [kJ]".into(),
            groups: strategies.iter().map(|s| s.to_string()).collect(),
            series: losses::MODES
                .iter()
                .enumerate()
                .map(|(i, m)| {
                    (
                        m.label().to_string(),
                        splits.iter().map(|x| x.loss_kj[i]).collect(),
                        palette[i % palette.len()],
                    )
                })
                .collect(),
        };
        let name = format!("losses_{}", file_stem(t));
        image(
            md,
            &format!("{t}: battery loss by mode"),
            &chart_path(&name),
        );
        doc.jobs.push((
            chart_path(&name),
            Box::new(move |p: &Path| crate::plot::stacked_bars(&bars, p)),
        ));
    }
}
