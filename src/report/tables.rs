//! The numbers of the report: gap tables, the comparison with rule-cdcs, the
//! drive-cycle layout, the trip-distance experiment and the equivalence-factor
//! validation. Pure functions of the run's cases, so they can be tested.

use serde::Serialize;

use super::cases::{unique, Cases};
use super::context::BASELINE;
use super::stats::{change_pct, mean, std_dev};
use crate::run::{EstimatePoint, Row, TARGET_ACTIVE_TOL};
use crate::sim::Trajectory;

/// The thesis's results (Table 6.4, averages over its trips): change against the
/// rule-based CDCS in fuel and in accumulated battery losses [%].
pub const THESIS_VS_RULE: [(&str, f64, f64); 2] =
    [("ecms-blended", -4.2, -15.6), ("ecms-cdcs", -1.0, -7.9)];

/// The thesis's sweep on NEDC (section 6.1): s_dis, s_chg, s_sustain.
pub const THESIS_SWEEP: (f64, f64, f64) = (2.75, 1.85, 2.3);

/// A strategy's average gap over the cycles whose DP ends on the target.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GapAverage {
    /// Strategy.
    pub strategy: String,
    /// Mean gap [%].
    pub mean_pct: Option<f64>,
    /// Largest gap [%].
    pub max_pct: Option<f64>,
    /// Cycles averaged.
    pub cycles: usize,
}

/// Mean and largest gap of each scored strategy over the target-active cycles.
pub fn gap_averages(c: &Cases) -> Vec<GapAverage> {
    let cycles = c.active_cycles();
    c.scored()
        .into_iter()
        .map(|s| {
            let gaps: Vec<Option<f64>> = cycles
                .iter()
                .map(|cy| c.row(cy, s).and_then(|r| r.gap_pct))
                .collect();
            GapAverage {
                strategy: s.to_string(),
                mean_pct: mean(gaps.iter().copied()),
                max_pct: gaps.iter().flatten().copied().reduce(f64::max),
                cycles: gaps.iter().flatten().count(),
            }
        })
        .collect()
}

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

/// Changes of every scored strategy (and the DP) against rule-cdcs over the
/// target-active cycles (thesis Table 6.4).
pub fn vs_baseline(c: &Cases) -> Vec<VsBaseline> {
    let cycles = c.active_cycles();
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

/// Mean and standard deviation of a strategy's `s` over the steps where it has
/// one; `from_soc` restricts it to steps at or below that SoC (the
/// charge-sustaining phase of a CDCS strategy).
pub fn s_stats(t: &Trajectory, below_soc: Option<f64>) -> Option<(f64, f64)> {
    let steps = t.samples.len().saturating_sub(1);
    let s: Vec<Option<f64>> = t.samples[..steps]
        .iter()
        .filter(|x| below_soc.is_none_or(|b| x.soc <= b))
        .map(|x| x.s)
        .collect();
    Some((mean(s.iter().copied())?, std_dev(s.iter().copied())?))
}

/// One estimate of the equivalence factor on one cycle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FactorEstimate {
    /// What it is.
    pub name: String,
    /// Per active cycle: mean value and spread (standard deviation over the trip).
    pub values: Vec<Option<(f64, f64)>>,
    /// Mean over cycles.
    pub mean: Option<f64>,
    /// Mean within-trip spread.
    pub spread: Option<f64>,
    /// Standard deviation of the per-cycle means across cycles.
    pub across: Option<f64>,
    /// Mean signed error against PMP's s0 [%].
    pub error_pct: Option<f64>,
    /// Largest absolute error against PMP's s0 [%].
    pub max_abs_error_pct: Option<f64>,
}

impl FactorEstimate {
    fn new(name: &str, values: Vec<Option<(f64, f64)>>, reference: &[Option<f64>]) -> Self {
        let errors: Vec<Option<f64>> = values
            .iter()
            .zip(reference)
            .map(|(v, r)| change_pct(v.map(|v| v.0), *r))
            .collect();
        FactorEstimate {
            name: name.to_string(),
            mean: mean(values.iter().map(|v| v.map(|v| v.0))),
            spread: mean(values.iter().map(|v| v.map(|v| v.1))),
            across: std_dev(values.iter().map(|v| v.map(|v| v.0))),
            error_pct: mean(errors.iter().copied()),
            max_abs_error_pct: errors.iter().flatten().map(|e| e.abs()).reduce(f64::max),
            values,
        }
    }
}

/// The equivalence-factor validation over the target-active cycles.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FactorValidation {
    /// The cycles.
    pub cycles: Vec<String>,
    /// PMP's optimal s0 per cycle (the reference).
    pub pmp_s0: Vec<Option<f64>>,
    /// The estimates: the DP co-state as s, the sweep, the ECMS variants.
    pub estimates: Vec<FactorEstimate>,
}

/// Compares the estimates of s with PMP's s0 on every target-active cycle:
/// the DP's co-state converted to s (mean over the trip), the sweep's
/// s_sustain, ecms-blended's s(t), ecms-cdcs's s(t) in its charge-sustaining
/// phase (in charge depletion it is pushed to 0 by design) and aecms's s(t).
pub fn factor_validation(c: &Cases, s_sustain: Option<f64>) -> FactorValidation {
    let cycles = c.active_cycles();
    let pmp_s0: Vec<Option<f64>> = cycles
        .iter()
        .map(|cy| c.row(cy, "pmp").and_then(|r| r.s0))
        .collect();
    let from = |strategy: &str, below: Option<f64>| -> Vec<Option<(f64, f64)>> {
        cycles
            .iter()
            .map(|cy| c.trajectory(cy, strategy).and_then(|t| s_stats(t, below)))
            .collect()
    };
    let mut estimates = vec![FactorEstimate::new(
        "DP co-state as s",
        from("dp", None),
        &pmp_s0,
    )];
    if let Some(s) = s_sustain {
        estimates.push(FactorEstimate::new(
            "sweep s_sustain",
            vec![Some((s, 0.0)); cycles.len()],
            &pmp_s0,
        ));
    }
    let cs_phase = Some(c.soc_target() + TARGET_ACTIVE_TOL);
    for (strategy, below, name) in [
        ("ecms-blended", None, "ecms-blended s(t)"),
        ("ecms-cdcs", cs_phase, "ecms-cdcs s(t), sustaining phase"),
        ("aecms", None, "aecms s(t)"),
    ] {
        if c.strategies().contains(&strategy) {
            estimates.push(FactorEstimate::new(name, from(strategy, below), &pmp_s0));
        }
    }
    FactorValidation {
        cycles: cycles.iter().map(|s| s.to_string()).collect(),
        pmp_s0,
        estimates,
    }
}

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
