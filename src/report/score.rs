//! The headline rule: how a strategy's gaps to the DP over several cycles
//! become one figure, so that one cycle cannot tip it.
//!
//! A mean of per-cycle percentages lets a cycle where the DP burns almost
//! nothing decide the mean: on the 330e-like car's artemis-motorway150 the DP
//! burns 79 g, rule-cdcs 1.2 kg more, +1470 %, which alone lifted that car's
//! rule-cdcs mean to +182 %. So:
//!
//! - the **headline** is the gap of the total: `(Σ m_strategy − Σ m_DP) / Σ m_DP`
//!   of corrected fuel over the scored cycles (every cycle weighs by its fuel,
//!   as on a fuel bill);
//! - a cycle is **scored** in % only where the DP burns at least
//!   [`MIN_DP_FUEL_G`]; below it (within the electric range, or beyond it by a
//!   hair) its gap is given in grams;
//! - the **mean** of the per-cycle percentages over the scored cycles is shown
//!   beside the headline where the two differ.
//!
//! The run's report, its cross-vehicle table, the terminal summary and the
//! study's report all use [`score`].

use serde::Serialize;

/// Least corrected fuel the DP must burn on a cycle for its gap to be scored
/// in % \[g\] (about 0.13 L: a few kilometres of engine driving). Below it the
/// relative gap divides by almost nothing and the cycle goes to the grams table.
pub const MIN_DP_FUEL_G: f64 = 100.0;

/// Whether a cycle whose DP burns `dp_g` is scored in %.
pub fn scored_in_pct(dp_g: f64) -> bool {
    dp_g >= MIN_DP_FUEL_G
}

/// A strategy's gaps over a set of cycles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Score {
    /// The headline: gap of the total corrected fuel over the cycles where the
    /// strategy has a result, against the DP's total over the same cycles [%].
    pub total_pct: Option<f64>,
    /// Mean of the per-cycle gaps [%].
    pub mean_pct: Option<f64>,
    /// Largest per-cycle gap [%].
    pub max_pct: Option<f64>,
    /// Cycles with a result (the others have none: a failed or not optimal case).
    pub cycles: usize,
}

/// Scores `(DP's corrected fuel, the strategy's)` per cycle; `None` where the
/// strategy has no result. The caller passes only scored cycles (see
/// [`scored_in_pct`]).
pub fn score(pairs: impl IntoIterator<Item = (f64, Option<f64>)>) -> Score {
    let (mut dp_sum, mut s_sum, mut gaps) = (0.0, 0.0, Vec::new());
    for (dp, s) in pairs {
        if let Some(s) = s.filter(|s| s.is_finite()) {
            if dp > 0.0 && dp.is_finite() {
                dp_sum += dp;
                s_sum += s;
                gaps.push(100.0 * (s - dp) / dp);
            }
        }
    }
    let n = gaps.len();
    Score {
        total_pct: (dp_sum > 0.0).then(|| 100.0 * (s_sum - dp_sum) / dp_sum),
        mean_pct: (n > 0).then(|| gaps.iter().sum::<f64>() / n as f64),
        max_pct: gaps.iter().copied().max_by(f64::total_cmp),
        cycles: n,
    }
}

/// The headline as a cell: the total gap, and the mean beside it where the two
/// differ at the shown precision (`+1.23 % (mean +1.40 %)`).
pub fn cell(s: &Score) -> String {
    match (s.total_pct, s.mean_pct) {
        (Some(t), Some(m)) if format!("{t:+.2}") != format!("{m:+.2}") => {
            format!("{t:+.2} % (mean {m:+.2} %)")
        }
        (Some(t), _) => format!("{t:+.2} %"),
        _ => "—".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_small_cycle_cannot_tip_the_total() {
        // Three cycles at +2 % and one where the DP burns 79 g and the
        // strategy 1240 g (the case that lifted a mean to +182 %).
        let pairs = [
            (1000.0, Some(1020.0)),
            (2000.0, Some(2040.0)),
            (1500.0, Some(1530.0)),
            (79.0, Some(1240.0)),
        ];
        let all = score(pairs);
        assert!(all.mean_pct.unwrap() > 300.0);
        // The total weighs the small cycle by its fuel.
        assert!(all.total_pct.unwrap() < 30.0, "{all:?}");
        // Scored only where the DP burns the minimum, it drops out.
        let scored = score(pairs.into_iter().filter(|p| scored_in_pct(p.0)));
        assert_eq!(scored.cycles, 3);
        assert!((scored.total_pct.unwrap() - 2.0).abs() < 1e-12);
        assert!((scored.mean_pct.unwrap() - 2.0).abs() < 1e-12);
        assert_eq!(cell(&scored), "+2.00 %");
        assert!(cell(&all).contains("(mean +"), "{}", cell(&all));
    }

    #[test]
    fn missing_results_are_left_out_of_both_sums() {
        let s = score([(100.0, None), (200.0, Some(210.0))]);
        assert_eq!(s.cycles, 1);
        assert!((s.total_pct.unwrap() - 5.0).abs() < 1e-12);
        let none = score([(100.0, None)]);
        assert_eq!(none.total_pct, None);
        assert_eq!(cell(&none), "—");
    }
}
