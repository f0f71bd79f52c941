//! Regression tests for issue 15: every input listed there ends in a typed error
//! or one clear message and a non-zero exit, never a panic, an abort or a silent
//! truncation.

mod common;

use common::{emsbench, fails_with};

use emsbench::cycle::{self, DriveCycle};
use emsbench::error::CycleError;
use emsbench::limits::RangeError;
use emsbench::model::Model;
use emsbench::solver::{solve_dp, DpError, DpSettings, Problem};
use emsbench::vehicle::{Vehicle, VehicleConfig};

#[test]
fn sweep_refuses_a_nan_start_and_a_step_of_a_billion_points() {
    fails_with(&["sweep", "--soc-start", "NaN"], "--soc-start");
    fails_with(&["sweep", "--soc-start", "35"], "not a percentage");
    fails_with(&["sweep", "--s-step", "1e-12"], "at most 100000 points");
    fails_with(&["sweep", "--s-min", "NaN"], "--s-min");
}

#[test]
fn dp_estimates_memory_before_it_allocates() {
    // 93.7 GB at 1e-7 on UDDS: refused at once, with the figure and the way out.
    let err = fails_with(
        &["dp", "--cycle", "udds", "--soc-step", "1e-7"],
        "would need",
    );
    assert!(
        err.contains("GB") && err.contains("--max-memory") && err.contains("coarser"),
        "{err}"
    );
    // The limit is the user's: a small one refuses the default grid too.
    fails_with(
        &["dp", "--cycle", "udds", "--max-memory", "0.001"],
        "limit 1 MB",
    );
    fails_with(
        &["dp", "--cycle", "udds", "--max-memory", "NaN"],
        "--max-memory",
    );
    // The library refuses as well, with a typed error.
    let model = Model::new(Vehicle::builtin());
    let c = cycle::builtin("udds").unwrap();
    let p = Problem::build(&model, &c, 1e-7).unwrap();
    let settings = DpSettings {
        soc_step: 1e-7,
        ..DpSettings::default()
    };
    match solve_dp(&p, &settings, &|_| {}) {
        Err(DpError::Memory(m)) => assert!(m.needed_bytes > 90_000_000_000, "{m}"),
        other => panic!("expected a memory error, got {:?}", other.map(|s| s.status)),
    }
}

#[test]
fn a_coarse_grid_warns_and_a_percentage_is_refused() {
    let out = emsbench(&["dp", "--cycle", "nedc", "--soc-step", "0.1"]);
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("warning") && err.contains("grid tolerance"),
        "{err}"
    );
    let out = emsbench(&["dp", "--cycle", "nedc"]);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("warning"));
    fails_with(
        &["dp", "--cycle", "nedc", "--soc-step", "5"],
        "not a percentage",
    );
    // One range for every command.
    for cmd in ["dp", "convex", "export"] {
        let mut args = vec![cmd, "--cycle", "nedc", "--soc-step", "0.9"];
        if cmd == "export" {
            args.extend(["-o", "/dev/null"]);
        }
        fails_with(&args, "--soc-step must be a number in (0, 0.85]");
    }
    fails_with(
        &["run", "--soc-step", "0.9", "--out", "/tmp/emsbench-never"],
        "--soc-step must be a number in (0, 0.85]",
    );
}

#[test]
fn the_dp_refuses_a_grid_of_fewer_than_two_points() {
    let model = Model::new(Vehicle::builtin());
    let p = Problem::build(&model, &cycle::builtin("nedc").unwrap(), 0.001).unwrap();
    for step in [0.0, -1.0, f64::NAN, 2.0] {
        let settings = DpSettings {
            soc_step: step,
            ..DpSettings::default()
        };
        assert!(
            matches!(
                solve_dp(&p, &settings, &|_| {}),
                Err(DpError::Grid(RangeError { .. }))
            ),
            "{step}"
        );
    }
}

#[test]
fn run_refuses_a_bad_cycle_before_the_first_solve() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("r");
    let err = fails_with(
        &[
            "run",
            "--cycles",
            "nedc,tripp1",
            "--out",
            out_dir.to_str().unwrap(),
        ],
        "tripp1",
    );
    assert!(err.contains("unknown cycle"), "{err}");
    assert!(
        !out_dir.exists(),
        "nothing is written for a run that cannot start"
    );
}

#[test]
fn cycle_specs_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    fails_with(&["dp", "--cycle", d], "is a directory");
    fails_with(&["dp", "--cycle", "nedc*0"], "repeat count `0`");
    fails_with(&["dp", "--cycle", "nedc*x+udds"], "repeat count `x`");
    // A long composition is refused before it is built, in no time.
    let t = std::time::Instant::now();
    fails_with(&["dp", "--cycle", "nedc*100000"], "118000000 steps");
    assert!(t.elapsed().as_secs() < 30);
    let kmh = dir.path().join("neg.csv");
    std::fs::write(&kmh, "time_s,speed_kmh\n0,0\n1,-5\n2,0\n").unwrap();
    fails_with(
        &["dp", "--cycle", kmh.to_str().unwrap()],
        "neg.csv:3: column `speed_kmh`: negative speed -5",
    );
    assert!(matches!(
        cycle::resolve("nedc*0"),
        Err(CycleError::BadRepeat { .. })
    ));
    assert!(matches!(
        cycle::resolve("nedc*2000"),
        Err(CycleError::TooLong { .. })
    ));
    let neg = DriveCycle::new("x", vec![0.0, 1.0], vec![0.0, -1.0], None).unwrap_err();
    assert!(neg.to_string().contains("-1 m/s"), "{neg}");
}

#[test]
fn candidate_counts_are_checked_exactly() {
    // 1001 rear levels × (65 ISG levels + 1) = 66 066 candidates: more than a u16
    // index holds. The old check counted 1001 × 65 + 1 = 65 066 and let it pass.
    let mut cfg = VehicleConfig::builtin();
    cfg.control.u1_step = 0.001;
    cfg.control.isg_levels = 65;
    let err = cfg.validate("edited").unwrap_err().to_string();
    assert!(err.contains("66066 candidates"), "{err}");
    // Regeneration levels count too.
    let mut cfg = VehicleConfig::builtin();
    cfg.control.regen_levels = 40_000;
    assert!(cfg.validate("edited").is_err());
    // And a configuration built in code is validated like a file.
    let mut cfg = VehicleConfig::builtin();
    cfg.control.isg_levels = 65;
    cfg.control.u1_step = 0.001;
    assert!(Vehicle::from_config(cfg).is_err());
}
