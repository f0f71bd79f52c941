//! The n-state DP over SoC × engine temperature × engine on/off (a car with an
//! `[engine.thermal]` model): its path burns in the simulator what it burnt in
//! the recursion, it is no worse than the one-state DP that ignores the
//! temperature nor than any strategy, it keeps its lower bound, its bits do not
//! depend on the thread count, and a car without a thermal model solves the
//! one-state problem it solved before, bit for bit.

use std::time::Instant;

use emsbench::cycle::{self, DriveCycle};
use emsbench::model::Model;
use emsbench::sim::{self, SimOptions};
use emsbench::solver::{self, DpSettings};
use emsbench::strategy::{self, StrategySettings};
use emsbench::vehicle::library;

/// Relative fuel tolerance of "DP ≤ strategy": the DP's grid error (as in
/// tests/dp.rs).
const GRID_TOL_REL: f64 = 0.005;
/// How far the replay's fuel may differ from the forward pass's (rounding of
/// a division taken per step against per second).
const REPLAY_TOL_REL: f64 = 1e-9;

fn model(name: &str) -> Model {
    Model::new(library::entry(name).unwrap().vehicle().unwrap())
}

/// The first `secs` seconds of a bundled cycle.
fn head(name: &str, secs: usize) -> DriveCycle {
    let c = cycle::builtin(name).unwrap();
    let n = secs + 1;
    DriveCycle::new(
        format!("{name}-{secs}s"),
        c.time_s()[..n].to_vec(),
        c.speed_mps()[..n].to_vec(),
        Some(c.grade()[..n].to_vec()),
    )
    .unwrap()
}

fn dp(m: &Model, c: &DriveCycle, settings: &DpSettings) -> solver::DpRun {
    solver::dp_on_cycle(m, c, settings, &|_| {}, Instant::now())
        .unwrap()
        .1
}

fn with_start(temp_k: f64) -> Model {
    let mut m = model("hyundai-sonata-fastsim");
    m.vehicle.engine.thermal.as_mut().unwrap().temp_start_k = temp_k;
    m
}

#[test]
fn the_thermal_dp_is_the_simulators_problem_and_beats_the_warm_map_dp_and_every_strategy() {
    let c = head("udds", 500);
    let coarse = DpSettings {
        soc_step: 0.002,
        temperature_step_k: Some(4.0),
        ..DpSettings::default()
    };
    for start_k in [295.15, 363.0] {
        let m = with_start(start_k);
        let r = dp(&m, &c, &coarse);
        let sol = &r.solution;
        assert_eq!(sol.status, solver::DpStatus::Optimal);
        assert!(!sol.slow_axes.is_empty(), "the temperature is a state");
        let run = r.run.as_ref().unwrap();
        // The recursion's model is the simulator's: the replayed path burns
        // what the forward pass summed.
        let (forward, replay) = (sol.fuel_g, run.metrics.fuel_g);
        assert!(
            (forward - replay).abs() <= REPLAY_TOL_REL * replay,
            "{start_k} K: forward {forward} g, replay {replay} g"
        );
        // The bound holds (a cold engine only burns more than the warm map).
        let l = sol
            .certificate
            .as_ref()
            .and_then(|c| c.lower_bound_g())
            .unwrap();
        assert!(l <= replay, "{start_k} K: bound {l} > {replay}");
        // Against the one-state DP that optimises the warm map (its path
        // replayed through the temperature).
        let one = dp(
            &m,
            &c,
            &DpSettings {
                temperature_step_k: None,
                ..coarse.clone()
            },
        );
        assert!(one.solution.slow_axes.is_empty());
        let one_fuel = one.run.unwrap().metrics.fuel_g;
        assert!(
            replay <= one_fuel * (1.0 + GRID_TOL_REL),
            "{start_k} K: thermal DP {replay} g > warm-map DP {one_fuel} g"
        );
        // Against every strategy on the same car (which sees the temperature).
        let tables = m.tables(&c).unwrap();
        for name in ["ecms-blended", "ecms-cdcs", "rule-cdcs"] {
            let mut st = strategy::build(name, &StrategySettings::default(), None).unwrap();
            let s = sim::simulate_tables(
                &m,
                &c,
                &tables,
                st.as_mut(),
                &SimOptions::default(),
                Instant::now(),
            )
            .unwrap();
            let f = s.metrics.fuel_corrected_g;
            assert!(
                run.metrics.fuel_corrected_g <= f * (1.0 + GRID_TOL_REL),
                "{start_k} K: DP {} g > {name} {f} g",
                run.metrics.fuel_corrected_g
            );
            assert!(l <= f, "{start_k} K: {name} {f} g below the bound {l} g");
        }
    }
    // A hot engine burns less than a cold one on the same trip.
    let cold = dp(&with_start(295.15), &c, &coarse).solution.fuel_g;
    let hot = dp(&with_start(363.0), &c, &coarse).solution.fuel_g;
    assert!(hot < cold, "hot {hot} g, cold {cold} g");
}

#[test]
fn the_thermal_dp_has_the_same_bits_on_one_thread_and_many() {
    let (m, c) = (with_start(295.15), head("udds", 300));
    let s = DpSettings {
        soc_step: 0.002,
        temperature_step_k: Some(5.0),
        ..DpSettings::default()
    };
    let solve = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| dp(&m, &c, &s).solution)
    };
    let (one, many) = (solve(1), solve(3));
    assert_eq!(one.path, many.path);
    assert_eq!(one.fuel_g.to_bits(), many.fuel_g.to_bits());
    assert_eq!(one.cost_to_go_g.to_bits(), many.cost_to_go_g.to_bits());
}

#[test]
fn a_car_without_a_thermal_model_solves_the_one_state_problem_bit_for_bit() {
    let (m, c) = (model("toyota-prius-like"), head("udds", 400));
    assert!(m.vehicle.engine.thermal.is_none());
    let with = dp(&m, &c, &DpSettings::default()).solution;
    let without = dp(
        &m,
        &c,
        &DpSettings {
            temperature_step_k: None,
            ..DpSettings::default()
        },
    )
    .solution;
    assert!(with.slow_axes.is_empty());
    assert_eq!(with.path, without.path);
    assert_eq!(with.fuel_g.to_bits(), without.fuel_g.to_bits());
    assert_eq!(with.soc, without.soc);
}

/// An exported problem carries the car's thermal model and each step's
/// engine flow, so `dp --problem` solves the n-state problem `dp --cycle`
/// solved: the same fuel, bit for bit, cold and hot.
#[test]
fn an_exported_thermal_problem_solves_to_the_same_bits_as_the_cycle() {
    let c = head("udds", 300);
    let settings = DpSettings {
        soc_step: 0.002,
        temperature_step_k: Some(4.0),
        ..DpSettings::default()
    };
    for start_k in [295.15, 363.0] {
        let m = with_start(start_k);
        let (problem, run) =
            solver::dp_on_cycle(&m, &c, &settings, &|_| {}, Instant::now()).unwrap();
        let direct = run.solution;
        assert!(!direct.slow_axes.is_empty(), "the thermal state was solved");
        let text = serde_json::to_string(&problem.to_file()).unwrap();
        assert!(text.contains("\"thermal\""), "the export carries the model");
        let back = solver::Problem::from_json(&text, "p.json").unwrap();
        let again = solver::solve_problem(&back, &settings, &|_| {}).unwrap();
        assert_eq!(direct.path, again.path, "start {start_k} K");
        let (a, b) = (
            direct.metrics(&problem).unwrap(),
            again.metrics(&back).unwrap(),
        );
        assert_eq!(a.fuel_g.to_bits(), b.fuel_g.to_bits(), "start {start_k} K");
    }
}

/// An edit that breaks a problem file.
type Edit = fn(&mut serde_json::Value);

/// A broken thermal field in a problem file is refused with the field named.
#[test]
fn a_problem_with_bad_thermal_fields_names_the_field() {
    let c = head("udds", 60);
    let problem = solver::Problem::build(&with_start(295.15), &c, 0.002).unwrap();
    let good: serde_json::Value = serde_json::to_value(problem.to_file()).unwrap();
    let cases: [(&str, Edit); 3] = [
        ("steps[3].thermal", |v| {
            v["steps"][3]
                .as_object_mut()
                .unwrap()
                .remove("thermal")
                .unwrap();
        }),
        ("speed_mps", |v| {
            v["steps"][5]["thermal"]["speed_mps"] = serde_json::json!(-1.0);
        }),
        ("temp_start_k", |v| {
            v["thermal"]["temp_start_k"] = serde_json::json!(-5.0);
        }),
    ];
    for (field, edit) in cases {
        let mut v = good.clone();
        edit(&mut v);
        let err = solver::Problem::from_json(&v.to_string(), "p.json")
            .err()
            .unwrap_or_else(|| panic!("{field}: accepted"))
            .to_string();
        assert!(err.contains(field), "{field}: {err}");
        assert!(err.contains("p.json"), "{err}");
    }
}
