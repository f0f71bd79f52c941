//! *Every case*: every row of `summary.csv`, status and message included, so
//! that a case that failed or was skipped shows in the report itself.

use crate::report::context::{Doc, Shared};
use crate::report::markdown::{f, md_escape, signed, table};

pub(in crate::report) fn write<'a>(doc: &mut Doc<'a>, sh: &'a Shared<'a>) {
    let md = &mut doc.md;
    let r = sh.r;
    md.push_str("## Every case\n\n");
    let head: Vec<String> = [
        "cycle",
        "strategy",
        "status",
        "km",
        "fuel g",
        "L/100 km",
        "corrected g",
        "SoC_N",
        "gap %",
        "gap g",
        "losses kJ",
        "Ah",
        "starts",
        "EV share %",
        "runtime s",
    ]
    .map(String::from)
    .to_vec();
    let rows: Vec<Vec<String>> = r
        .cases
        .iter()
        .map(|c| {
            let w = &c.row;
            vec![
                md_escape(&w.cycle),
                w.strategy.clone(),
                match &w.message {
                    Some(m) => format!("{}: {}", w.status, md_escape(&m.replace('\n', " "))),
                    None => w.status.to_string(),
                },
                f(w.distance_km, 1),
                f(w.fuel_g, 1),
                f(w.fuel_l_per_100km, 2),
                f(w.fuel_corrected_g, 1),
                f(w.soc_final, 3),
                signed(w.gap_pct, 2),
                signed(w.gap_g, 1),
                f(w.battery_loss_kj, 0),
                f(w.ah_throughput, 1),
                w.engine_starts.map_or("—".into(), |n| n.to_string()),
                f(w.ev_share.map(|x| 100.0 * x), 1),
                format!("{:.2}", w.runtime_s),
            ]
        })
        .collect();
    table(md, &head, &rows);
}
