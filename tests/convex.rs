//! The convex cross-check on the DP's schedule agrees with the DP; on a causal
//! strategy's schedule it improves on the strategy and stays above the DP.

use emsbench::convex::{cross_check, socp::ConvexStatus, socp::FuelModel, Schedule};
use emsbench::cycle::DriveCycle;
use emsbench::model::{CandidateTable, Model};
use emsbench::sim::{self, SimOptions};
use emsbench::solver::{self, DpSettings, DpSolution, Problem};
use emsbench::strategy::{self, StrategySettings};
use emsbench::{cycle, vehicle::Vehicle};

/// How close the convex solution on the true model must come to the DP.
const AGREEMENT: f64 = 0.01;
/// The loss cone's largest relative slack at the solver's point.
const TIGHT: f64 = 1e-6;
/// Bound violation allowed to the polished (tight) point: rounding only.
const POLISH_TOL: f64 = 1e-9;

/// The DP's SoC grid spacing in these tests.
const STEP: f64 = 0.001;

/// trip7 (beyond the electric range, so the SoC target binds and the split
/// matters), its candidate tables and its DP solution.
fn trip7() -> (Model, DriveCycle, Vec<CandidateTable>, DpSolution) {
    let model = Model::new(Vehicle::builtin());
    let trip = cycle::resolve("trip7").unwrap();
    let tables = model.tables(&trip).unwrap();
    let p = Problem::from_tables(&model, &trip, &tables, STEP);
    let dp = solver::solve_certified(&p, &DpSettings::default(), None, &|_| {}).unwrap();
    (model, trip, tables, dp)
}

/// The DP's proven lower bound on the optimum.
fn lower(dp: &DpSolution) -> f64 {
    dp.certificate
        .as_ref()
        .and_then(|c| c.lower_bound_g())
        .expect("a lower bound on trip7")
}

#[test]
fn convex_split_on_the_dp_schedule_matches_the_dp() {
    let (model, trip, tables, dp) = trip7();
    let schedule = Schedule::from_dp(&dp, &tables).unwrap();
    let (cc, sol, run) = cross_check(&model, &trip, &tables, &schedule, FuelModel::Hull).unwrap();
    assert_eq!(cc.status, ConvexStatus::Solved);
    let rel = (cc.fuel_corrected_g - dp.fuel_g) / dp.fuel_g;
    assert!(
        rel.abs() < AGREEMENT,
        "convex {} g vs DP {} g",
        cc.fuel_corrected_g,
        dp.fuel_g
    );
    // No schedule's split below the DP's proven lower bound on the optimum.
    assert!(cc.fuel_corrected_g >= lower(&dp), "{cc:?}");
    // The programme's own optimum: no worse than the DP's (continuous split on
    // the exact hull), up to the DP's bracket.
    assert!(
        cc.objective_g <= dp.fuel_g + (dp.fuel_g - lower(&dp)),
        "{cc:?}"
    );
    // The loss cone is tight at the optimum; the polished point is feasible;
    // the SoC path ends on the target and the run follows it.
    assert!(cc.relaxation_gap <= TIGHT, "{cc:?}");
    assert!(cc.polish_violation <= POLISH_TOL, "{cc:?}");
    let target = model.vehicle.config.battery.soc_final;
    assert!(sol.soc.last().unwrap() + 1e-6 >= target);
    assert!(
        (run.metrics.soc_final - target).abs() < 0.005,
        "{}",
        run.metrics.soc_final
    );
    assert!(cc.soc_tracking_max < 0.005, "{cc:?}");
    // The fits: a step's quadratic against its hull, and the component maps.
    assert!(cc.fit_max_abs_g < 0.1, "{cc:?}");
    let c = cc
        .component_fits
        .as_ref()
        .expect("a through-the-road car has fits");
    assert!(c.engine.fits > 0 && c.motor.fits > 0 && c.isg.fits > 0);
    for e in [&c.engine, &c.motor, &c.isg] {
        assert!(e.max_rel < 0.01 && e.rms_w <= e.max_abs_w, "{c:?}");
    }
}

#[test]
fn convex_split_on_the_rule_schedule_lies_between_the_dp_and_the_rule() {
    let (model, trip, tables, dp) = trip7();
    let mut rule = strategy::build("rule-cdcs", &StrategySettings::default(), None).unwrap();
    let run = sim::simulate_tables(
        &model,
        &trip,
        &tables,
        rule.as_mut(),
        &SimOptions::default(),
        std::time::Instant::now(),
    )
    .unwrap();
    let rule_g = run.metrics.fuel_corrected_g;
    let schedule = Schedule::from_run("rule-cdcs", &run.trajectory, rule_g, &tables).unwrap();
    for model_kind in [FuelModel::Hull, FuelModel::Quadratic] {
        let (cc, _, _) = cross_check(&model, &trip, &tables, &schedule, model_kind).unwrap();
        assert_eq!(cc.status, ConvexStatus::Solved, "{model_kind:?}");
        assert!(cc.relaxation_gap <= TIGHT, "{cc:?}");
        // The optimal split on the rule's engine schedule: no worse than the
        // rule's own split, no better than the DP's optimum.
        assert!(cc.fuel_corrected_g <= rule_g, "{cc:?} vs rule {rule_g}");
        assert!(
            cc.fuel_corrected_g >= lower(&dp),
            "{cc:?} vs the DP's lower bound {}",
            lower(&dp)
        );
    }
}
