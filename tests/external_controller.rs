//! The external-process controller (issue 34): the Python ECMS example
//! through the JSON-lines protocol equals the Rust `ecms-const` bit for bit,
//! and a controller that crashes, hangs, answers garbage or an infeasible
//! candidate fails its case with the reason.

use std::time::Duration;

use emsbench::cycle;
use emsbench::error::SimError;
use emsbench::model::Model;
use emsbench::sim::{simulate, SimOptions};
use emsbench::strategy::{Ecms, EcmsMode, EcmsSettings, External, ExternalSettings};
use emsbench::vehicle::Vehicle;

/// The step timeout of the tests that must answer [s] (CI machines are slow).
const ANSWER_TIMEOUT_S: f64 = 30.0;

fn external(cmd: &str, timeout_s: f64) -> External {
    External::new(
        "external",
        ExternalSettings {
            command: cmd.to_string(),
            step_timeout: Duration::from_secs_f64(timeout_s),
        },
    )
}

fn example() -> String {
    format!(
        "python3 {}/examples/ecms_controller.py",
        env!("CARGO_MANIFEST_DIR")
    )
}

#[test]
fn the_python_ecms_equals_rust_ecms_const_bit_for_bit() {
    let model = Model::new(Vehicle::builtin());
    // A city cycle (starts, stops, the minimum on-time) and a generated one;
    // two factors, so that the engine runs and the battery charges and discharges.
    let synth = cycle::synth::generate(&["udds".into(), "artemis-urban".into()], 3, 6.0).unwrap();
    for (c, s) in [
        (cycle::resolve("artemis-urban").unwrap(), 2.6),
        (synth, 4.0),
    ] {
        let rust = simulate(
            &model,
            &c,
            &mut Ecms::new(EcmsMode::Const(s), EcmsSettings::default()),
            &SimOptions::default(),
        )
        .unwrap();
        let cmd = format!("{} --s {s}", example());
        let py = simulate(
            &model,
            &c,
            &mut external(&cmd, ANSWER_TIMEOUT_S),
            &SimOptions::default(),
        )
        .unwrap();
        assert_eq!(rust.trajectory.path(), py.trajectory.path(), "{}", c.name());
        assert_eq!(rust.metrics.fuel_g.to_bits(), py.metrics.fuel_g.to_bits());
        assert_eq!(
            rust.metrics.soc_final.to_bits(),
            py.metrics.soc_final.to_bits()
        );
        assert!(
            rust.metrics.engine_starts > 0,
            "{}: the engine never started",
            c.name()
        );
    }
}

fn fails(cmd: &str, timeout_s: f64) -> String {
    let model = Model::new(Vehicle::builtin());
    let c = cycle::resolve("udds").unwrap();
    let started = std::time::Instant::now();
    let e = simulate(
        &model,
        &c,
        &mut external(cmd, timeout_s),
        &SimOptions::default(),
    )
    .unwrap_err();
    assert!(
        started.elapsed() < Duration::from_secs(20),
        "{cmd}: took {:?}",
        started.elapsed()
    );
    match e {
        SimError::StrategyFailed { reason, .. } => reason,
        other => panic!("{cmd}: {other}"),
    }
}

#[test]
fn a_controller_that_crashes_hangs_or_talks_nonsense_fails_with_the_reason() {
    let crash = fails("python3 -c 'import sys; sys.stdin.readline(); sys.stdin.readline(); raise SystemExit(\"boom\")'", ANSWER_TIMEOUT_S);
    assert!(
        crash.contains("exited") && crash.contains("boom"),
        "{crash}"
    );
    let hang = fails("sleep 30", 0.3);
    assert!(hang.contains("step timeout"), "{hang}");
    let garbage = fails(
        "python3 -c 'import sys\nfor l in sys.stdin: print(\"hello\", flush=True)'",
        ANSWER_TIMEOUT_S,
    );
    assert!(garbage.contains("`hello` is not"), "{garbage}");
    let infeasible = fails("python3 -c 'import sys\nfor l in sys.stdin: print(\"{\\\"candidate\\\": 999999}\", flush=True)'", ANSWER_TIMEOUT_S);
    assert!(
        infeasible.contains("candidate 999999") && infeasible.contains("not one of"),
        "{infeasible}"
    );
    let missing = fails("/nonexistent/controller", ANSWER_TIMEOUT_S);
    assert!(missing.contains("exited"), "{missing}");
}
