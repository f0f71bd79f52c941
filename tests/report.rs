//! The report's derived series agree with the simulator's metrics.

use emsbench::model::Model;
use emsbench::report::sections::factors::s_stats;
use emsbench::report::sections::per_cycle::{cumulative_fuel, cumulative_loss};
use emsbench::sim::{self, SimOptions};
use emsbench::strategy;
use emsbench::vehicle::Vehicle;
use emsbench::{cycle, plot};

/// Relative agreement of a re-integrated total with the simulator's.
const SUM_RTOL: f64 = 1e-9;

#[test]
fn cumulative_series_end_on_the_metrics() {
    let model = Model::new(Vehicle::builtin());
    // Long enough that the engine runs and starts.
    let trip = cycle::resolve("wltc3b*3").unwrap();
    let settings = strategy::StrategySettings::default();
    for name in ["rule-cdcs", "ecms-blended"] {
        let mut s = strategy::build(name, &settings, None).unwrap();
        let run = sim::simulate(&model, &trip, s.as_mut(), &SimOptions::default()).unwrap();
        let m = &run.metrics;
        assert!(m.engine_starts > 0, "{name}: no start, a weak test");
        let fuel = cumulative_fuel(&run.trajectory, model.vehicle.engine.start_fuel_g);
        let (km, g) = *fuel.last().unwrap();
        assert!((km - m.distance_km).abs() < 1e-9);
        assert!(
            (g - m.fuel_g).abs() <= SUM_RTOL * m.fuel_g,
            "{name}: {g} vs {}",
            m.fuel_g
        );
        assert!(fuel.windows(2).all(|w| w[1].1 >= w[0].1), "fuel decreases");
        let loss = cumulative_loss(&run.trajectory);
        let kj = loss.last().unwrap().1;
        assert!(
            (kj - m.battery_loss_kj).abs() <= SUM_RTOL * m.battery_loss_kj,
            "{name}: {kj} vs {}",
            m.battery_loss_kj
        );
        let stats = s_stats(&run.trajectory, None);
        assert_eq!(stats.is_some(), name != "rule-cdcs", "{name}: {stats:?}");
        if let (Some((mean, sd)), Some(s_mean)) = (stats, m.s_mean) {
            assert!((mean - s_mean).abs() < 1e-9 && sd >= 0.0);
        }
    }
}

#[test]
fn efficiency_contours_lie_on_their_level() {
    let model = Model::new(Vehicle::builtin());
    let e = &model.vehicle.engine;
    let grid = plot::EfficiencyGrid::of(e);
    let peak = grid.peak();
    assert!((0.3..0.5).contains(&peak), "peak brake efficiency {peak}");
    let levels = grid.levels();
    assert!(levels.len() >= 4 && levels.iter().all(|&l| l < peak));
    for level in levels {
        let segs = grid.contour(level);
        assert!(!segs.is_empty(), "no {level} contour");
        for s in segs {
            for (rpm, nm) in s {
                let w = rpm * emsbench::vehicle::RPM;
                let eta = nm * w / (e.fuel_gps.eval(w, nm) * e.lhv_j_per_g);
                // Linear interpolation inside a grid cell: close, not exact.
                assert!(
                    (eta - level).abs() < 0.01,
                    "{level}: η = {eta} at {rpm} rpm, {nm} Nm"
                );
            }
        }
    }
}
