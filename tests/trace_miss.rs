//! The trace miss (issue 30): where no control of the powertrain meets a
//! step, the car falls behind the trace (FASTSim 3's `set_ach_speed`) instead
//! of the trip being refused; every strategy and the DP drive the one trace it
//! achieves, so their gaps stay comparable; `cannot_follow` stays for a car
//! that cannot move at all.

mod common;

use common::{emsbench, fails_with};
use emsbench::cycle::{self, DriveCycle};
use emsbench::model::{Model, TablesError, ACH_SPEED_TOL_MPS};
use emsbench::sim::{self, SimOptions};
use emsbench::strategy::{self, StrategySettings};
use emsbench::vehicle::library;

fn prius() -> Model {
    Model::new(
        library::entry("toyota-prius-fastsim")
            .unwrap()
            .vehicle()
            .unwrap(),
    )
}

/// A climb the Prius cannot start (50 %, the steepest grade a cycle takes):
/// its powertrain cannot hold the car on it from rest, so it cannot move.
const WALL: &str = "time_s,speed_mps,grade\n0,0,0.5\n1,1,0.5\n2,2,0.5\n3,2,0.5\n";

fn wall() -> DriveCycle {
    cycle::parse_csv(WALL.as_bytes(), "wall.csv").unwrap()
}

#[test]
fn a_prius_falls_behind_us06_instead_of_refusing_it() {
    let m = prius();
    let us06 = cycle::builtin("us06").unwrap();
    // The target itself has a step no control meets…
    assert!(matches!(m.tables(&us06), Err(TablesError::CannotFollow(_))));
    // …so the car drives the trace it achieves.
    let a = m.follow(&us06).unwrap();
    let miss = a.trace_miss().expect("a trace miss on US06");
    assert!(miss.steps_missed > 0);
    assert!(a.distance_deficit_m() > 0.0, "{}", a.distance_deficit_m());
    assert!((miss.target_distance_m - us06.distance_m()).abs() < 1e-9);
    assert!(
        (a.distance_m() + a.distance_deficit_m() - us06.distance_m()).abs() < 1e-9,
        "deficit is target less achieved"
    );
    assert_eq!(a.time_s(), us06.time_s());
    assert_eq!(a.speed_mps().len(), us06.speed_mps().len());
    for (k, (v, t)) in a.speed_mps().iter().zip(us06.speed_mps()).enumerate() {
        assert!(
            v.is_finite() && *v >= 0.0 && *v <= *t,
            "sample {k}: {v} of {t}"
        );
    }
    let below = a
        .speed_mps()
        .iter()
        .zip(us06.speed_mps())
        .filter(|(v, t)| v < t)
        .count();
    assert!(
        below >= miss.steps_missed,
        "{below} samples below the target"
    );
    assert!(miss.max_speed_shortfall_mps > ACH_SPEED_TOL_MPS);
    // Every step of the achieved trace is met: its tables build.
    let tables = m.tables(&a).unwrap();
    assert_eq!(tables.len(), a.steps());
    assert!(tables.iter().all(|t| !t.is_empty()));
    // The same bits every time and with any thread count.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| m.follow(&us06).unwrap());
    let bits = |c: &DriveCycle| {
        c.speed_mps()
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&one), bits(&a));
    // A cycle the car follows comes back as it is, without a miss.
    let nedc = cycle::builtin("nedc").unwrap();
    let f = m.follow(&nedc).unwrap();
    assert!(f.trace_miss().is_none());
    assert_eq!(bits(&f), bits(&nedc));
    assert!(f.distance_deficit_m().abs() < f64::EPSILON);
}

#[test]
fn a_missed_step_leaves_every_strategy_a_control_at_any_soc() {
    // Where the car falls behind, its speed leaves a control that does not
    // charge the battery and one that does not discharge it: the table's edge
    // alone left the power-split Priuses one control that only charged at
    // trip4's t = 6636 s, which PMP near the top of the window could not take.
    for name in ["toyota-prius-fastsim", "toyota-prius-like"] {
        let m = Model::new(library::entry(name).unwrap().vehicle().unwrap());
        let us06 = cycle::builtin("us06").unwrap();
        let a = m.follow(&us06).unwrap();
        let tables = m.tables(&a).unwrap();
        let mut missed = 0;
        for (k, t) in tables.iter().enumerate() {
            if a.speed_mps()[k + 1] < us06.speed_mps()[k + 1] {
                missed += 1;
                let p = &t.power_w;
                assert!(
                    p.iter().any(|w| *w >= 0.0) && p.iter().any(|w| *w <= 0.0),
                    "{name}: step {k}: battery powers {p:?}"
                );
            }
        }
        assert_eq!(missed, a.trace_miss().unwrap().steps_missed, "{name}");
    }
}

#[test]
fn every_causal_strategy_drives_the_same_achieved_trace() {
    let m = prius();
    let a = m.follow(&cycle::builtin("us06").unwrap()).unwrap();
    let settings = StrategySettings::default();
    let mut distances = Vec::new();
    for name in ["rule-cdcs", "ecms-cdcs", "aecms", "ecms-battery"] {
        let mut s = strategy::build(name, &settings, None).unwrap();
        let r = sim::simulate(&m, &a, s.as_mut(), &SimOptions::default()).unwrap();
        let speeds: Vec<u64> = r
            .trajectory
            .samples
            .iter()
            .map(|x| x.speed_mps.to_bits())
            .collect();
        let want: Vec<u64> = a.speed_mps().iter().map(|v| v.to_bits()).collect();
        assert_eq!(speeds, want, "{name}");
        let tm = r
            .metrics
            .trace_miss
            .as_ref()
            .expect("the miss in the metrics");
        assert!((tm.distance_deficit_km * 1e3 - a.distance_deficit_m()).abs() < 1e-9);
        assert_eq!(
            r.trajectory.target_speed_mps.as_deref(),
            Some(cycle::builtin("us06").unwrap().speed_mps())
        );
        distances.push(r.metrics.distance_km.to_bits());
    }
    assert!(distances.windows(2).all(|w| w[0] == w[1]));
}

#[test]
fn a_car_that_cannot_move_still_cannot_follow() {
    let m = prius();
    let err = m.follow(&wall()).unwrap_err();
    assert_eq!(err.step, 0, "{err}");
    assert!(matches!(
        m.follow_tables(&wall(), emsbench::limits::DEFAULT_MAX_MEMORY_BYTES),
        Err(TablesError::CannotFollow(_))
    ));
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("wall.csv");
    std::fs::write(&p, WALL).unwrap();
    fails_with(
        &[
            "simulate",
            "--vehicle",
            "toyota-prius-fastsim",
            "--cycle",
            p.to_str().unwrap(),
        ],
        "cannot follow the cycle at step 0 (t = 0.0 s",
    );
    fails_with(
        &[
            "dp",
            "--vehicle",
            "toyota-prius-fastsim",
            "--cycle",
            p.to_str().unwrap(),
        ],
        "cannot follow the cycle at step 0",
    );
}

#[test]
fn simulate_and_dp_say_the_miss() {
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("t.csv");
    let json = d.path().join("m.json");
    let out = emsbench(&[
        "simulate",
        "--vehicle",
        "toyota-prius-fastsim",
        "--cycle",
        "us06",
        "--strategy",
        "ecms-cdcs",
        "--csv",
        csv.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("trace missed     0."), "{stdout}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let tm = &m["trace_miss"];
    assert!(tm["distance_deficit_km"].as_f64().unwrap() > 0.0, "{tm}");
    let target_km = tm["target_distance_km"].as_f64().unwrap();
    let km = m["distance_km"].as_f64().unwrap();
    assert!(
        (km + tm["distance_deficit_km"].as_f64().unwrap() - target_km).abs() < 1e-9,
        "{m}"
    );
    // The trajectory has the target beside the achieved speed.
    let text = std::fs::read_to_string(&csv).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let (sp, tg) = (
        header.iter().position(|h| *h == "speed_mps").unwrap(),
        header
            .iter()
            .position(|h| *h == "target_speed_mps")
            .unwrap(),
    );
    let lower = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[sp].parse::<f64>().unwrap() < r[tg].parse::<f64>().unwrap())
        .count();
    assert!(lower > 0);
    // A followed cycle keeps its columns.
    let out = emsbench(&[
        "simulate",
        "--vehicle",
        "toyota-prius-fastsim",
        "--cycle",
        "nedc",
        "--csv",
        csv.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    assert!(!String::from_utf8_lossy(&out.stdout).contains("trace missed"));
    assert!(!std::fs::read_to_string(&csv)
        .unwrap()
        .contains("target_speed_mps"));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(m.get("trace_miss").is_none(), "{m}");
    // The DP on the same trace, said on stderr.
    let out = emsbench(&["dp", "--vehicle", "toyota-prius-fastsim", "--cycle", "us06"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("trace missed on `us06`"), "{stderr}");
}

#[test]
fn a_run_scores_every_strategy_on_the_achieved_trace_and_the_dp_bounds_them() {
    let d = tempfile::tempdir().unwrap();
    let wall = d.path().join("wall.csv");
    std::fs::write(&wall, WALL).unwrap();
    let out_dir = d.path().join("run");
    let cycles = format!("us06,{}", wall.display());
    let out = emsbench(&[
        "run",
        "--vehicle",
        "toyota-prius-fastsim",
        "--cycles",
        &cycles,
        "--strategies",
        "dp,pmp,ecms-cdcs,aecms,rule-cdcs,ecms-battery",
        "--no-experiments",
        "--trajectories",
        "none",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains("note: trace missed") && stderr.contains("us06 ("),
        "{stderr}"
    );
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 12);
    let target_km = cycle::builtin("us06").unwrap().distance_m() / 1e3;
    let us06: Vec<&serde_json::Value> = rows.iter().filter(|r| r["cycle"] == "us06").collect();
    assert_eq!(us06.len(), 6);
    let km = us06[0]["distance_km"].as_f64().unwrap();
    assert!(km < target_km, "{km} of {target_km} km");
    for r in &us06 {
        assert_eq!(r["status"], "ok", "{r}");
        assert!(
            r["message"].as_str().unwrap().starts_with("trace missed:"),
            "{r}"
        );
        // One achieved trace for all.
        assert_eq!(
            r["distance_km"].as_f64().unwrap().to_bits(),
            km.to_bits(),
            "{r}"
        );
        if r["strategy"] != "dp" {
            // No strategy below the DP's proven lower bound on that trace.
            let lower = r["dp_lower_g"].as_f64().unwrap();
            assert!(r["fuel_corrected_g"].as_f64().unwrap() >= lower, "{r}");
            assert_eq!(r["below_bound"], false, "{r}");
        }
    }
    for r in rows.iter().filter(|r| r["cycle"] != "us06") {
        assert_eq!(r["status"], "cannot_follow", "{r}");
        assert!(r["message"].as_str().unwrap().contains("step 0"), "{r}");
    }
}
