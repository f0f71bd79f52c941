//! A user's own strategy joins a run through the registry (issue 16): it runs on
//! the same tables, keeps its registered name in the summary, its trajectory and
//! the report, and is scored against the DP like the suite's strategies.

use std::sync::atomic::AtomicBool;

use emsbench::model::Model;
use emsbench::results::{write_results, write_trajectory, RunMeta};
use emsbench::run::{self, CaseStatus, Registry, RunSpec};
use emsbench::sim::{least_fuel_feasible, StepContext, Strategy, TripInfo};
use emsbench::strategy::StrategySettings;
use emsbench::vehicle::Vehicle;

/// The least fuel at every step: all-electric while the battery lasts.
struct Greedy;

impl Strategy for Greedy {
    fn name(&self) -> &str {
        "calls-itself-something-else"
    }
    fn reset(&mut self, _trip: &TripInfo) {}
    fn decide(&mut self, ctx: &StepContext) -> Option<usize> {
        least_fuel_feasible(ctx)
    }
}

#[test]
fn a_registered_strategy_runs_and_is_reported() {
    let mut registry = Registry::builtin();
    registry
        .register("greedy", |_: &StrategySettings| {
            Ok(Box::new(Greedy) as Box<dyn Strategy>)
        })
        .unwrap();
    // Names that would break file names, or are taken, are refused.
    assert!(registry
        .register("Greedy Two", |_: &StrategySettings| Ok(
            Box::new(Greedy) as Box<dyn Strategy>
        ))
        .is_err());
    assert!(registry
        .register("dp", |_: &StrategySettings| Ok(
            Box::new(Greedy) as Box<dyn Strategy>
        ))
        .is_err());
    let spec = RunSpec {
        cycles: vec!["trip7".into()],
        strategies: ["dp", "greedy", "ecms-blended"].map(String::from).to_vec(),
        soc_step: 0.002,
        temperature_step_k: Some(emsbench::solver::dp::TEMP_STEP_K),
        tolerance: None,
        settings: StrategySettings::default(),
        estimate_errors_pct: Vec::new(),
        convex: false,
        max_memory_bytes: emsbench::limits::DEFAULT_MAX_MEMORY_BYTES,
        registry,
        sweep: None,
        pareto: Vec::new(),
    };
    assert!(spec.registry.check(&["nope".to_string()]).is_err());
    let dir = tempfile::tempdir().unwrap();
    let model = Model::new(Vehicle::builtin());
    let output = run::run(
        &model,
        &spec,
        &AtomicBool::new(false),
        &|c| write_trajectory(dir.path(), c).unwrap(),
        &|_| {},
    );
    let greedy = output
        .cases
        .iter()
        .find(|c| c.row.strategy == "greedy")
        .unwrap();
    let dp = output
        .cases
        .iter()
        .find(|c| c.row.strategy == "dp")
        .unwrap();
    assert_eq!(greedy.row.status, CaseStatus::Ok);
    assert!(greedy.row.gap_pct.is_some());
    assert!(dp.row.fuel_corrected_g.unwrap() <= greedy.row.fuel_corrected_g.unwrap());
    let meta = RunMeta {
        run_id: "t".into(),
        started_utc: String::new(),
        command: vec![],
        cases_wall_s: 0.0,
        wall_s: 0.0,
        interrupted: false,
        experiments: false,
    };
    write_results(dir.path(), &model, &spec, &output, &meta).unwrap();
    assert!(dir.path().join("trajectories/trip7__greedy.csv").is_file());
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(
        report.contains("| greedy |"),
        "the report lists the user's strategy"
    );
    let summary = std::fs::read_to_string(dir.path().join("summary.csv")).unwrap();
    assert!(summary.contains("trip7,greedy,ok"));
}
