//! Property tests of the battery step, the one SoC-dependent part of the model.

use emsbench::vehicle::{BatteryLimit, Vehicle};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// An allowed step satisfies the circuit equation, stays in the window and
    /// respects the current limits; a rejected one names a limit that really binds.
    #[test]
    fn step_solves_the_circuit_and_respects_limits(soc in 0.10f64..0.95, p in -80e3f64..120e3, dt in 0.1f64..5.0) {
        let b = Vehicle::builtin().battery;
        match b.step(soc, p, dt) {
            Ok(s) => {
                let back = s.voc_v * s.current_a - s.r_ohm * s.current_a * s.current_a;
                prop_assert!((back - p).abs() <= 1e-9 * p.abs().max(1.0));
                prop_assert!(s.soc_next >= b.soc_min && s.soc_next <= b.soc_max);
                prop_assert!(s.current_a <= b.current_max_discharge_a && -s.current_a <= b.current_max_charge_a);
                prop_assert!(s.loss_w >= 0.0 && s.loss_w.is_finite());
            }
            Err(BatteryLimit::DischargeCurrent(i)) => prop_assert!(i > b.current_max_discharge_a),
            Err(BatteryLimit::ChargeCurrent(i)) => prop_assert!(i > b.current_max_charge_a),
            Err(BatteryLimit::BelowSocMin(s)) => prop_assert!(s < b.soc_min),
            Err(BatteryLimit::AboveSocMax(s)) => prop_assert!(s > b.soc_max),
            Err(BatteryLimit::PowerBeyondCapability) => {
                let (voc, r) = b.voc_r(soc, p);
                prop_assert!(voc * voc < 4.0 * r * p);
            }
        }
    }

    /// More terminal power never leaves more charge: the monotonicity the DP's
    /// pruning and boundary line rely on.
    #[test]
    fn next_soc_falls_with_power(soc in 0.2f64..0.9, p in -40e3f64..40e3, dp in 0.0f64..10e3) {
        let b = Vehicle::builtin().battery;
        if let (Ok(lo), Ok(hi)) = (b.step(soc, p, 1.0), b.step(soc, p + dp, 1.0)) {
            prop_assert!(hi.soc_next <= lo.soc_next);
            prop_assert!(hi.current_a >= lo.current_a);
        }
    }
}
