//! Helpers shared by the command-line tests.

use std::process::{Command, Output};

/// Runs the emsbench binary with `args`.
pub fn emsbench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_emsbench"))
        .args(args)
        .output()
        .expect("runs")
}

/// Runs and expects failure, without a panic, with one line of message that
/// contains `expected`; returns the message.
pub fn fails_with(args: &[&str], expected: &str) -> String {
    let out = emsbench(args);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    assert!(
        err.contains(expected),
        "{args:?}: message {err:?} lacks {expected:?}"
    );
    assert_eq!(err.trim().lines().count(), 1, "one message, got {err:?}");
    err
}
