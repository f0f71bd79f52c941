//! The command line: outputs with the promised keys and columns, and bad input
//! that ends in one clear message and a non-zero exit, never a panic.

use std::path::{Path, PathBuf};
mod common;

use common::{emsbench, fails_with};
use std::process::Command;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn cycles_json_lists_every_cycle() {
    let out = emsbench(&["cycles", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 12 + 8);
    for r in rows {
        assert!(
            r["name"].is_string() && r["duration_s"].is_f64() && r["distance_km"].is_f64(),
            "{r}"
        );
    }
    assert!(rows.iter().any(|r| r["name"] == "trip4"));
}

#[test]
fn vehicle_prints_a_file_that_loads_back() {
    let dir = tempfile::tempdir().unwrap();
    for args in [vec!["vehicle"], vec!["vehicle", "--with-maps"]] {
        let out = emsbench(&args);
        assert!(out.status.success());
        let p = write(
            dir.path(),
            "v.toml",
            &String::from_utf8(out.stdout).unwrap(),
        );
        let out = emsbench(&["vehicle", "--vehicle", p.to_str().unwrap()]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn simulate_writes_json_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("m.json");
    let csv = dir.path().join("t.csv");
    let out = emsbench(&[
        "simulate",
        "--cycle",
        "nedc",
        "--strategy",
        "rule-cdcs",
        "--json",
        json.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in [
        "cycle",
        "strategy",
        "distance_km",
        "fuel_g",
        "fuel_l_per_100km",
        "fuel_corrected_g",
        "soc_final",
        "battery_loss_kj",
        "ah_throughput",
        "engine_starts",
        "ev_share",
        "runtime_s",
    ] {
        assert!(!m[key].is_null(), "missing {key}");
    }
    assert_eq!(m["cycle"], "nedc");
    let text = std::fs::read_to_string(&csv).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    for col in [
        "time_s",
        "distance_m",
        "speed_mps",
        "soc",
        "current_a",
        "fuel_gps",
        "engine_on",
        "gear",
    ] {
        assert!(header.contains(&col), "missing column {col}");
    }
    assert_eq!(text.lines().count(), 1 + 1181);
}

#[test]
fn bad_cycles_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases = [
        (
            "time.csv",
            "time_s,speed_mps\n0,0\n2,1\n1,2\n",
            "time.csv:4: time 1 s does not increase",
        ),
        (
            "nan.csv",
            "time_s,speed_mps\n0,0\n1,nan\n",
            "nan.csv:3: column `speed_mps` is not a finite number",
        ),
        (
            "neg.csv",
            "time_s,speed_kmh\n0,0\n1,-5\n",
            "neg.csv:3: column `speed_kmh`: negative speed -5",
        ),
        ("empty.csv", "", "empty.csv: the cycle is empty"),
        (
            "missing.csv",
            "time_s\n0\n1\n",
            "missing.csv:1: missing column `speed_mps`",
        ),
        (
            "header.csv",
            "time_s,speed_mph\n0\n1\n",
            "header.csv:1: unknown column `speed_mph`",
        ),
    ];
    for (name, text, expected) in cases {
        let p = write(d, name, text);
        fails_with(&["simulate", "--cycle", p.to_str().unwrap()], expected);
    }
    // 0 → 100 km/h in one second is no bad input: the car falls behind the
    // trace (a trace miss, tests/trace_miss.rs) and says by how much.
    let rocket = write(
        d,
        "rocket.csv",
        "time_s,speed_kmh\n0,0\n1,0\n2,100\n3,100\n",
    );
    let out = emsbench(&["simulate", "--cycle", rocket.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("trace missed"),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    fails_with(
        &["simulate", "--cycle", "no-such-cycle"],
        "unknown cycle `no-such-cycle`",
    );
    fails_with(
        &["simulate", "--cycle", "nedc", "--strategy", "magic"],
        "unknown strategy `magic`",
    );
}

#[test]
fn bad_vehicles_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let base = String::from_utf8(emsbench(&["vehicle"]).stdout).unwrap();
    let cases = [
        (
            base.replace("mass_kg = 2100.0", "mass_kg = 2100.0\nmas_kg = 1.0"),
            "unknown field `mas_kg`",
        ),
        (
            base.replace("soc_min = 0.10", "soc_min = 0.97"),
            "invalid `battery.soc_min`",
        ),
        (
            base.replace("capacity_ah = 31.2", "capacity_ah = 0.0"),
            "invalid `battery.capacity_ah`: 0 must be > 0",
        ),
        (
            base.replace("voc_v = [326.4, 337.9", "voc_v = [346.4, 337.9"),
            "invalid `battery.voc_v`: open-circuit voltage must not fall",
        ),
        (
            base.replace(
                "full_load_speed_rpm = [800.0, 1000.0, 1250.0",
                "full_load_speed_rpm = [800.0, 1300.0, 1250.0",
            ),
            "invalid `engine.full_load_speed_rpm`: must increase strictly",
        ),
        (
            base.replace("gearbox_efficiency = 0.95", "gearbox_efficiency = \"high\""),
            "gearbox_efficiency",
        ),
    ];
    for (k, (text, expected)) in cases.iter().enumerate() {
        assert_ne!(text, &base, "case {k} did not edit the file");
        let p = write(dir.path(), &format!("v{k}.toml"), text);
        fails_with(
            &[
                "simulate",
                "--cycle",
                "nedc",
                "--vehicle",
                p.to_str().unwrap(),
            ],
            expected,
        );
        // The message names the file.
        fails_with(
            &["vehicle", "--vehicle", p.to_str().unwrap()],
            &format!("v{k}.toml"),
        );
    }
    fails_with(
        &[
            "simulate",
            "--cycle",
            "nedc",
            "--vehicle",
            "/no/such/file.toml",
        ],
        "cannot read the vehicle file",
    );
}

#[test]
fn dp_writes_solver_figures_and_reports_infeasible() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("dp.json");
    let csv = dir.path().join("dp.csv");
    let out = emsbench(&[
        "dp",
        "--cycle",
        "udds",
        "--soc-step",
        "0.005",
        "--json",
        json.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in [
        "fuel_g",
        "soc_final",
        "status",
        "soc_step",
        "soc_points",
        "evaluations",
        "evaluations_per_s",
        "backward_s",
        "forward_s",
    ] {
        assert!(!m[key].is_null(), "missing {key}");
    }
    assert_eq!(m["status"], "optimal");
    let header = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string();
    assert!(header.contains(",s,lambda,"), "{header}");
    // Export and solve the file: the same optimum.
    let problem = dir.path().join("p.json");
    assert!(emsbench(&[
        "export",
        "--cycle",
        "udds",
        "--soc-step",
        "0.005",
        "-o",
        problem.to_str().unwrap()
    ])
    .status
    .success());
    let json2 = dir.path().join("dp2.json");
    assert!(emsbench(&[
        "dp",
        "--problem",
        problem.to_str().unwrap(),
        "--json",
        json2.to_str().unwrap()
    ])
    .status
    .success());
    let m2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json2).unwrap()).unwrap();
    assert_eq!(m["fuel_g"], m2["fuel_g"]);
    // An unreachable target: status infeasible in the JSON, exit status 2.
    let base = String::from_utf8(emsbench(&["vehicle"]).stdout).unwrap();
    let v = write(
        dir.path(),
        "v.toml",
        &base.replace("soc_final = 0.20", "soc_final = 0.95"),
    );
    let json3 = dir.path().join("dp3.json");
    let out = emsbench(&[
        "dp",
        "--cycle",
        "udds",
        "--soc-step",
        "0.005",
        "--vehicle",
        v.to_str().unwrap(),
        "--json",
        json3.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"));
    let m3: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json3).unwrap()).unwrap();
    assert_eq!(m3["status"], "infeasible");
    assert!(m3["reason"].as_str().unwrap().contains("cannot be reached"));
    assert!(
        m3["fuel_g"].is_null(),
        "an infeasible problem has no fuel figure"
    );
}

#[test]
fn pmp_sweep_and_ecms_strategies_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("pmp.json");
    let csv = dir.path().join("pmp.csv");
    let out = emsbench(&[
        "pmp",
        "--cycle",
        "nedc*5",
        "--json",
        json.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in [
        "fuel_g",
        "fuel_corrected_g",
        "soc_final",
        "lambda0",
        "s0",
        "iterations",
        "soc_residual",
        "soc_tolerance",
    ] {
        assert!(m[key].is_number(), "missing {key}: {m}");
    }
    assert_eq!(m["status"], "optimal");
    assert!(m["s0"].as_f64().unwrap() > 0.0 && m["lambda0"].as_f64().unwrap() < 0.0);
    assert!(m["soc_final"].as_f64().unwrap() >= 0.2);
    // `optimal` means the target is met within the stated tolerance.
    let residual = m["soc_residual"].as_f64().unwrap();
    assert!((0.0..=m["soc_tolerance"].as_f64().unwrap()).contains(&residual));
    let rows = std::fs::read_to_string(&csv).unwrap();
    let second = rows.lines().nth(1).unwrap();
    let s_col = rows
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "s")
        .unwrap();
    assert!(
        second.split(',').nth(s_col).unwrap().parse::<f64>().is_ok(),
        "{second}"
    );

    // Every causal strategy runs from the command line; ecms-const needs --s.
    for s in ["ecms-blended", "ecms-cdcs", "aecms", "pmp"] {
        let out = emsbench(&["simulate", "--cycle", "nedc*2", "--strategy", s]);
        assert!(
            out.status.success(),
            "{s}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert!(emsbench(&[
        "simulate",
        "--cycle",
        "nedc",
        "--strategy",
        "ecms-const",
        "--s",
        "2.7"
    ])
    .status
    .success());
    fails_with(
        &["simulate", "--cycle", "nedc", "--strategy", "ecms-const"],
        "--s VALUE",
    );
    fails_with(
        &["simulate", "--cycle", "nedc", "--strategy", "ecms"],
        "available: rule-cdcs",
    );
    let bad = write(dir.path(), "s.toml", "[ecms]\nk_sustain = -1.0\n");
    fails_with(
        &[
            "simulate",
            "--cycle",
            "nedc",
            "--strategy",
            "ecms-cdcs",
            "--settings",
            bad.to_str().unwrap(),
        ],
        "ecms.k_sustain",
    );

    // An unreachable target: status unreachable, exit status 2.
    let base = String::from_utf8(emsbench(&["vehicle"]).stdout).unwrap();
    let v = write(
        dir.path(),
        "v.toml",
        &base.replace("soc_final = 0.20", "soc_final = 0.94"),
    );
    let rest: String = std::iter::once("time_s,speed_mps\n".to_string())
        .chain((0..=60).map(|t| format!("{t},0\n")))
        .collect();
    let rest = write(dir.path(), "rest.csv", &rest);
    let json2 = dir.path().join("pmp2.json");
    let out = emsbench(&[
        "pmp",
        "--cycle",
        rest.to_str().unwrap(),
        "--vehicle",
        v.to_str().unwrap(),
        "--json",
        json2.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json2).unwrap()).unwrap();
    assert_eq!(m["status"], "unreachable");

    // The sweep: factors in order, points, and a PNG.
    let sj = dir.path().join("sweep.json");
    let png = dir.path().join("sweep.png");
    let out = emsbench(&[
        "sweep",
        "--cycle",
        "nedc",
        "--json",
        sj.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sj).unwrap()).unwrap();
    let f = |k: &str| r[k].as_f64().unwrap();
    assert!(f("s_dis") > f("s_sustain") && f("s_sustain") > f("s_chg") && f("s_chg") > 0.0);
    assert!(r["points"].as_array().unwrap().len() > 10);
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    fails_with(
        &["sweep", "--s-min", "3", "--s-max", "2"],
        "--s-max must be a finite number above --s-min",
    );
}

#[test]
fn run_writes_a_scored_summary_and_keeps_failed_cases() {
    let dir = tempfile::tempdir().unwrap();
    let rocket = write(
        dir.path(),
        "rocket.csv",
        "time_s,speed_mps\n0,0\n1,0\n2,40\n",
    );
    let out_dir = dir.path().join("run");
    // 6 × NEDC (66 km) is beyond the electric range: every report section runs.
    let cycles = format!("nedc*6,{}", rocket.display());
    let out = emsbench(&[
        "run",
        "--vehicle",
        "v60-phev-like",
        "--out",
        out_dir.to_str().unwrap(),
        "--cycles",
        &cycles,
        "--strategies",
        "dp,pmp,ecms-blended,rule-cdcs",
        "--soc-step",
        "0.002",
    ]);
    // A cycle the car cannot keep up with is a finding of the car, not a
    // failure of the method: every case drives the trace the car achieves, its
    // rows say the deficit, the run says it as a note and succeeds.
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains("note: trace missed") && stderr.contains("rocket.csv ("),
        "{stderr}"
    );
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 8);
    for r in rows {
        for key in [
            "cycle",
            "strategy",
            "distance_km",
            "fuel_g",
            "fuel_l_per_100km",
            "fuel_corrected_g",
            "soc_final",
            "gap_pct",
            "battery_loss_kj",
            "ah_throughput",
            "engine_starts",
            "ev_share",
            "runtime_s",
            "status",
        ] {
            assert!(r.get(key).is_some(), "row lacks {key}: {r}");
        }
        if r["cycle"] == "nedc*6" {
            assert_eq!(r["status"], "ok", "{r}");
            if r["strategy"] == "dp" {
                assert!(r["gap_pct"].is_null());
            } else {
                // No strategy below the DP's proven lower bound.
                let lower = r["dp_lower_g"].as_f64().unwrap();
                assert!(r["fuel_corrected_g"].as_f64().unwrap() >= lower, "{r}");
                assert_eq!(r["below_bound"], false, "{r}");
            }
        } else {
            // The trace the car achieves: a row per strategy, with the deficit.
            assert!(!r["status"].as_str().unwrap().contains("fail"), "{r}");
            assert_ne!(r["status"], "cannot_follow", "{r}");
            assert!(
                r["message"].as_str().unwrap().starts_with("trace missed:"),
                "{r}"
            );
        }
    }
    let csv = std::fs::read_to_string(out_dir.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 9);
    // Trajectories gzip-compressed by default, the CSV inside.
    let gz = std::fs::read(out_dir.join("trajectories").join("nedcx6__dp.csv.gz")).unwrap();
    let mut text = String::new();
    std::io::Read::read_to_string(&mut flate2::read::GzDecoder::new(&gz[..]), &mut text).unwrap();
    assert!(
        text.starts_with("time_s,distance_m,speed_mps,soc,"),
        "{}",
        &text[..80]
    );
    // The report: every section, with its charts written as PNGs.
    let report = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    for section in [
        "## Gap to the optimum",
        "## Convex cross-check",
        "| nedc\\*6 | solved |",
        "## Against the rule-based CDCS",
        "## Trip-distance estimate",
        "## Equivalence-factor validation",
        "### The sweep",
        "## How the engine and the motors are used (nedc\\*6)",
        "## Every case",
    ] {
        assert!(report.contains(section), "report lacks {section}");
    }
    let charts: Vec<&str> = report
        .lines()
        .filter_map(|l| l.strip_prefix("![")?.split("](").nth(1)?.strip_suffix(')'))
        .collect();
    for chart in [
        "charts/gap_pct.png",
        "charts/estimate.png",
        "charts/ef_validation.png",
        "charts/sweep.png",
        "charts/engine_map_nedcx6.png",
        "charts/machine_use_nedcx6.png",
        "charts/cycle_nedcx6.png",
        "charts/s_nedcx6.png",
    ] {
        assert!(charts.contains(&chart), "report lacks {chart}: {charts:?}");
    }
    for chart in &charts {
        let bytes = std::fs::read(out_dir.join(chart)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{chart}");
    }
    // Nothing temporary left behind.
    let leftovers: Vec<_> = std::fs::read_dir(out_dir.join("charts"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let estimate = std::fs::read_to_string(out_dir.join("estimate.csv")).unwrap();
    assert_eq!(estimate.lines().count(), 1 + 13, "{estimate}");
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("run.json")).unwrap()).unwrap();
    assert!(run["vehicle_toml"].as_str().unwrap().contains("[battery]"));
    // A second run into the same directory is refused, not mixed.
    fails_with(
        &[
            "run",
            "--out",
            out_dir.to_str().unwrap(),
            "--cycles",
            "nedc",
            "--strategies",
            "dp",
        ],
        "already holds a run",
    );
    fails_with(
        &["run", "--strategies", "dp,fast"],
        "unknown strategy `fast`",
    );
    // Two specs whose files would collide are refused before anything runs.
    fails_with(
        &["run", "--cycles", "nedc*2,nedcx2", "--strategies", "dp"],
        "would share the name `nedcx2`",
    );
}

/// Writes one criterion result (as `cargo bench` leaves it) under `dir`.
fn criterion_result(dir: &Path, id: &str, median_ns: f64, elements: u64) {
    let d = dir.join(id).join("new");
    std::fs::create_dir_all(&d).unwrap();
    let b = serde_json::json!({
        "group_id": id.split('/').next().unwrap(),
        "function_id": null,
        "value_str": null,
        "throughput": {"Elements": elements},
        "full_id": id,
        "directory_name": id,
        "title": id,
    });
    std::fs::write(d.join("benchmark.json"), b.to_string()).unwrap();
    let e = serde_json::json!({"median": {"point_estimate": median_ns}});
    std::fs::write(d.join("estimates.json"), e.to_string()).unwrap();
}

#[test]
fn bench_history_appends_draws_and_flags_a_slowdown() {
    let dir = tempfile::tempdir().unwrap();
    let crit = dir.path().join("criterion");
    let out = dir.path().join("bench");
    let history = |commit: &str| {
        emsbench(&[
            "bench-history",
            "--criterion",
            crit.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--since",
            "0",
            "--commit",
            commit,
        ])
    };
    criterion_result(&crit, "dp_full/threads1", 5e8, 1_000_000);
    criterion_result(&crit, "simulate/udds", 8e6, 1370);
    let first = history("aaa");
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    // 5 % slower: within the tolerance; 25 % slower: named, exit status 3.
    criterion_result(&crit, "dp_full/threads1", 5.25e8, 1_000_000);
    criterion_result(&crit, "simulate/udds", 10e6, 1370);
    let second = history("bbb");
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(3), "{err}");
    assert!(err.contains("simulate/udds is 25.0 % slower"), "{err}");
    assert!(!err.contains("dp_full"), "{err}");
    let csv = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4, "{csv}");
    assert!(csv.lines().nth(1).unwrap().contains(",aaa,"), "{csv}");
    assert_eq!(&std::fs::read(out.join("trend.png")).unwrap()[1..4], b"PNG");
    let runs = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with(".json")
        })
        .count();
    assert_eq!(runs, 2);
    fails_with(
        &[
            "bench-history",
            "--criterion",
            dir.path().join("none").to_str().unwrap(),
            "--since",
            "0",
        ],
        "none",
    );
}

/// The summary without the wall times, which are the only figures allowed to differ.
fn rows_without_runtime(dir: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let mut rows: Vec<serde_json::Value> = serde_json::from_str(&text).unwrap();
    for r in &mut rows {
        r.as_object_mut().unwrap().remove("runtime_s");
    }
    rows
}

#[test]
fn run_results_are_identical_with_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let out_dir = dir.path().join(format!("t{threads}"));
        let out = Command::new(env!("CARGO_BIN_EXE_emsbench"))
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "run",
                "--vehicles",
                "v60-phev-like,bmw-330e-like,hyundai-sonata-hybrid-like",
                "--out",
                out_dir.to_str().unwrap(),
                "--cycles",
                "udds,nedc*2",
                "--strategies",
                "dp,pmp,ecms-blended,aecms",
                "--soc-step",
                "0.005",
                "--no-experiments",
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        outs.push(out_dir);
    }
    assert_eq!(
        rows_without_runtime(&outs[0]),
        rows_without_runtime(&outs[1])
    );
    // A folder per vehicle, each with the same files.
    for vehicle in [
        "v60-phev-like",
        "bmw-330e-like",
        "hyundai-sonata-hybrid-like",
    ] {
        assert_eq!(
            rows_without_runtime(&outs[0].join(vehicle)),
            rows_without_runtime(&outs[1].join(vehicle))
        );
        for name in [
            "udds__dp.csv.gz",
            "nedcx2__pmp.csv.gz",
            "nedcx2__aecms.csv.gz",
        ] {
            let a = std::fs::read(outs[0].join(vehicle).join("trajectories").join(name)).unwrap();
            let b = std::fs::read(outs[1].join(vehicle).join("trajectories").join(name)).unwrap();
            assert!(a == b, "{vehicle} {name} differs between 1 and 2 threads");
        }
    }
    // The joint summary: every vehicle's rows, the vehicle first; the joint report
    // leads with the cross-vehicle table.
    let csv = std::fs::read_to_string(outs[0].join("summary.csv")).unwrap();
    assert!(csv.starts_with("vehicle,cycle,strategy,"), "{csv}");
    assert_eq!(csv.lines().count(), 1 + 3 * 2 * 4);
    let report = std::fs::read_to_string(outs[0].join("report.md")).unwrap();
    assert!(
        report.contains("| vehicle | layout | problem |"),
        "{report}"
    );
    assert!(report.contains("# hyundai-sonata-hybrid-like:"), "{report}");
    assert!(
        report.contains("bmw-330e-like/charts/"),
        "chart links into the folder"
    );
}

#[test]
fn convex_names_a_bad_cycle() {
    fails_with(&["convex", "--cycle", "no-such-cycle"], "no-such-cycle");
    fails_with(
        &["convex", "--cycle", "udds", "--soc-step", "0"],
        "--soc-step must be a number in (0,",
    );
}

#[test]
fn convex_writes_its_figures_on_a_strategys_schedule() {
    fails_with(
        &["convex", "--cycle", "udds", "--schedule", "bogus"],
        "--schedule must be dp, rule-cdcs",
    );
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("c.json");
    let out = emsbench(&[
        "convex",
        "--cycle",
        "nedc*6",
        "--schedule",
        "rule-cdcs",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in [
        "cycle",
        "status",
        "schedule",
        "fuel_model",
        "fuel_g",
        "objective_g",
        "soc_final",
        "relaxation_gap",
        "solve_s",
        "iterations",
        "dp_fuel_g",
        "schedule_fuel_g",
    ] {
        assert!(m.get(key).is_some(), "missing {key} in {m}");
    }
    assert_eq!(m["status"], "solved");
    assert_eq!(m["schedule"], "rule-cdcs");
    for part in ["engine", "motor", "isg"] {
        let e = &m["component_fits"][part];
        assert!(e["max_abs_w"].as_f64().unwrap() >= e["rms_w"].as_f64().unwrap());
    }
    // Between the DP's optimum and the rule's own split.
    let (fuel, dp, rule) = (
        m["fuel_corrected_g"].as_f64().unwrap(),
        m["dp_fuel_g"].as_f64().unwrap(),
        m["schedule_fuel_g"].as_f64().unwrap(),
    );
    assert!(dp <= fuel * 1.002 && fuel <= rule, "{m}");
}
