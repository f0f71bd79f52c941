//! The convex cross-check on the DP's schedule agrees with the DP.

use emsbench::convex::{cross_check, socp::ConvexStatus, Schedule};
use emsbench::model::Model;
use emsbench::solver::{self, grid_tolerance, DpSettings, Problem};
use emsbench::{cycle, vehicle::Vehicle};

/// How close the convex solution on the true model must come to the DP.
const AGREEMENT: f64 = 0.01;

#[test]
fn convex_split_on_the_dp_schedule_matches_the_dp() {
    let model = Model::new(Vehicle::builtin());
    // Beyond the electric range, so the SoC target binds and the split matters.
    let trip = cycle::resolve("trip7").unwrap();
    let tables = model.tables(&trip).unwrap();
    let step = 0.001;
    let p = Problem::from_tables(&model, &trip, &tables, step);
    let dp = solver::solve_dp(&p, &DpSettings::default(), &|_| {});
    let schedule = Schedule::from_dp(&dp, &tables).unwrap();
    let (cc, sol, run) = cross_check(&model, &trip, &tables, &schedule).unwrap();
    assert_eq!(cc.status, ConvexStatus::Solved);
    let rel = (cc.fuel_corrected_g - dp.fuel_g) / dp.fuel_g;
    assert!(
        rel.abs() < AGREEMENT,
        "convex {} g vs DP {} g",
        cc.fuel_corrected_g,
        dp.fuel_g
    );
    // DP ≤ every strategy on the same model, up to the DP's grid error.
    assert!(rel >= -grid_tolerance(step), "{rel}");
    // The programme's own optimum: no worse than the DP's (continuous split),
    // up to the grid error and the fits.
    assert!(
        cc.objective_g <= dp.fuel_g * (1.0 + grid_tolerance(step)),
        "{cc:?}"
    );
    // The loss cone is tight at the optimum; the SoC path ends on the target.
    assert!(cc.relaxation_gap < 1e-3, "{cc:?}");
    let target = model.vehicle.config.battery.soc_final;
    assert!(sol.soc.last().unwrap() + 1e-6 >= target);
    assert!(
        (run.metrics.soc_final - target).abs() < 0.005,
        "{}",
        run.metrics.soc_final
    );
    // The fits: a step's quadratic against its hull.
    assert!(cc.fit_max_abs_g < 0.1, "{cc:?}");
}
