//! The DP reference solver: determinism across thread counts, exact pruning,
//! problem export round trip, grid convergence, the DP ≤ strategy invariant, and
//! infeasible problems reported as such.

use emsbench::cycle::{self, DriveCycle};
use emsbench::model::Model;
use emsbench::sim::{simulate, simulate_tables, Replay, SimOptions};
use emsbench::solver::{solve_dp, DpSettings, DpStatus, Problem};
use emsbench::strategy::RuleCdcs;
use emsbench::vehicle::{Vehicle, VehicleConfig};

/// Relative fuel tolerance of the DP ≤ strategy invariant: the DP's grid error
/// (the grid study puts 0.2 % vs 0.1 % spacing well inside this).
const GRID_TOL_REL: f64 = 0.005;
/// SoC tolerance of the final constraint.
const SOC_TOL: f64 = 1e-9;

fn settings(step: f64) -> DpSettings {
    DpSettings {
        soc_step: step,
        ..DpSettings::default()
    }
}

fn solve_in_pool(p: &Problem, s: &DpSettings, threads: usize) -> emsbench::solver::DpSolution {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| solve_dp(p, s, &|_| {}).unwrap())
}

#[test]
fn identical_with_one_and_two_threads() {
    let model = Model::new(Vehicle::builtin());
    let c = cycle::builtin("wltc3b").unwrap();
    let p = Problem::build(&model, &c, 0.002).unwrap();
    let a = solve_in_pool(&p, &settings(0.002), 1);
    let b = solve_in_pool(&p, &settings(0.002), 2);
    assert_eq!(a.fuel_g.to_bits(), b.fuel_g.to_bits());
    assert_eq!(a.cost_to_go_g.to_bits(), b.cost_to_go_g.to_bits());
    assert_eq!(a.path, b.path);
    assert!(a
        .soc
        .iter()
        .zip(&b.soc)
        .all(|(x, y)| x.to_bits() == y.to_bits()));
}

#[test]
fn simd_build_gives_the_same_bits() {
    let model = Model::new(Vehicle::builtin());
    let c = cycle::builtin("us06").unwrap();
    let p = Problem::build(&model, &c, 0.002).unwrap();
    let a = solve_dp(&p, &settings(0.002), &|_| {}).unwrap();
    let b = solve_dp(
        &p,
        &DpSettings {
            kernel: Some(emsbench::solver::dp::Kernel::Portable),
            ..settings(0.002)
        },
        &|_| {},
    )
    .unwrap();
    assert_eq!(a.cost_to_go_g.to_bits(), b.cost_to_go_g.to_bits());
    assert_eq!(a.fuel_g.to_bits(), b.fuel_g.to_bits());
    assert_eq!(a.path, b.path);
}

#[test]
fn pruning_never_changes_the_optimum() {
    let model = Model::new(Vehicle::builtin());
    for name in ["wltc3b", "us06", "artemis-urban"] {
        let c = cycle::builtin(name).unwrap();
        let p = Problem::build(&model, &c, 0.002).unwrap();
        let pruned = solve_dp(&p, &settings(0.002), &|_| {}).unwrap();
        let full = solve_dp(
            &p,
            &DpSettings {
                prune: false,
                ..settings(0.002)
            },
            &|_| {},
        )
        .unwrap();
        assert!(pruned.pruned_stages > 0, "{name}: the rule never applied");
        assert_eq!(
            pruned.cost_to_go_g.to_bits(),
            full.cost_to_go_g.to_bits(),
            "{name}"
        );
        assert_eq!(pruned.fuel_g.to_bits(), full.fuel_g.to_bits(), "{name}");
        assert_eq!(pruned.path, full.path, "{name}");
    }
}

#[test]
fn exported_problem_gives_the_same_optimum() {
    let model = Model::new(Vehicle::builtin());
    let c = cycle::builtin("udds").unwrap();
    let p = Problem::build(&model, &c, 0.002).unwrap();
    let text = serde_json::to_string(&p.to_file()).unwrap();
    let back = Problem::from_json(&text, "udds.json").unwrap();
    let a = solve_dp(&p, &settings(0.002), &|_| {}).unwrap();
    let b = solve_dp(&back, &settings(0.002), &|_| {}).unwrap();
    assert_eq!(a.fuel_g.to_bits(), b.fuel_g.to_bits());
    assert_eq!(a.path, b.path);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["format"], "emsbench.problem.v1");
    for key in ["init", "final_min", "min", "max", "step"] {
        assert!(v["soc"][key].is_f64(), "soc.{key}");
    }
    for key in [
        "capacity_ah",
        "soc_breakpoints",
        "voc_v",
        "r_discharge_ohm",
        "r_charge_ohm",
        "current_max_discharge_a",
        "current_max_charge_a",
    ] {
        assert!(!v["battery"][key].is_null(), "battery.{key}");
    }
    assert!(v["engine_start_fuel_g"].is_f64());
    let s0 = &v["steps"][0];
    assert!(
        s0["dt_s"].is_f64()
            && s0["fuel_g"].is_array()
            && s0["power_w"].is_array()
            && s0["engine_on"].is_array()
    );
    // A malformed file is an error naming the field, not a panic.
    let bad = text.replacen("\"emsbench.problem.v1\"", "\"other\"", 1);
    assert!(Problem::from_json(&bad, "bad.json")
        .unwrap_err()
        .to_string()
        .contains("`format`"));
}

/// A vehicle that starts the trip at 30 % so that the final constraint binds on a
/// short cycle.
fn low_start() -> Model {
    let mut cfg = VehicleConfig::builtin();
    cfg.battery.soc_init = 0.30;
    Model::new(Vehicle::from_config(cfg).unwrap())
}

#[test]
fn grid_refinement_converges() {
    let model = low_start();
    let c = cycle::builtin("nedc").unwrap().repeat(2).unwrap();
    let fuel: Vec<f64> = [0.004, 0.002, 0.001, 0.0005]
        .iter()
        .map(|&step| {
            let p = Problem::build(&model, &c, step).unwrap();
            let s = solve_dp(&p, &settings(step), &|_| {}).unwrap();
            assert_eq!(s.status, DpStatus::Optimal);
            assert!(*s.soc.last().unwrap() >= 0.2 - SOC_TOL);
            s.fuel_g
        })
        .collect();
    println!("nedc*2 from 30 %: fuel at 0.4/0.2/0.1/0.05 % = {fuel:?}");
    let rel = (fuel[2] - fuel[3]).abs() / fuel[3];
    assert!(rel <= 0.002, "0.1 % vs 0.05 %: {rel}");
    assert!(
        fuel[0] > 100.0,
        "the constraint binds: the car must burn fuel"
    );
}

#[test]
fn dp_is_below_rule_cdcs_on_every_cycle_and_trip() {
    let model = Model::new(Vehicle::builtin());
    let names: Vec<&str> = cycle::builtin_names()
        .iter()
        .copied()
        .chain(cycle::trip_names())
        .collect();
    for name in names {
        let c = cycle::builtin(name).unwrap();
        let tables = model.tables(&c).unwrap();
        let p = Problem::from_tables(&model, &c, &tables, 0.002);
        let sol = solve_dp(&p, &settings(0.002), &|_| {}).unwrap();
        assert_eq!(sol.status, DpStatus::Optimal, "{name}");
        let soc_n = *sol.soc.last().unwrap();
        assert!(soc_n >= 0.2 - SOC_TOL, "{name}: final SoC {soc_n}");
        // The reported fuel is the forward simulation's: replaying the path
        // through the simulator gives the same figure.
        let mut replay = Replay::new("dp", sol.path.clone(), vec![], vec![]);
        let run = simulate_tables(
            &model,
            &c,
            &tables,
            &mut replay,
            &SimOptions::default(),
            std::time::Instant::now(),
        )
        .unwrap();
        assert!(
            (run.metrics.fuel_g - sol.fuel_g).abs() <= 1e-9 * sol.fuel_g.max(1.0),
            "{name}"
        );
        let rule = simulate(&model, &c, &mut RuleCdcs::default(), &SimOptions::default()).unwrap();
        let r = rule.metrics.fuel_corrected_g;
        println!("{name}: dp {:.1} g, rule-cdcs {r:.1} g", sol.fuel_g);
        assert!(
            sol.fuel_g <= r * (1.0 + GRID_TOL_REL) + 1e-9,
            "{name}: dp {} > rule-cdcs {r}",
            sol.fuel_g
        );
    }
}

#[test]
fn infeasible_problems_are_reported() {
    // Unreachable target: end at 95 % after starting at 90 % on a short cycle.
    let mut cfg = VehicleConfig::builtin();
    cfg.battery.soc_final = 0.95;
    let model = Model::new(Vehicle::from_config(cfg).unwrap());
    let c = cycle::builtin("udds").unwrap();
    let p = Problem::build(&model, &c, 0.002).unwrap();
    let s = solve_dp(&p, &settings(0.002), &|_| {}).unwrap();
    match s.status {
        DpStatus::Infeasible { step, reason, .. } => {
            assert_eq!(step, c.steps());
            assert!(reason.contains("cannot be reached"), "{reason}");
        }
        DpStatus::Optimal => panic!("an unreachable target was solved"),
    }
    // A cycle the car cannot follow stops the problem build with the step.
    let rocket =
        DriveCycle::new("rocket", vec![0.0, 1.0, 2.0], vec![0.0, 0.0, 40.0], None).unwrap();
    let err = Problem::build(&Model::new(Vehicle::builtin()), &rocket, 0.002).unwrap_err();
    assert!(
        matches!(err, emsbench::model::TablesError::CannotFollow(ref e) if e.step == 1),
        "{err}"
    );
}
