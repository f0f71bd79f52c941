//! *Drive-cycle layout*: trip2 against trip3, the same segments city first or
//! highway first. The DP hardly depends on the order; a causal strategy pays
//! for spending charge in the wrong place, and where each spends it says why.

use std::fmt::Write as _;

use crate::analysis::losses;
use crate::report::context::{Doc, Shared, BASELINE};
use crate::report::markdown::{f, signed, table};
use crate::report::stats::change_pct;

pub(in crate::report) fn write<'a>(doc: &mut Doc<'a>, sh: &'a Shared<'a>) {
    let md = &mut doc.md;
    let c = &sh.c;
    md.push_str("## Drive-cycle layout: trip2 (city first) vs trip3 (highway first)\n\n");
    let (a, b) = ("trip2", "trip3");
    if c.row(a, "dp").is_none() || c.row(b, "dp").is_none() {
        md.push_str("Needs trip2 and trip3 (with the DP) in the run.\n\n");
    } else {
        md.push_str(
            "The same segments in the opposite order. The DP sees the whole trip, so its \
             fuel hardly depends on the order; a causal strategy that discharges by distance \
             pays for spending charge in the wrong place.\n\n",
        );
        let head: Vec<String> = [
            "strategy",
            "trip2 g",
            "trip3 g",
            "trip3 − trip2 %",
            "trip2 gap %",
            "trip3 gap %",
            "trip2 losses kJ",
            "trip3 losses kJ",
            "trip2 starts",
            "trip3 starts",
        ]
        .map(String::from)
        .to_vec();
        let rows: Vec<Vec<String>> = c
            .strategies()
            .iter()
            .map(|s| {
                let (ra, rb) = (c.row(a, s), c.row(b, s));
                let g = |r: Option<&crate::run::Row>| r.and_then(|r| r.fuel_corrected_g);
                vec![
                    s.to_string(),
                    f(g(ra), 1),
                    f(g(rb), 1),
                    signed(change_pct(g(rb), g(ra)), 2),
                    signed(ra.and_then(|r| r.gap_pct), 2),
                    signed(rb.and_then(|r| r.gap_pct), 2),
                    f(ra.and_then(|r| r.battery_loss_kj), 0),
                    f(rb.and_then(|r| r.battery_loss_kj), 0),
                    ra.and_then(|r| r.engine_starts)
                        .map_or("—".into(), |n| n.to_string()),
                    rb.and_then(|r| r.engine_starts)
                        .map_or("—".into(), |n| n.to_string()),
                ]
            })
            .collect();
        table(md, &head, &rows);
        // Where each strategy spends its charge on the two trips.
        let (hi, lo, chg) = (
            losses::Mode::ElectricAbove100.index(),
            losses::Mode::ElectricBelow100.index(),
            losses::Mode::EngineCharging.index(),
        );
        md.push_str(
            "Where the charge goes — battery energy discharged electrically below and at or \
             above 100 km/h, charged from the engine [kWh], and the loss of the electric \
             driving at or above 100 km/h [kJ]:\n\n",
        );
        let head: Vec<String> = [
            "strategy",
            "trip2 EV<100 kWh",
            "trip3 EV<100 kWh",
            "trip2 EV≥100 kWh",
            "trip3 EV≥100 kWh",
            "trip2 from engine kWh",
            "trip3 from engine kWh",
            "trip2 EV≥100 loss kJ",
            "trip3 EV≥100 loss kJ",
        ]
        .map(String::from)
        .to_vec();
        let mut layout = Vec::new();
        let rows: Vec<Vec<String>> = c
            .strategies()
            .iter()
            .filter_map(|s| {
                let (ma, mb) = (sh.split(a, s)?, sh.split(b, s)?);
                layout.push((s.to_string(), ma, mb));
                Some(vec![
                    s.to_string(),
                    format!("{:.2}", ma.energy_kwh[lo]),
                    format!("{:.2}", mb.energy_kwh[lo]),
                    format!("{:.2}", ma.energy_kwh[hi]),
                    format!("{:.2}", mb.energy_kwh[hi]),
                    format!("{:.2}", -ma.energy_kwh[chg]),
                    format!("{:.2}", -mb.energy_kwh[chg]),
                    format!("{:.0}", ma.loss_kj[hi]),
                    format!("{:.0}", mb.loss_kj[hi]),
                ])
            })
            .collect();
        table(md, &head, &rows);
        let find = |s: &str| layout.iter().find(|(n, _, _)| n == s);
        if let (Some((_, ra, rb)), Some((_, ea, eb))) = (find(BASELINE), find("ecms-cdcs")) {
            let _ = writeln!(
                md,
                "**Why the order matters here the other way from the thesis.** rule-cdcs \
                 drives electrically only below 100 km/h, so whichever comes first it spends its \
                 charge on the city segments ({:.2} kWh on trip2, {:.2} on trip3) and the order \
                 hardly moves its fuel. ecms-cdcs depletes with s ≈ 0 wherever the battery can \
                 drive: on trip3 the highway comes first and it spends {:.2} kWh electrically at \
                 or above 100 km/h ({:.2} on trip2), at high current ({:.0} kJ of loss there \
                 against {:.0}), and then meets the city with an empty battery, where the engine \
                 runs at its least efficient loads — +{:.1} % fuel. The thesis's rule-based \
                 controller had the same 100 km/h limit and was still the order-sensitive one; \
                 what made it so (its other rules, its logged trips) the thesis does not let us \
                 reproduce, and its ECMS's robustness would follow if that ECMS kept the speed \
                 limit, which the thesis does not say. Here the rule is speed-limited and \
                 ECMS-CDCS is not, so the sensitivity moves to ECMS-CDCS. \
                 Blended ECMS spreads the charge by distance and loses less to the order ({}).\n",
                ra.energy_kwh[lo],
                rb.energy_kwh[lo],
                eb.energy_kwh[hi],
                ea.energy_kwh[hi],
                eb.loss_kj[hi],
                ea.loss_kj[hi],
                change_pct(
                    c.row(b, "ecms-cdcs").and_then(|r| r.fuel_corrected_g),
                    c.row(a, "ecms-cdcs").and_then(|r| r.fuel_corrected_g)
                )
                .unwrap_or(0.0),
                signed(
                    change_pct(
                        c.row(b, "ecms-blended").and_then(|r| r.fuel_corrected_g),
                        c.row(a, "ecms-blended").and_then(|r| r.fuel_corrected_g)
                    ),
                    1
                ) + " %"
            );
        }
        md.push_str("SoC and fuel along both trips: see the per-cycle charts below.\n\n");
    }
}
