//! Rule-based CDCS on the thesis's trip 1 (8 × NEDC): electric range, final SoC,
//! and the controller's rules visible in the trajectory.

use emsbench::cycle;
use emsbench::model::Model;
use emsbench::sim::{simulate, SimOptions};
use emsbench::strategy::RuleCdcs;
use emsbench::vehicle::Vehicle;

/// SoC may undershoot the target by at most this within the sustaining band.
const SOC_TOL: f64 = 0.01;

#[test]
fn trip1_electric_range_and_sustaining() {
    let model = Model::new(Vehicle::builtin());
    let c = cycle::builtin("trip1").unwrap();
    let run = simulate(&model, &c, &mut RuleCdcs::default(), &SimOptions::default()).unwrap();
    let m = &run.metrics;
    println!(
        "trip1 rule-cdcs: range {:?} km, {:.3} L/100 km, SoC {:.4}, loss {:.1} kJ, starts {}",
        m.charge_depleting_km, m.fuel_l_per_100km, m.soc_final, m.battery_loss_kj, m.engine_starts
    );
    let range = m
        .charge_depleting_km
        .expect("trip1 is longer than the electric range");
    assert!((40.0..=60.0).contains(&range), "electric range {range} km");
    assert!(
        m.soc_final >= m.soc_target - SOC_TOL && m.soc_final <= m.soc_target + 0.03,
        "{}",
        m.soc_final
    );
    // Sustaining: after the range, SoC stays near the target.
    let after: Vec<f64> = run
        .trajectory
        .samples
        .iter()
        .filter(|s| s.distance_m > (range + 2.0) * 1e3)
        .map(|s| s.soc)
        .collect();
    assert!(
        after.iter().all(|&s| (s - 0.2).abs() < 0.03),
        "SoC leaves the band"
    );
    // Charge depleting: no engine below 100 km/h unless the minimum on-time holds it.
    let first = &run.trajectory.samples[..run.trajectory.samples.len() / 4];
    for w in first.windows(6) {
        if w[5].engine_on && w.iter().all(|s| s.speed_mps < 90.0 / 3.6) {
            panic!(
                "engine on at {:.0} s in charge depletion below 90 km/h",
                w[5].time_s
            );
        }
    }
    // The engine never runs for less than the minimum on-time (4 s).
    let mut run_len = 0.0;
    for (k, s) in run.trajectory.samples.iter().enumerate().take(c.steps()) {
        let dt = c.time_s()[k + 1] - c.time_s()[k];
        if s.engine_on {
            run_len += dt;
        } else {
            assert!(
                run_len == 0.0 || run_len >= 4.0 - 1e-9,
                "engine ran {run_len} s before {} s",
                s.time_s
            );
            run_len = 0.0;
        }
    }
}

#[test]
fn deterministic_across_runs() {
    let model = Model::new(Vehicle::builtin());
    let c = cycle::builtin("wltc3b").unwrap();
    let a = simulate(&model, &c, &mut RuleCdcs::default(), &SimOptions::default()).unwrap();
    let b = simulate(&model, &c, &mut RuleCdcs::default(), &SimOptions::default()).unwrap();
    assert_eq!(a.metrics.fuel_g.to_bits(), b.metrics.fuel_g.to_bits());
    assert_eq!(a.trajectory.samples, b.trajectory.samples);
}
