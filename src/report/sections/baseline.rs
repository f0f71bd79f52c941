//! *Against the rule-based CDCS*: fuel and battery-loss changes against
//! rule-cdcs beside the thesis's Table 6.4, where this benchmark's figures meet
//! the thesis's; it says so where the loss direction is the thesis's opposite.

use std::fmt::Write as _;

use serde::Serialize;

use crate::report::cases::Cases;
use crate::report::context::{Doc, Shared, BASELINE};
use crate::report::markdown::{md_escape, signed, table};
use crate::report::stats::{change_pct, mean};
use crate::run::Row;

/// The thesis's results (Table 6.4, averages over its trips): change against the
/// rule-based CDCS in fuel and in accumulated battery losses [%].
pub const THESIS_VS_RULE: [(&str, f64, f64); 2] =
    [("ecms-blended", -4.2, -15.6), ("ecms-cdcs", -1.0, -7.9)];

/// A strategy's change in fuel and battery losses against the baseline.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VsBaseline {
    /// Strategy.
    pub strategy: String,
    /// Change in corrected fuel per cycle [%], in the order of the active cycles.
    pub fuel_pct: Vec<Option<f64>>,
    /// Change in battery losses per cycle [%].
    pub loss_pct: Vec<Option<f64>>,
    /// Mean change in fuel [%].
    pub fuel_mean_pct: Option<f64>,
    /// Mean change in battery losses [%].
    pub loss_mean_pct: Option<f64>,
    /// Mean change in Ah throughput [%] (how much more the battery is cycled).
    pub ah_mean_pct: Option<f64>,
}

/// Changes of every scored strategy (and the DP) against rule-cdcs over
/// `cycles` (the report's: those whose DP ends on the target; thesis Table 6.4).
pub fn vs_baseline(c: &Cases, cycles: &[&str]) -> Vec<VsBaseline> {
    c.strategies()
        .into_iter()
        .filter(|&s| s != BASELINE)
        .map(|s| {
            let per = |f: fn(&Row) -> Option<f64>| -> Vec<Option<f64>> {
                cycles
                    .iter()
                    .map(|cy| change_pct(c.row(cy, s).and_then(f), c.row(cy, BASELINE).and_then(f)))
                    .collect()
            };
            let fuel_pct = per(|r| r.fuel_corrected_g);
            let loss_pct = per(|r| r.battery_loss_kj);
            let ah_pct = per(|r| r.ah_throughput);
            VsBaseline {
                ah_mean_pct: mean(ah_pct),
                strategy: s.to_string(),
                fuel_mean_pct: mean(fuel_pct.iter().copied()),
                loss_mean_pct: mean(loss_pct.iter().copied()),
                fuel_pct,
                loss_pct,
            }
        })
        .collect()
}

pub(in crate::report) fn write<'a>(doc: &mut Doc<'a>, sh: &'a Shared<'a>) {
    let md = &mut doc.md;
    let c = &sh.c;
    let active = &sh.active;
    md.push_str("## Against the rule-based CDCS (thesis Table 6.4)\n\n");
    if active.is_empty() || !c.strategies().contains(&BASELINE) {
        md.push_str("Needs rule-cdcs and at least one cycle beyond the electric range.\n\n");
    } else {
        md.push_str(
            "Change in corrected fuel and in accumulated battery losses `∫R·i² dt` against \
             rule-cdcs, per cycle beyond the electric range, and the thesis's averages beside \
             ours. The thesis's model, car and logged trips differ from this benchmark's \
             (public cycles composed into trips, a published-parameter model), so it is the \
             direction and order of the changes that compare, not the digits. The Ah \
             throughput `∫|i| dt` says how much more the battery is cycled: losses grow \
             with it and with the current's peaks.\n\n",
        );
        let vs = vs_baseline(c, active);
        let summary_head: Vec<String> = [
            "strategy",
            "mean fuel %",
            "mean losses %",
            "mean Ah throughput %",
            "thesis fuel %",
            "thesis losses %",
        ]
        .map(String::from)
        .to_vec();
        let summary_rows: Vec<Vec<String>> = vs
            .iter()
            .map(|v| {
                let thesis = THESIS_VS_RULE.iter().find(|t| t.0 == v.strategy);
                vec![
                    v.strategy.clone(),
                    format!("**{}**", signed(v.fuel_mean_pct, 1)),
                    format!("**{}**", signed(v.loss_mean_pct, 1)),
                    signed(v.ah_mean_pct, 1),
                    thesis.map_or("—".into(), |t| format!("{:+.1}", t.1)),
                    thesis.map_or("—".into(), |t| format!("{:+.1}", t.2)),
                ]
            })
            .collect();
        table(md, &summary_head, &summary_rows);
        // Say plainly where the battery-loss direction is the thesis's opposite.
        let opposite: Vec<String> = vs
            .iter()
            .filter_map(|v| {
                let t = THESIS_VS_RULE.iter().find(|t| t.0 == v.strategy)?;
                let ours = v.loss_mean_pct?;
                (ours.signum() != t.2.signum()).then(|| {
                    format!(
                        "{} {:+.1} % (thesis {:+.1} %; Ah throughput {} %)",
                        v.strategy,
                        ours,
                        t.2,
                        signed(v.ah_mean_pct, 1)
                    )
                })
            })
            .collect();
        if !opposite.is_empty() {
            let dp_losses = vs
                .iter()
                .find(|v| v.strategy == "dp")
                .and_then(|v| v.loss_mean_pct);
            let fuel_agrees = vs
                .iter()
                .filter(|v| THESIS_VS_RULE.iter().any(|t| t.0 == v.strategy))
                .all(|v| v.fuel_mean_pct.is_some_and(|f| f < 0.0));
            let _ = writeln!(
                md,
                "**The battery-loss direction here is the opposite of the thesis's.** The thesis \
                 found its ECMS cut battery losses against its rule-based CDCS; on this model the \
                 losses rise: {}. These ECMS variants save fuel by cycling the battery more and \
                 harder than this rule-based controller (the Ah-throughput column), and `∫R·i² dt` \
                 grows with the throughput and with the current's peaks{}. The thesis's \
                 direction would need a controller that prices battery loss or wear, or a \
                 rule-based baseline that cycles the battery harder than ECMS.{}\n",
                opposite.join("; "),
                match dp_losses {
                    Some(d) if d > 0.0 => format!(
                        "; the DP, which prices losses only through fuel, raises them too ({d:+.1} %)"
                    ),
                    _ => String::new(),
                },
                if fuel_agrees {
                    " The fuel direction agrees with the thesis's."
                } else {
                    ""
                }
            );
        }
        md.push_str("Per cycle:\n\n");
        let mut per_head = vec!["cycle".to_string()];
        for v in &vs {
            per_head.push(format!("{} fuel %", v.strategy));
            per_head.push(format!("{} losses %", v.strategy));
        }
        let per_rows: Vec<Vec<String>> = active
            .iter()
            .enumerate()
            .map(|(i, cy)| {
                let mut row = vec![md_escape(cy)];
                for v in &vs {
                    row.push(signed(v.fuel_pct[i], 1));
                    row.push(signed(v.loss_pct[i], 1));
                }
                row
            })
            .collect();
        table(md, &per_head, &per_rows);
    }
}
