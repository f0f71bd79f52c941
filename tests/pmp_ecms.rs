//! PMP shooting, the ECMS variants and the equivalence-factor sweep against the
//! DP reference (issue 4's "must show").

use emsbench::analysis::{sweep, SweepSettings};
use emsbench::cycle::{self, DriveCycle};
use emsbench::model::Model;
use emsbench::sim::{simulate_tables, SimOptions};
use emsbench::solver::{
    shoot_pmp, solve_dp, DpSettings, PmpPolicy, PmpSettings, PmpStatus, Problem,
};
use emsbench::strategy::{build, Ecms, EcmsMode, EcmsSettings, StrategySettings};
use emsbench::vehicle::{Vehicle, VehicleConfig};

mod reference;
use rayon::prelude::*;

/// DP grid of these tests (coarser than the default to keep CI short).
const STEP: f64 = 0.002;
/// PMP within this of DP (Kim, Cha & Peng 2011: about 1 %).
const PMP_VS_DP: f64 = 0.01;

fn now() -> std::time::Instant {
    std::time::Instant::now()
}

struct TripResult {
    name: &'static str,
    dp: f64,
    /// The DP's proven lower bound on the optimum.
    lower: f64,
    pmp: f64,
    others: Vec<(String, f64)>,
}

fn evaluate(model: &Model, name: &'static str) -> TripResult {
    let c = cycle::builtin(name).unwrap();
    let tables = model.tables(&c).unwrap();
    let dp = reference::certified_dp(model, &c, &tables, STEP, name);
    let lower = reference::lower_bound_g(&dp, name);
    let opts = SimOptions::default();
    let pmp = shoot_pmp(model, &c, &tables, &PmpSettings::default(), &opts).unwrap();
    assert_eq!(pmp.status, PmpStatus::Optimal, "{name}");
    let settings = StrategySettings::default();
    let others = ["ecms-blended", "ecms-cdcs", "aecms", "rule-cdcs"]
        .iter()
        .map(|&s| {
            let mut strat = build(s, &settings, None).unwrap();
            let r = simulate_tables(model, &c, &tables, strat.as_mut(), &opts, now()).unwrap();
            (s.to_string(), r.metrics.fuel_corrected_g)
        })
        .collect();
    TripResult {
        name,
        dp: dp.fuel_g,
        lower,
        pmp: pmp.run.metrics.fuel_corrected_g,
        others,
    }
}

#[test]
fn pmp_near_dp_and_no_strategy_below_dp_on_every_trip() {
    let model = Model::new(Vehicle::builtin());
    let names: Vec<&'static str> = cycle::trip_names().collect();
    let results: Vec<TripResult> = names
        .par_iter()
        .map(|&name| evaluate(&model, name))
        .collect();
    for r in &results {
        let gap = (r.pmp - r.dp) / r.dp;
        println!(
            "{}: dp {:.1} g, pmp {:.1} g ({:+.2} %)",
            r.name,
            r.dp,
            r.pmp,
            100.0 * gap
        );
        assert!(
            gap.abs() <= PMP_VS_DP,
            "{}: pmp {} vs dp {}",
            r.name,
            r.pmp,
            r.dp
        );
        for (s, fuel) in r.others.iter().chain([("pmp".to_string(), r.pmp)].iter()) {
            println!(
                "    {s}: {fuel:.1} g ({:+.2} %)",
                100.0 * (fuel - r.dp) / r.dp
            );
            assert!(
                *fuel >= r.lower,
                "{}: {s} {fuel} below the DP's proven lower bound {}",
                r.name,
                r.lower
            );
        }
    }
    // Trip 1, the thesis's comparison: both ECMS variants at or below rule-cdcs.
    let t1 = results.iter().find(|r| r.name == "trip1").unwrap();
    let get = |s: &str| t1.others.iter().find(|(n, _)| n == s).unwrap().1;
    assert!(get("ecms-blended") < get("rule-cdcs"));
    assert!(get("ecms-cdcs") <= get("rule-cdcs"));
}

#[test]
fn ecms_const_at_the_pmp_s0_reproduces_pmp() {
    // The pure constant-co-state policy (start fuel booked myopically) and
    // ecms-const without its heuristics are the same Hamiltonian minimisation.
    let model = Model::new(Vehicle::builtin());
    let c = cycle::builtin("trip7").unwrap();
    let tables = model.tables(&c).unwrap();
    let opts = SimOptions::default();
    let settings = PmpSettings {
        engine_costate: false,
        ..PmpSettings::default()
    };
    let pmp = shoot_pmp(&model, &c, &tables, &settings, &opts).unwrap();
    assert_eq!(pmp.status, PmpStatus::Optimal);
    let plain = EcmsSettings {
        start_penalty_low_kw: 0.0,
        start_penalty_high_kw: 0.0,
        min_on_time_s: 0.0,
        ..EcmsSettings::default()
    };
    let s0 = pmp.s0;
    let mut ecms = Ecms::new(EcmsMode::Const(s0), plain);
    let e = simulate_tables(&model, &c, &tables, &mut ecms, &opts, now()).unwrap();
    // The policy itself at s0 (the shooting's result may splice two paths where
    // SoC_N jumps; the policy does not).
    let mut policy = PmpPolicy::new(s0, false);
    let p = simulate_tables(&model, &c, &tables, &mut policy, &opts, now()).unwrap();
    let p = &p.metrics;
    let rel = (e.metrics.fuel_g - p.fuel_g).abs() / p.fuel_g;
    println!(
        "trip7: pmp policy (no engine co-state) s0 = {s0:.5}: {:.2} g; ecms-const: {:.2} g; \
         shooting result {:.2} g (splice at {:?})",
        p.fuel_g, e.metrics.fuel_g, pmp.run.metrics.fuel_g, pmp.switch_step
    );
    assert!(rel <= 1e-3, "{rel}");
}

#[test]
fn pmp_constraint_inactive_and_unreachable() {
    let model = Model::new(Vehicle::builtin());
    // WLTC 3b (23 km) is within the electric range.
    let c = cycle::builtin("wltc3b").unwrap();
    let tables = model.tables(&c).unwrap();
    let sol = shoot_pmp(
        &model,
        &c,
        &tables,
        &PmpSettings::default(),
        &SimOptions::default(),
    )
    .unwrap();
    assert_eq!(sol.status, PmpStatus::Inactive);
    assert_eq!(sol.s0.to_bits(), 0.0f64.to_bits());
    assert_eq!(sol.iterations, 1);
    assert!(sol.run.metrics.soc_final >= 0.2);
    // A minute at rest cannot lift SoC from 90 % to 94 %.
    let mut cfg = VehicleConfig::builtin();
    cfg.battery.soc_final = 0.94;
    let model = Model::new(Vehicle::from_config(cfg).unwrap());
    let rest = DriveCycle::new(
        "rest",
        (0..=60).map(f64::from).collect(),
        vec![0.0; 61],
        None,
    )
    .unwrap();
    let tables = model.tables(&rest).unwrap();
    let sol = shoot_pmp(
        &model,
        &rest,
        &tables,
        &PmpSettings::default(),
        &SimOptions::default(),
    )
    .unwrap();
    match sol.status {
        PmpStatus::Unreachable { soc_final } => assert!(soc_final < 0.94),
        other => panic!("an unreachable target gave {other:?}"),
    }
    assert!(sol.iterations < 20);
}

#[test]
fn dynamic_costate_also_meets_the_target_near_dp() {
    let model = Model::new(Vehicle::builtin());
    let c = cycle::builtin("trip7").unwrap();
    let tables = model.tables(&c).unwrap();
    let settings = PmpSettings {
        dynamic_costate: true,
        ..PmpSettings::default()
    };
    let sol = shoot_pmp(&model, &c, &tables, &settings, &SimOptions::default()).unwrap();
    assert_eq!(sol.status, PmpStatus::Optimal);
    let m = &sol.run.metrics;
    assert!(
        m.soc_final >= 0.2 && m.soc_final <= 0.2 + 0.01,
        "{}",
        m.soc_final
    );
    let p = Problem::from_tables(&model, &c, &tables, STEP);
    let dp = solve_dp(
        &p,
        &DpSettings {
            soc_step: STEP,
            ..DpSettings::default()
        },
        &|_| {},
    )
    .unwrap();
    let gap = (m.fuel_corrected_g - dp.fuel_g) / dp.fuel_g;
    println!(
        "trip7 dynamic co-state: {:.1} g vs dp {:.1} g",
        m.fuel_corrected_g, dp.fuel_g
    );
    assert!(gap.abs() <= PMP_VS_DP);
    // s(t) varies along the path (it is not the constant-s policy).
    let s: Vec<f64> = sol
        .run
        .trajectory
        .samples
        .iter()
        .filter_map(|x| x.s)
        .collect();
    let (lo, hi) = s
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
    assert!(hi > lo, "constant s under the dynamic co-state");
}

#[test]
fn sweep_on_nedc_orders_the_factors_and_gives_the_defaults() {
    let model = Model::new(Vehicle::builtin());
    let c = cycle::builtin("nedc").unwrap();
    let tables = model.tables(&c).unwrap();
    let ecms = EcmsSettings::default();
    let r = sweep(&model, &c, &tables, &ecms, &SweepSettings::default()).unwrap();
    println!(
        "nedc sweep: s_dis {:.4}, s_sustain {:.4}, s_chg {:.4}, s_neutral {:?}",
        r.s_dis, r.s_sustain, r.s_chg, r.s_neutral
    );
    assert!(r.s_dis > r.s_sustain && r.s_sustain > r.s_chg && r.s_chg > 0.0);
    // The built-in car's [factors] were taken from this sweep (rounded).
    let f = model.vehicle.factors.unwrap();
    assert!((f.s_sustain - r.s_sustain).abs() < 0.01, "{}", r.s_sustain);
    assert!((f.s_chg - r.s_chg).abs() < 0.01, "{}", r.s_chg);
    assert!((f.s_dis - r.s_dis).abs() < 0.01, "{}", r.s_dis);
    // Each point is a real run: fuel rises as battery use falls.
    let ordered = r
        .points
        .windows(2)
        .all(|w| w[1].battery_mj <= w[0].battery_mj + 1e-6);
    assert!(ordered, "battery energy not falling with s");
}
