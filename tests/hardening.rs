//! Regression tests for issue 15: every input listed there ends in a typed error
//! or one clear message and a non-zero exit, never a panic, an abort or a silent
//! truncation.

mod common;

use common::{emsbench, fails_with};
use std::process::Command;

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
fn a_bad_or_unreachable_tolerance_is_one_message_and_writes_nothing() {
    for bad in ["0", "-0.3", "nan", "inf"] {
        fails_with(
            &["dp", "--cycle", "trip7", "--tolerance", bad],
            "--tolerance",
        );
    }
    fails_with(
        &[
            "run",
            "--cycles",
            "udds",
            "--tolerance",
            "0",
            "--out",
            "/nonexistent/x",
        ],
        "--tolerance",
    );
    // Below what the memory allows: the bracket reached, the pass refused
    // with its estimate and the way out; no JSON written. (The V60 with a
    // 45 Ah battery: each pass keeps closing its bracket, so the passes go
    // on until one does not fit.)
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("dp.json");
    let car = dir.path().join("v60-45ah.toml");
    let toml = String::from_utf8(emsbench(&["vehicle"]).stdout).unwrap();
    assert!(toml.contains("capacity_ah = 31.2"));
    // The library car's [factors] kept on purpose (no `derived_for`, so no
    // warning that they were derived for the 31.2 Ah car).
    std::fs::write(
        &car,
        keep_factors(&toml.replace("capacity_ah = 31.2", "capacity_ah = 45.0")),
    )
    .unwrap();
    let msg = fails_with(
        &[
            "dp",
            "--cycle",
            "trip7",
            "--vehicle",
            car.to_str().unwrap(),
            "--tolerance",
            "0.001",
            "--tolerance-g",
            "0",
            "--max-memory",
            "0.06",
            "--json",
            json.to_str().unwrap(),
        ],
        "would not fit",
    );
    assert!(
        msg.contains("--max-memory") && msg.contains("looser --tolerance"),
        "{msg}"
    );
    assert!(!json.exists());
}

#[test]
fn a_coarse_grid_warns_and_a_percentage_is_refused() {
    // A coarse grid on a trip that burns fuel: its bracket is wide, and said.
    let out = emsbench(&[
        "dp",
        "--cycle",
        "udds*3",
        "--vehicle",
        "toyota-prius-like",
        "--soc-step",
        "0.05",
    ]);
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("warning") && err.contains("bracket") && err.contains("--tolerance"),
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
    cfg.control.u1_step = Some(0.001);
    cfg.control.isg_levels = Some(65);
    let err = cfg.validate("edited").unwrap_err().to_string();
    assert!(err.contains("66066 candidates"), "{err}");
    // Regeneration levels count too.
    let mut cfg = VehicleConfig::builtin();
    cfg.control.regen_levels = 40_000;
    assert!(cfg.validate("edited").is_err());
    // And a configuration built in code is validated like a file.
    let mut cfg = VehicleConfig::builtin();
    cfg.control.isg_levels = Some(65);
    cfg.control.u1_step = Some(0.001);
    assert!(Vehicle::from_config(cfg).is_err());
}

/// Whether a result file is whole: CSV rows all as wide as the header and a final
/// newline, JSON that parses, PNG that ends in its IEND chunk, text that ends in
/// a newline.
fn complete(path: &std::path::Path) -> Result<(), String> {
    let mut bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    let name = path.display().to_string();
    let mut extension = path.extension().and_then(|e| e.to_str());
    if extension == Some("gz") {
        // A compressed trajectory: whole only if it decompresses to the end
        // (the gzip trailer's length and CRC check it), then checked as CSV.
        let mut out = Vec::new();
        std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(&bytes[..]), &mut out)
            .map_err(|e| format!("{name}: {e}"))?;
        bytes = out;
        extension = Some("csv");
    }
    match extension {
        Some("csv") => {
            let mut r = csv::Reader::from_reader(bytes.as_slice());
            let width = r.headers().map_err(|e| format!("{name}: {e}"))?.len();
            for rec in r.records() {
                let rec = rec.map_err(|e| format!("{name}: {e}"))?;
                if rec.len() != width {
                    return Err(format!(
                        "{name}: a row of {} cells under {width} headers",
                        rec.len()
                    ));
                }
            }
            if !bytes.ends_with(b"\n") {
                return Err(format!("{name}: no final newline"));
            }
        }
        Some("json") => {
            serde_json::from_slice::<serde_json::Value>(&bytes)
                .map_err(|e| format!("{name}: {e}"))?;
        }
        Some("png") => {
            if !bytes.ends_with(&[0x49, 0x45, 0x4E, 0x44, 0xAE, 0x42, 0x60, 0x82]) {
                return Err(format!("{name}: no IEND chunk"));
            }
        }
        _ => {
            if !bytes.is_empty() && !bytes.ends_with(b"\n") {
                return Err(format!("{name}: no final newline"));
            }
        }
    }
    Ok(())
}

#[cfg(unix)]
#[test]
fn a_run_killed_mid_way_leaves_only_complete_files() {
    let dir = tempfile::tempdir().unwrap();
    let mut checked = 0;
    for (i, delay_ms) in [400u64, 2500, 6000, 12000].into_iter().enumerate() {
        let out = dir.path().join(format!("run{i}"));
        let mut child = Command::new(env!("CARGO_BIN_EXE_emsbench"))
            .args(["run", "--out", out.to_str().unwrap()])
            .args(["--cycles", "trip7,udds,hwfet,us06,nedc*3,trip2,wltc3b"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        // SIGKILL: no handler runs, nothing is flushed or cleaned up.
        let _ = child.kill();
        child.wait().unwrap();
        let mut stack = vec![out.clone()];
        while let Some(d) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&d) else {
                continue;
            };
            for e in entries {
                let p = e.unwrap().path();
                let name = p.file_name().unwrap().to_string_lossy().to_string();
                if p.is_dir() {
                    stack.push(p);
                } else if name.starts_with('.') && name.contains(".tmp") {
                    // On Linux a result is written to an unnamed file and named
                    // when whole: no temporary name is ever left. Elsewhere a
                    // hidden temporary may be, and is never read as a result.
                    #[cfg(target_os = "linux")]
                    panic!("{} left behind", p.display());
                } else {
                    complete(&p).unwrap();
                    checked += 1;
                }
            }
        }
    }
    eprintln!("{checked} files checked whole after four SIGKILLs");
    assert!(
        checked > 0,
        "no run got as far as writing a file: kill later"
    );
}

#[test]
fn the_library_keeps_its_invariants() {
    // A cycle of no parts is an error, not a cycle whose steps() underflows.
    assert!(matches!(
        DriveCycle::concat(&[], "none"),
        Err(CycleError::Empty { .. })
    ));
    let nedc = cycle::builtin("nedc").unwrap();
    assert!(matches!(
        nedc.clone().with_estimate_m(f64::NAN),
        Err(CycleError::InvalidEstimate { .. })
    ));
    assert!(nedc.clone().with_estimate_m(-1.0).is_err());
    // Found by the fuzzer: a step of 1e-300 s made an infinite acceleration. Steps
    // under 1 ms, speeds over 540 km/h and times beyond 1e9 s are refused.
    assert!(matches!(
        DriveCycle::new("tiny", vec![0.0, 1e-300, 1.0], vec![0.0, 1.0, 0.0], None),
        Err(CycleError::TimeStepTooShort { .. })
    ));
    assert!(matches!(
        DriveCycle::new("fast", vec![0.0, 1.0], vec![0.0, 1e306], None),
        Err(CycleError::OutOfRange { what: "speed", .. })
    ));
    assert!(matches!(
        DriveCycle::new("long", vec![0.0, 1e300], vec![0.0, 0.0], None),
        Err(CycleError::OutOfRange { what: "time", .. })
    ));
    assert!(matches!(nedc.repeat(2000), Err(CycleError::TooLong { .. })));
    // A DP path replayed on another problem is `None`, not candidate 0.
    let model = Model::new(Vehicle::builtin());
    let p = Problem::build(&model, &nedc, 0.01).unwrap();
    let s = DpSettings {
        soc_step: 0.01,
        ..DpSettings::default()
    };
    let mut sol = solve_dp(&p, &s, &|_| {}).unwrap();
    assert!(sol.metrics(&p).is_some());
    sol.path[5] = usize::MAX;
    assert!(sol.metrics(&p).is_none());
    // Strategy settings made in code are checked like a file's, with typed errors.
    let mut st = emsbench::strategy::StrategySettings::default();
    st.ecms.s_max = f64::NAN;
    let err = emsbench::strategy::build("ecms-blended", &st, None)
        .err()
        .unwrap();
    assert!(
        matches!(err, emsbench::error::StrategyError::Invalid { ref field, .. } if field == "ecms.s_max"),
        "{err}"
    );
    assert!(matches!(
        emsbench::strategy::build("nope", &Default::default(), None)
            .err()
            .unwrap(),
        emsbench::error::StrategyError::Unknown { .. }
    ));
    let file = emsbench::strategy::StrategySettings::from_toml("[ecms]\ns_max = -1.0\n", "s.toml")
        .unwrap_err();
    assert!(
        file.to_string().starts_with("s.toml: invalid `ecms.s_max`"),
        "{file}"
    );
}

#[test]
fn outputs_follow_links_and_never_replace_what_is_not_a_file() {
    let dir = tempfile::tempdir().unwrap();
    // A directory where the output should go: refused, left as it is.
    let d = dir.path().join("out.json");
    std::fs::create_dir(&d).unwrap();
    fails_with(
        &["export", "--cycle", "nedc", "-o", d.to_str().unwrap()],
        "not a regular file",
    );
    assert!(d.is_dir());
    // A symbolic link: the file it names is written, the link stays a link.
    let real = dir.path().join("real.json");
    std::fs::write(&real, "old").unwrap();
    let link = dir.path().join("link.json");
    std::os::unix::fs::symlink("real.json", &link).unwrap();
    let out = emsbench(&[
        "dp",
        "--cycle",
        "nedc",
        "--soc-step",
        "0.01",
        "--json",
        link.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&real).unwrap()).unwrap();
    assert_eq!(v["status"], "optimal");
}

#[test]
fn inputs_are_read_within_a_bound() {
    let dir = tempfile::tempdir().unwrap();
    // A problem "file" that is a directory, and one larger than any problem.
    fails_with(
        &["dp", "--problem", dir.path().to_str().unwrap()],
        "not a regular file",
    );
    let huge = dir.path().join("huge.json");
    std::fs::File::create(&huge)
        .unwrap()
        .set_len(5 << 30)
        .unwrap();
    fails_with(
        &["dp", "--problem", huge.to_str().unwrap()],
        "more than the",
    );
    fails_with(
        &[
            "simulate",
            "--cycle",
            "nedc",
            "--strategy",
            "rule-cdcs",
            "--vehicle",
            dir.path().to_str().unwrap(),
        ],
        "not a regular file",
    );
}

#[test]
fn every_numeric_vehicle_field_refuses_nan() {
    let base: toml::Table = toml::from_str(&VehicleConfig::builtin().to_toml()).unwrap();
    let mut checked = 0;
    for (section, value) in &base {
        let Some(table) = value.as_table() else {
            continue;
        };
        for (key, v) in table {
            if !(v.is_float() || v.is_integer()) {
                continue;
            }
            let mut t = base.clone();
            t.get_mut(section)
                .and_then(|s| s.as_table_mut())
                .unwrap()
                .insert(key.clone(), toml::Value::Float(f64::NAN));
            let text = toml::to_string(&t).unwrap();
            let r = VehicleConfig::from_toml(&text, "nan.toml");
            assert!(r.is_err(), "{section}.{key} = nan was accepted");
            checked += 1;
        }
    }
    assert!(checked > 40, "{checked} fields");
}

#[test]
fn command_line_odds_and_ends_end_in_one_line() {
    // A negative number after a space is a value, refused with its range.
    fails_with(
        &["dp", "--cycle", "udds", "--soc-step", "-1"],
        "--soc-step must be",
    );
    fails_with(&["sweep", "--soc-start", "-1"], "--soc-start must be");
    // A time past what the system can represent.
    fails_with(
        &[
            "bench-history",
            "--since",
            "18446744073709551615",
            "--criterion",
            "/nonexistent",
            "--out",
            "/tmp/x",
        ],
        "--since",
    );
    // A settings file with a misspelt key: the parser's diagnostic on one line.
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("s.toml");
    std::fs::write(&s, "[ecms]\ns_sustan = 2.0\n").unwrap();
    fails_with(
        &[
            "simulate",
            "--cycle",
            "nedc",
            "--strategy",
            "ecms-blended",
            "--settings",
            s.to_str().unwrap(),
        ],
        "s_sustan",
    );
    // A PMP that cannot reach the target says so once.
    let v = dir.path().join("v.toml");
    let text = String::from_utf8(emsbench(&["vehicle"]).stdout).unwrap();
    std::fs::write(
        &v,
        keep_factors(&text.replace("soc_final = 0.20", "soc_final = 0.95")),
    )
    .unwrap();
    fails_with(
        &["pmp", "--cycle", "wltc3b", "--vehicle", v.to_str().unwrap()],
        "reaches the SoC target",
    );
}

#[test]
fn more_odd_inputs_from_a_second_reading() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    // A problem file whose numbers are out of any physical range.
    let p = dir.path().join("p.json");
    let out = emsbench(&[
        "export",
        "--cycle",
        "nedc",
        "--soc-step",
        "0.01",
        "-o",
        p.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let text = std::fs::read_to_string(&p).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for (edit, expected) in [
        ("/steps/5/t_s", "steps[5].t_s"),
        ("/steps/5/distance_m", "steps[5].distance_m"),
        ("/steps/5/dt_s", "steps[5].dt_s"),
        ("/battery/voc_v/0", "battery.voc_v"),
        ("/battery/soc_breakpoints/0", "battery.soc_breakpoints"),
    ] {
        let mut bad = v.clone();
        let value = if edit.ends_with("distance_m") {
            -5.0
        } else {
            1e308
        };
        *bad.pointer_mut(edit).unwrap() = serde_json::json!(if edit.contains("soc_breakpoints") {
            -1e308
        } else {
            value
        });
        let f = dir.path().join("bad.json");
        std::fs::write(&f, serde_json::to_string(&bad).unwrap()).unwrap();
        fails_with(&["dp", "--problem", f.to_str().unwrap()], expected);
    }
    // The DP names the step a problem fails at, and an overflow as an overflow.
    let mut bad = v.clone();
    let n = bad["steps"][5]["power_w"].as_array().unwrap().len();
    bad["steps"][5]["power_w"] = serde_json::json!(vec![1e12; n]);
    let f = dir.path().join("step5.json");
    std::fs::write(&f, serde_json::to_string(&bad).unwrap()).unwrap();
    let out = emsbench(&["dp", "--problem", f.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("(step 5,"),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let mut bad = v.clone();
    bad["engine_start_fuel_g"] = serde_json::json!(1e300);
    std::fs::write(&f, serde_json::to_string(&bad).unwrap()).unwrap();
    let out = emsbench(&["dp", "--problem", f.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("overflow"),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    // A file named like a built-in cycle is not silently taken for it.
    let shadow = dir.path().join("nedc");
    std::fs::write(&shadow, "time_s,speed_mps\n0,0\n1,1\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_emsbench"))
        .args(["dp", "--cycle", "nedc"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("both a built-in cycle and a file"));
    // bench-history's commit names a file: no path in it.
    fails_with(
        &[
            "bench-history",
            "--since",
            "0",
            "--commit",
            "../../escaped",
            "--criterion",
            d,
            "--out",
            d,
        ],
        "--commit must be",
    );
    // A settings range error names the setting that is off, with its value.
    let st = dir.path().join("s.toml");
    std::fs::write(&st, "[ecms]\ns_min = 20.0\n").unwrap();
    fails_with(
        &[
            "simulate",
            "--cycle",
            "nedc",
            "--strategy",
            "ecms-blended",
            "--settings",
            st.to_str().unwrap(),
        ],
        "invalid `ecms.s_min` = 20",
    );
    // --s belongs to ecms-const; --trip-km within reason.
    fails_with(
        &[
            "simulate",
            "--cycle",
            "nedc",
            "--strategy",
            "rule-cdcs",
            "--s",
            "2",
        ],
        "--s is the factor of ecms-const",
    );
    fails_with(
        &[
            "simulate",
            "--cycle",
            "nedc",
            "--strategy",
            "ecms-blended",
            "--trip-km",
            "1e308",
        ],
        "--trip-km",
    );
}

#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    // `emsbench vehicle --with-maps | head -1`: the reader goes away early.
    let mut child = Command::new(env!("CARGO_BIN_EXE_emsbench"))
        .args(["vehicle", "--with-maps"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.is_empty(), "{err}");
}

/// A vehicle file's text without its `derived_for` line: an edited copy that
/// keeps the library car's [factors] on purpose, without the warning.
fn keep_factors(toml: &str) -> String {
    toml.lines()
        .filter(|l| !l.trim_start().starts_with("derived_for"))
        .map(|l| format!("{l}\n"))
        .collect()
}
