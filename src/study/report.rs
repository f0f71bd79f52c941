//! A merged study's report: per axis, the fuel and the gap to the DP against
//! the parameter (one line per strategy); a heat map of the DP's fuel over the
//! first two axes; the DP optimum's sensitivity to each parameter; the shard
//! balance.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

use crate::plot::{self, Chart, Mark};
use crate::report::score::{cell, score, scored_in_pct, Score, MIN_DP_FUEL_G};

use super::file::Study;
use super::merge::Merged;
use super::records::StudyRow;
use super::{err, StudyError};

/// A parameter value on a chart's x axis: its number, or its position among
/// the axis's values when it is not a number.
fn x_of(values: &[String], v: &str) -> f64 {
    v.parse::<f64>()
        .unwrap_or_else(|_| values.iter().position(|x| x == v).unwrap_or(0) as f64)
}

/// Per strategy and value of axis `a`: the study's cycles' summed corrected
/// fuel \[kg\], averaged over the other axes' values, and the gap to the DP
/// by the headline rule ([`crate::report::score`]: the gap of the total over
/// every variant × cycle where the DP burns the minimum, and the mean of those
/// per-case gaps), for one base vehicle. `None` where a case failed.
type AxisTable = BTreeMap<String, Vec<(Option<f64>, Option<Score>)>>;

fn axis_table(
    rows: &[&StudyRow],
    axis: &str,
    values: &[String],
    strategies: &[String],
) -> AxisTable {
    let mut t = AxisTable::new();
    for s in strategies {
        let mut per_value = Vec::new();
        for v in values {
            // The product's rows only: an explicit case is reported on its own.
            let of: Vec<&&StudyRow> = rows
                .iter()
                .filter(|r| {
                    !r.explicit
                        && &r.strategy == s
                        && r.params.iter().any(|(p, x)| p == axis && x == v)
                })
                .collect();
            // Summed over cycles per variant, then averaged over the variants.
            let mut by_variant: BTreeMap<String, (f64, bool)> = BTreeMap::new();
            let mut pairs: Vec<(f64, Option<f64>)> = Vec::new();
            let mut gap_ok = true;
            for r in &of {
                let key = format!("{:?}", r.params);
                let e = by_variant.entry(key).or_insert((0.0, true));
                match r.fuel_corrected_g {
                    Some(f) => e.0 += f,
                    None => e.1 = false,
                }
                if s != "dp" {
                    // The DP of the same variant and cycle.
                    let dp = rows
                        .iter()
                        .find(|d| {
                            d.strategy == "dp"
                                && d.cycle == r.cycle
                                && d.params == r.params
                                && d.explicit == r.explicit
                        })
                        .and_then(|d| d.fuel_corrected_g);
                    match (dp, r.fuel_corrected_g) {
                        (Some(d), f) if scored_in_pct(d) => {
                            gap_ok &= f.is_some();
                            pairs.push((d, f));
                        }
                        (Some(_), _) => {}
                        (None, _) => gap_ok = false,
                    }
                }
            }
            let fuel = (!by_variant.is_empty() && by_variant.values().all(|v| v.1)).then(|| {
                by_variant.values().map(|v| v.0).sum::<f64>() / by_variant.len() as f64 / 1e3
            });
            let gap = (gap_ok && !pairs.is_empty()).then(|| score(pairs));
            per_value.push((fuel, gap));
        }
        t.insert(s.clone(), per_value);
    }
    t
}

/// Writes report.md and its charts into `out`; returns the charts' file names.
pub fn write_report(
    m: &Merged,
    study: Option<&Study>,
    out: &Path,
) -> Result<Vec<String>, StudyError> {
    let rows: Vec<&StudyRow> = m.rows().collect();
    let mut strategies: Vec<String> = Vec::new();
    for r in &rows {
        if !strategies.contains(&r.strategy) {
            strategies.push(r.strategy.clone());
        }
    }
    let mut vehicles: Vec<String> = Vec::new();
    for r in &rows {
        if !vehicles.contains(&r.vehicle) {
            vehicles.push(r.vehicle.clone());
        }
    }
    let mut cycles: Vec<String> = Vec::new();
    for r in &rows {
        if !cycles.contains(&r.cycle) {
            cycles.push(r.cycle.clone());
        }
    }
    // The axes' values in study order (from the rows when no study is given).
    let axes: Vec<(String, Vec<String>)> = m
        .index
        .axes
        .iter()
        .map(|a| {
            let from_study = study
                .and_then(|s| s.axes.iter().find(|x| &x.path == a))
                .map(|x| x.values.clone());
            let values = from_study.unwrap_or_else(|| {
                let mut v: Vec<String> = Vec::new();
                for r in &rows {
                    for (p, x) in &r.params {
                        if p == a && !v.contains(x) {
                            v.push(x.clone());
                        }
                    }
                }
                v
            });
            (a.clone(), values)
        })
        .collect();
    let mut md = String::new();
    let failed = rows.iter().filter(|r| r.fuel_corrected_g.is_none()).count();
    let _ = writeln!(md, "# Study `{}`\n", m.index.name);
    let _ = writeln!(
        md,
        "{} cases: {} vehicle(s) × {} variant(s) × {} cycle(s) × {} strategies ({}); {} without a result. Study hash `{}`.\n",
        rows.len(),
        vehicles.len(),
        m.groups.len() / (vehicles.len() * cycles.len()).max(1),
        cycles.len(),
        strategies.len(),
        strategies.join(", "),
        failed,
        &m.index.hash[..16]
    );
    let _ = writeln!(
        md,
        "Cycles: {}. Fuel is the corrected fuel (ending below the SoC target is paid at the vehicle's s_dis) summed over these cycles, per variant; where another axis varies too, the mean over its values. The gap follows the headline rule of `emsbench run`: the gap of the strategy's total corrected fuel to the DP's total of the same variants and cycles, counting only the cases where the DP burns at least {MIN_DP_FUEL_G:.0} g (a relative gap of a case where the DP burns almost nothing would decide a mean on its own), with the mean of those per-case gaps beside it where the two differ.\n",
        cycles.join(", ")
    );
    let mut charts = Vec::new();
    let stem = |s: &str| crate::report::file_stem(s);
    for vehicle in &vehicles {
        let vrows: Vec<&StudyRow> = rows
            .iter()
            .copied()
            .filter(|r| &r.vehicle == vehicle)
            .collect();
        if vehicles.len() > 1 {
            let _ = writeln!(md, "## Vehicle `{vehicle}`\n");
        }
        for (axis, values) in &axes {
            let t = axis_table(&vrows, axis, values, &strategies);
            let _ = writeln!(md, "### `{axis}`\n");
            // Table.
            let _ = write!(md, "| {axis} |");
            for s in &strategies {
                let _ = write!(md, " {s} fuel kg |");
            }
            for s in strategies.iter().filter(|s| *s != "dp") {
                let _ = write!(md, " {s} gap |");
            }
            md.push('\n');
            md.push_str(&"|---".repeat(1 + strategies.len() * 2 - 1));
            md.push_str("|\n");
            for (i, v) in values.iter().enumerate() {
                let _ = write!(md, "| {v} |");
                for s in &strategies {
                    let f = t[s][i].0;
                    let _ = write!(md, " {} |", f.map_or("—".into(), |x| format!("{x:.3}")));
                }
                for s in strategies.iter().filter(|s| *s != "dp") {
                    let g = t[s][i].1;
                    let _ = write!(md, " {} |", g.map_or("—".into(), |x| cell(&x)));
                }
                md.push('\n');
            }
            md.push('\n');
            // Charts.
            let numeric = values.iter().all(|v| v.parse::<f64>().is_ok());
            let mut fuel = Chart::new(
                format!("{vehicle}: fuel against {axis}"),
                axis.clone(),
                "corrected fuel over the cycles [kg]",
            );
            let mut gap = Chart::new(
                format!("{vehicle}: gap to the DP against {axis}"),
                axis.clone(),
                "gap of the total corrected fuel to the DP [%]",
            );
            if !numeric {
                fuel.x_names = Some(values.clone());
                gap.x_names = Some(values.clone());
            }
            let mut any_gap = false;
            for s in &strategies {
                let pts = |k: usize| -> Vec<(f64, f64)> {
                    values
                        .iter()
                        .zip(&t[s])
                        .filter_map(|(v, p)| {
                            let y = if k == 0 {
                                p.0
                            } else {
                                p.1.and_then(|g| g.total_pct)
                            };
                            y.map(|y| (x_of(values, v), y))
                        })
                        .collect()
                };
                // Every strategy in its colour of every chart, the DP bold black.
                fuel.add_strategy(s, s.clone(), pts(0), Mark::LinePoints);
                if s != "dp" {
                    any_gap |= !pts(1).is_empty();
                    gap.add_strategy(s, s.clone(), pts(1), Mark::LinePoints);
                }
            }
            // A gap chart without a single point would be an empty frame: say
            // why instead (the grams are in the table).
            let mut drawn = vec![(&fuel, "fuel")];
            if any_gap {
                drawn.push((&gap, "gap"));
            } else {
                let _ = writeln!(
                    md,
                    "No gap chart: at no value of `{axis}` is a gap scored in per cent (the DP \
                     burns less than {} g over the cycles, or misses its SoC target); the gaps \
                     in grams are in the table above.\n",
                    MIN_DP_FUEL_G
                );
            }
            for (chart, kind) in drawn {
                let name = format!("{}-{}-{kind}.png", stem(vehicle), stem(axis));
                plot::line_chart(chart, &out.join(&name)).map_err(|e| err(e.to_string()))?;
                let _ = writeln!(md, "![{kind} against {axis}]({name})\n");
                charts.push(name);
            }
            // The DP optimum's sensitivity: elasticity between neighbours.
            if numeric && values.len() > 1 {
                let _ = writeln!(
                    md,
                    "DP optimum's sensitivity to `{axis}` (elasticity (ΔF/F)/(Δp/p) between neighbouring values, F the DP's fuel):\n"
                );
                let _ = writeln!(md, "| from | to | ΔF kg | elasticity |\n|---|---|---|---|");
                let dp = &t["dp"];
                for i in 1..values.len() {
                    let (p0, p1) = (x_of(values, &values[i - 1]), x_of(values, &values[i]));
                    if let (Some(f0), Some(f1)) = (dp[i - 1].0, dp[i].0) {
                        let el = ((f1 - f0) / (0.5 * (f0 + f1))) / ((p1 - p0) / (0.5 * (p0 + p1)));
                        let _ = writeln!(
                            md,
                            "| {} | {} | {:+.4} | {:+.3} |",
                            values[i - 1],
                            values[i],
                            f1 - f0,
                            el
                        );
                    }
                }
                md.push('\n');
            }
        }
        // A heat map of the DP's fuel over the first two axes.
        if axes.len() >= 2 {
            let ((ax, xv), (ay, yv)) = (&axes[0], &axes[1]);
            let mut values = vec![vec![None; xv.len()]; yv.len()];
            for (iy, y) in yv.iter().enumerate() {
                for (ix, x) in xv.iter().enumerate() {
                    let of: Vec<&&StudyRow> = vrows
                        .iter()
                        .filter(|r| {
                            !r.explicit
                                && r.strategy == "dp"
                                && r.params.iter().any(|(p, v)| p == ax && v == x)
                                && r.params.iter().any(|(p, v)| p == ay && v == y)
                        })
                        .collect();
                    let mut by_variant: BTreeMap<String, Option<f64>> = BTreeMap::new();
                    for r in of {
                        let e = by_variant
                            .entry(format!("{:?}", r.params))
                            .or_insert(Some(0.0));
                        *e = e.zip(r.fuel_corrected_g).map(|(a, b)| a + b);
                    }
                    if !by_variant.is_empty() && by_variant.values().all(Option::is_some) {
                        values[iy][ix] = Some(
                            by_variant.values().flatten().sum::<f64>()
                                / by_variant.len() as f64
                                / 1e3,
                        );
                    }
                }
            }
            let name = format!("{}-heat-{}-{}.png", stem(vehicle), stem(ax), stem(ay));
            plot::heat_map(
                &plot::HeatMap {
                    title: format!("{vehicle}: the DP's fuel over the cycles [kg]"),
                    x_label: ax.clone(),
                    y_label: ay.clone(),
                    x_names: xv.clone(),
                    y_names: yv.clone(),
                    values,
                    unit: String::new(),
                    decimals: 2,
                },
                &out.join(&name),
            )
            .map_err(|e| err(e.to_string()))?;
            let _ = writeln!(
                md,
                "### The DP's fuel over `{ax}` × `{ay}`\n\n![heat map]({name})\n"
            );
            charts.push(name);
        }
    }
    // Explicit cases, each on its own: fuel over the cycles, mean gap.
    let mut explicit: Vec<(String, Vec<(String, String)>)> = Vec::new();
    for r in rows.iter().filter(|r| r.explicit) {
        let key = (r.vehicle.clone(), r.params.clone());
        if !explicit.contains(&key) {
            explicit.push(key);
        }
    }
    if !explicit.is_empty() {
        let _ = write!(md, "## Explicit cases\n\n| vehicle | parameters |");
        for s in &strategies {
            let _ = write!(md, " {s} fuel kg |");
        }
        for s in strategies.iter().filter(|s| *s != "dp") {
            let _ = write!(md, " {s} gap |");
        }
        md.push('\n');
        md.push_str(&"|---".repeat(2 + strategies.len() * 2 - 1));
        md.push_str("|\n");
        for (vehicle, params) in &explicit {
            let of = |s: &str| -> Vec<&&StudyRow> {
                rows.iter()
                    .filter(|r| {
                        r.explicit
                            && &r.vehicle == vehicle
                            && &r.params == params
                            && r.strategy == s
                    })
                    .collect()
            };
            let p: Vec<String> = params.iter().map(|(k, v)| format!("{k} = {v}")).collect();
            let _ = write!(md, "| {vehicle} | {} |", p.join(", "));
            for s in &strategies {
                let r = of(s);
                let total: Option<f64> = r.iter().map(|r| r.fuel_corrected_g).sum();
                let _ = write!(
                    md,
                    " {} |",
                    total.map_or("—".into(), |t| format!("{:.3}", t / 1e3))
                );
            }
            for s in strategies.iter().filter(|s| *s != "dp") {
                let r = of(s);
                // The headline rule, against the DP of the same case and cycle.
                let dp = of("dp");
                let pairs: Vec<(f64, Option<f64>)> = r
                    .iter()
                    .filter_map(|r| {
                        let d = dp
                            .iter()
                            .find(|d| d.cycle == r.cycle)
                            .and_then(|d| d.fuel_corrected_g)?;
                        scored_in_pct(d).then_some((d, r.fuel_corrected_g))
                    })
                    .collect();
                let complete = pairs.iter().all(|p| p.1.is_some());
                let _ = write!(
                    md,
                    " {} |",
                    if complete && !pairs.is_empty() {
                        cell(&score(pairs))
                    } else {
                        "—".into()
                    }
                );
            }
            md.push('\n');
        }
        md.push('\n');
    }
    // Strategies below the DP's proven lower bound: cannot be, unless the
    // bound or the one model is wrong.
    let below: Vec<&&StudyRow> = rows.iter().filter(|r| r.below_bound).collect();
    if !below.is_empty() {
        let _ = writeln!(
            md,
            "## DEFECT: below the DP's proven lower bound

{} case(s) burn less corrected fuel than the proven lower bound on their variant's optimum. That cannot happen if the bound and the one candidate table are right: please report it with the study file.

| vehicle | parameters | cycle | strategy | corrected g | lower bound g |
|---|---|---|---|---|---|",
            below.len()
        );
        for r in &below {
            let params: Vec<String> = r.params.iter().map(|(p, v)| format!("{p} = {v}")).collect();
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {:.2} | {:.2} |",
                r.vehicle,
                params.join(", "),
                r.cycle,
                r.strategy,
                r.fuel_corrected_g.unwrap_or(f64::NAN),
                r.dp_lower_g.unwrap_or(f64::NAN)
            );
        }
        md.push('\n');
    }
    // Cases without a result.
    if failed > 0 {
        let _ = writeln!(md, "## Cases without a result\n\n| vehicle | parameters | cycle | strategy | status | message |\n|---|---|---|---|---|---|");
        for r in rows.iter().filter(|r| r.fuel_corrected_g.is_none()) {
            let params: Vec<String> = r.params.iter().map(|(p, v)| format!("{p} = {v}")).collect();
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} |",
                r.vehicle,
                params.join(", "),
                r.cycle,
                r.strategy,
                r.status,
                r.message.as_deref().unwrap_or("").replace('|', "/")
            );
        }
        md.push('\n');
    }
    let (balance, ratio) = m.shard_balance();
    let _ = writeln!(
        md,
        "## Shards\n\n| shard | groups | summed wall time s |\n|---|---|---|"
    );
    for (s, t, n) in &balance {
        let _ = writeln!(md, "| {s} | {n} | {t:.1} |");
    }
    let _ = writeln!(
        md,
        "\nSlowest / mean shard (summed group wall times): {ratio:.3}. Groups run in parallel within a shard, so a shard's wall time is about its sum over the cores.\n"
    );
    crate::io::write_atomic(&out.join("report.md"), md.as_bytes())
        .map_err(|e| err(format!("{}: {e}", out.join("report.md").display())))?;
    Ok(charts)
}
