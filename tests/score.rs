//! `emsbench score` (issue 34): the score card of a strategy and of an
//! external process, the two equal where the process is the same ECMS, DP ≤
//! the controller on every cycle, and a controller that fails on one cycle
//! fails that case with its reason while the others go on.

mod common;

use std::path::Path;

use serde_json::Value;

/// Every standard cycle but artemis-urban and us06: a test set of two short
/// standard cycles and one generated one, a few seconds in release mode.
const TRAIN: &str =
    "nedc,wltc3b,wltc3a,wltc2,udds,ftp75,hwfet,artemis-rural,artemis-motorway,artemis-motorway150";

fn score(out: &Path, controller: &[&str], extra: &[&str]) -> (std::process::Output, Value) {
    let mut args = vec![
        "score",
        "--seed",
        "5",
        "--train",
        TRAIN,
        "--generated",
        "1",
        "--minutes",
        "4",
        "--soc-init",
        "0.25",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(controller);
    args.extend_from_slice(extra);
    let o = common::emsbench(&args);
    let card = std::fs::read_to_string(out.join("score.json"))
        .map_or(Value::Null, |t| serde_json::from_str(&t).unwrap());
    (o, card)
}

fn example(s: f64) -> String {
    format!(
        "python3 {}/examples/ecms_controller.py --s {s}",
        env!("CARGO_MANIFEST_DIR")
    )
}

#[test]
fn a_strategy_and_the_same_ecms_as_a_process_get_the_same_card() {
    let dir = tempfile::tempdir().unwrap();
    let (o, rust) = score(
        &dir.path().join("rust"),
        &["--strategy", "ecms-const", "--s", "2.6"],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cmd = example(2.6);
    let (o, py) = score(&dir.path().join("py"), &["--controller-cmd", &cmd], &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (rc, pc) = (
        rust["cycles"].as_array().unwrap(),
        py["cycles"].as_array().unwrap(),
    );
    assert_eq!(rc.len(), 3);
    assert!(rc[2]["generated"]["like"].is_array());
    assert!(dir
        .path()
        .join("py/cycles")
        .join(format!("{}.csv", rc[2]["cycle"].as_str().unwrap()))
        .is_file());
    assert!(dir.path().join("py/report.md").is_file());
    for (r, p) in rc.iter().zip(pc) {
        assert_eq!(r["cycle"], p["cycle"]);
        assert_eq!(r["status"], "ok");
        for key in [
            "fuel_g",
            "fuel_corrected_g",
            "soc_final",
            "gap_g",
            "dp_fuel_g",
            "dp_lower_g",
        ] {
            // serde_json writes the shortest round-trip form: equal text is equal bits.
            assert_eq!(
                r[key].to_string(),
                p[key].to_string(),
                "{} {key}",
                r["cycle"]
            );
        }
        // The optimum lies between the lower bound and the DP's path: no
        // controller burns less than the bound (it may beat the grid's path
        // within the bracket).
        let (dp, lower, fuel) = (
            r["dp_fuel_g"].as_f64().unwrap(),
            r["dp_lower_g"].as_f64().unwrap(),
            r["fuel_corrected_g"].as_f64().unwrap(),
        );
        assert!(
            lower <= dp + 1e-9 && lower <= fuel + 1e-9,
            "{}: {lower} {dp} {fuel}",
            r["cycle"]
        );
    }
    assert_eq!(rust["overall"]["score"], py["overall"]["score"]);
    assert_eq!(py["controller"], "external");
    assert_eq!(py["overall"]["complete"], true);
}

#[test]
fn a_controller_that_fails_on_one_cycle_fails_that_case_and_the_others_go_on() {
    let dir = tempfile::tempdir().unwrap();
    // Crashes on trips longer than 10 km (us06: 12.9 km), else takes the
    // first feasible candidate.
    let cmd = "python3 -c 'import json,sys\nfor l in sys.stdin:\n m=json.loads(l)\n if m[\"type\"]==\"start\" and m[\"trip\"][\"estimated_distance_m\"]>10000: raise SystemExit(\"too far for me\")\n if m[\"type\"]==\"step\": print(json.dumps({\"candidate\": m[\"candidates\"][0][\"index\"]}), flush=True)'";
    let (o, card) = score(&dir.path().join("s"), &["--controller-cmd", cmd], &[]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("failed on 1 of 3") && err.contains("us06"),
        "{err}"
    );
    let cycles = card["cycles"].as_array().unwrap();
    let us06 = cycles.iter().find(|c| c["cycle"] == "us06").unwrap();
    assert_eq!(us06["status"], "error");
    assert!(
        us06["reason"].as_str().unwrap().contains("too far for me"),
        "{us06}"
    );
    assert!(cycles
        .iter()
        .filter(|c| c["cycle"] != "us06")
        .all(|c| c["status"] == "ok"));
    assert_eq!(card["overall"]["failed"], serde_json::json!(["us06"]));
    let md = std::fs::read_to_string(dir.path().join("s/report.md")).unwrap();
    assert!(md.contains("## Failures") && md.contains("too far for me"));
}

#[test]
fn bad_arguments_get_one_message() {
    common::fails_with(
        &[
            "score",
            "--strategy",
            "nosuch",
            "--generated",
            "0",
            "--train",
            TRAIN,
            "--out",
            "/tmp/x",
        ],
        "nosuch",
    );
    common::fails_with(
        &[
            "score",
            "--strategy",
            "dp",
            "--generated",
            "0",
            "--train",
            TRAIN,
            "--out",
            "/tmp/x",
        ],
        "causal",
    );
    common::fails_with(
        &["score", "--strategy", "rule-cdcs", "--train", "udds,nosuch"],
        "nosuch",
    );
    common::fails_with(
        &[
            "score",
            "--strategy",
            "ecms-const",
            "--generated",
            "0",
            "--train",
            TRAIN,
            "--out",
            "/tmp/x",
        ],
        "ecms-const",
    );
}
