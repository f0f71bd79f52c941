//! Design studies: sharded runs merge to the unsharded summary byte for byte;
//! bad study files, shards and merges are clear errors; a killed run resumes
//! without redoing finished cases.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;

use emsbench::study::{self, Study};

const SMALL: &str = r#"
name = "small"
vehicles = ["toyota-prius-like"]
cycles = ["udds", "hwfet", "steady.csv"]
strategies = ["dp", "rule-cdcs", "ecms-cdcs"]
soc_step = 0.005
[[axis]]
path = "battery.capacity_ah"
values = [4.0, 6.5, 9]
[[axis]]
path = "chassis.mass_kg"
values = [1500.0, 1800.0]
[[axis]]
path = "ecms.min_on_time_s"
values = [0.0, 4.0]
[[case]]
"battery.capacity_ah" = 12.0
"#;

/// A study directory with its own cycle file (a CSV written here: 0 → 90 km/h,
/// a long cruise, a stop).
fn setup(text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let mut csv = String::from("time_s,speed_kmh\n");
    for t in 0..=400 {
        let v = match t {
            0..=30 => 3.0 * t as f64,
            31..=360 => 90.0,
            _ => (90.0 - 2.25 * (t - 360) as f64).max(0.0),
        };
        csv.push_str(&format!("{t},{v}\n"));
    }
    std::fs::write(dir.path().join("steady.csv"), csv).unwrap();
    let file = dir.path().join("study.toml");
    std::fs::write(&file, text).unwrap();
    (dir, file)
}

fn run_all(s: &Study, out: &Path, shard: Option<(usize, usize)>) {
    study::run(s, out, shard, false, &AtomicBool::new(false), &|_, _| {}).unwrap();
}

fn summary(dirs: &[PathBuf]) -> String {
    study::merge(dirs).unwrap().summary_csv()
}

#[test]
fn shards_merge_to_the_unsharded_summary_byte_for_byte() {
    let (dir, file) = setup(SMALL);
    let s = Study::load(&file).unwrap();
    // 3 capacities × 2 masses × 2 settings + 1 explicit case, × 3 cycles.
    assert_eq!(s.groups.len(), (3 * 2 * 2 + 1) * 3);
    let all = dir.path().join("all");
    run_all(&s, &all, None);
    let reference = summary(std::slice::from_ref(&all));
    assert_eq!(reference.lines().count(), 1 + s.groups.len() * 3);
    // Shards into one shared directory, and into one directory each.
    for n in [1, 4, 7] {
        let shared = dir.path().join(format!("shared{n}"));
        let mut own = Vec::new();
        let mut seen = 0;
        for i in 0..n {
            let mine = s.shard(i, n);
            seen += mine.len();
            run_all(&s, &shared, Some((i, n)));
            let d = dir.path().join(format!("own{n}-{i}"));
            run_all(&s, &d, Some((i, n)));
            own.push(d);
        }
        assert_eq!(
            seen,
            s.groups.len(),
            "every group in exactly one of {n} shards"
        );
        assert_eq!(
            summary(&[shared]),
            reference,
            "{n} shards, shared directory"
        );
        assert_eq!(summary(&own), reference, "{n} shards, a directory each");
    }
    // The merge writes the report with its charts, and the summary.
    let m = study::merge(std::slice::from_ref(&all)).unwrap();
    let charts = study::write_merged(&m, Some(&s), &dir.path().join("merged")).unwrap();
    assert_eq!(
        charts.len(),
        3 * 2 + 1,
        "fuel and gap per axis, one heat map"
    );
    let report = std::fs::read_to_string(dir.path().join("merged/report.md")).unwrap();
    assert!(
        report.contains("sensitivity to `chassis.mass_kg`"),
        "{report}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("merged/summary.csv")).unwrap(),
        reference
    );
    // A heavier car burns more at its optimum; every strategy is at or above the DP.
    let rows: Vec<_> = m.rows().collect();
    for r in &rows {
        if r.strategy != "dp" {
            assert!(r.gap_pct.unwrap() > -0.5, "{r:?}");
        }
    }
    let dp = |mass: &str, cycle: &str| {
        rows.iter()
            .find(|r| {
                r.strategy == "dp"
                    && r.cycle == cycle
                    && r.params
                        == vec![
                            ("battery.capacity_ah".to_string(), "6.5".to_string()),
                            ("chassis.mass_kg".to_string(), mass.to_string()),
                            ("ecms.min_on_time_s".to_string(), "4.0".to_string()),
                        ]
            })
            .and_then(|r| r.fuel_corrected_g)
            .unwrap()
    };
    assert!(dp("1800.0", "udds") > dp("1500.0", "udds"));
}

#[test]
fn the_shard_balance_and_assignment_are_deterministic() {
    let (_dir, file) = setup(SMALL);
    let (a, b) = (Study::load(&file).unwrap(), Study::load(&file).unwrap());
    assert_eq!(a.hash, b.hash);
    for n in 1..6 {
        let cost = |s: &Study, i| s.shard(i, n).iter().map(|g| g.cost).sum::<f64>();
        let loads: Vec<f64> = (0..n).map(|i| cost(&a, i)).collect();
        assert_eq!(loads, (0..n).map(|i| cost(&b, i)).collect::<Vec<_>>());
        // Longest processing time first: within the largest group of the mean.
        let mean = loads.iter().sum::<f64>() / n as f64;
        let largest = a.groups.iter().map(|g| g.cost).fold(0.0, f64::max);
        assert!(loads.iter().all(|&l| l <= mean + largest), "{loads:?}");
    }
}

fn load_err(text: &str) -> String {
    let (_dir, file) = setup(text);
    Study::load(&file).unwrap_err().to_string()
}

#[test]
fn bad_study_files_are_clear_errors() {
    let base = |axis: &str| {
        format!(
            "name = \"x\"\nvehicles = [\"v60-phev-like\"]\ncycles = [\"udds\"]\nstrategies = [\"dp\"]\nsoc_step = 0.01\n{axis}"
        )
    };
    let e = load_err(&base(
        "[[axis]]\npath = \"battery.capacity_ahh\"\nvalues = [20.0]\n",
    ));
    assert!(
        e.contains("no `capacity_ahh` in [battery]") && e.contains("capacity_ah"),
        "{e}"
    );
    let e = load_err(&base(
        "[[axis]]\npath = \"batery.capacity_ah\"\nvalues = [20.0]\n",
    ));
    assert!(e.contains("no `batery` in the file"), "{e}");
    let e = load_err(&base(
        "[[axis]]\npath = \"battery.capacity_ah\"\nvalues = [\"big\"]\n",
    ));
    assert!(
        e.contains("`battery.capacity_ah` is a number") && e.contains("string"),
        "{e}"
    );
    let e = load_err(&base(
        "[[axis]]\npath = \"battery.capacity_ah\"\nvalues = []\n",
    ));
    assert!(e.contains("no values"), "{e}");
    let e = load_err(&base(
        "[[axis]]\npath = \"battery.capacity_ah\"\nvalues = [-5.0]\n",
    ));
    assert!(e.contains("battery.capacity_ah") && e.contains("-5"), "{e}");
    let e = load_err(&base("[[axis]]\npath = \"ecms.no_such\"\nvalues = [1.0]\n"));
    assert!(e.contains("no `no_such` in [ecms]"), "{e}");
    let e = load_err(&base("[[axis]]\npath = \"battery\"\nvalues = [1.0]\n"));
    assert!(e.contains("`battery` is a section"), "{e}");
    let e = load_err(&base(
        "[[axis]]\npath = \"battery.capacity_ah\"\nvalues = [20.0, 20.0]\n",
    ));
    assert!(e.contains("the same case"), "{e}");
    let e = load_err(&base(
        "[[axis]]\npath = \"battery.capacity_ah\"\nvaleus = [20.0]\n",
    ));
    assert!(e.contains("valeus"), "{e}");
    let e = load_err("name = \"x\"\nvehicles = []\ncycles = [\"udds\"]\n");
    assert!(e.contains("vehicles: empty"), "{e}");
    let e = load_err("name = \"x\"\nvehicles = [\"no-such-car\"]\ncycles = [\"udds\"]\n");
    assert!(
        e.contains("no-such-car") && e.contains("library vehicle"),
        "{e}"
    );
    let e =
        load_err("name = \"x\"\nvehicles = [\"v60-phev-like\"]\ncycles = [\"no-such-cycle\"]\n");
    assert!(e.contains("no-such-cycle"), "{e}");
    let e = load_err("name = \"x\"\nvehicles = [\"v60-phev-like\"]\ncycles = [\"udds\"]\nstrategies = [\"magic\"]\n");
    assert!(e.contains("magic"), "{e}");
    let e = load_err(
        "name = \"x\"\nvehicles = [\"v60-phev-like\"]\ncycles = [\"udds\"]\nsoc_step = 2.0\n",
    );
    assert!(e.contains("soc_step"), "{e}");
    for bad in ["0.0", "-1.0", "nan"] {
        let e = load_err(&format!(
            "name = \"x\"\nvehicles = [\"v60-phev-like\"]\ncycles = [\"udds\"]\ntolerance_pct = {bad}\n"
        ));
        assert!(e.contains("tolerance_pct") && e.contains("> 0"), "{e}");
    }
    for bad in ["4/4", "5/4", "0/0", "-1/4", "1", "a/b", "1/4/2"] {
        let e = study::parse_shard(bad).unwrap_err().to_string();
        assert!(e.contains("0 ≤ I < N"), "{bad}: {e}");
    }
    assert_eq!(study::parse_shard("3/4").unwrap(), (3, 4));
}

#[test]
fn merges_of_two_studies_or_with_a_missing_shard_are_refused() {
    let small = |name: &str, values: &str| {
        format!(
            "name = \"{name}\"\nvehicles = [\"toyota-prius-like\"]\ncycles = [\"udds\", \"hwfet\"]\nstrategies = [\"dp\", \"rule-cdcs\"]\nsoc_step = 0.01\n[[axis]]\npath = \"battery.capacity_ah\"\nvalues = [{values}]\n"
        )
    };
    let (dir, a) = setup(&small("a", "5.0, 7.0"));
    let b = dir.path().join("b.toml");
    std::fs::write(&b, small("b", "5.0, 8.0")).unwrap();
    let (sa, sb) = (Study::load(&a).unwrap(), Study::load(&b).unwrap());
    let (da0, da1, db1) = (
        dir.path().join("a0"),
        dir.path().join("a1"),
        dir.path().join("b1"),
    );
    run_all(&sa, &da0, Some((0, 2)));
    run_all(&sa, &da1, Some((1, 2)));
    run_all(&sb, &db1, Some((1, 2)));
    assert!(study::merge(&[da0.clone(), da1.clone()]).is_ok());
    let e = study::merge(&[da0.clone(), db1.clone()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("two different studies"), "{e}");
    let e = study::merge(std::slice::from_ref(&da0))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("2 of 4 cases are missing") && e.contains("0/2"),
        "{e}"
    );
    // The same shard twice in two directories: present more than once.
    let again = dir.path().join("a0-again");
    run_all(&sa, &again, Some((0, 2)));
    let e = study::merge(&[da0.clone(), da1, again])
        .unwrap_err()
        .to_string();
    assert!(e.contains("exactly once"), "{e}");
    // Running another study into a directory is refused; so is redoing a shard.
    let e = study::run(&sb, &da0, None, false, &AtomicBool::new(false), &|_, _| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("holds study `a`"), "{e}");
    let e = study::run(
        &sa,
        &da0,
        Some((0, 2)),
        false,
        &AtomicBool::new(false),
        &|_, _| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--resume"), "{e}");
}

#[test]
fn a_study_killed_with_sigkill_resumes_without_redoing_finished_cases() {
    // Enough groups that some finish before the kill and some do not.
    let text = "name = \"kill\"\nvehicles = [\"v60-phev-like\"]\ncycles = [\"trip1\", \"wltc3b\", \"udds\", \"hwfet\"]\nstrategies = [\"dp\", \"rule-cdcs\", \"ecms-blended\"]\nsoc_step = 0.004\n[[axis]]\npath = \"battery.capacity_ah\"\nvalues = [24.0, 28.0, 31.2, 36.0, 40.0]\n";
    let (dir, file) = setup(text);
    let out = dir.path().join("out");
    let exe = env!("CARGO_BIN_EXE_emsbench");
    let mut child = Command::new(exe)
        .args(["study", "run"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let cases = out.join("cases");
    let count = || std::fs::read_dir(&cases).map_or(0, |d| d.count());
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while count() < 3 && std::time::Instant::now() < deadline {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    let before: Vec<(PathBuf, std::time::SystemTime, Vec<u8>)> = std::fs::read_dir(&cases)
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            let m = std::fs::metadata(&p).unwrap().modified().unwrap();
            let bytes = std::fs::read(&p).unwrap();
            (p, m, bytes)
        })
        .collect();
    let total = Study::load(&file).unwrap().groups.len();
    assert!(!before.is_empty(), "no group finished before the kill");
    assert!(
        before.len() < total,
        "the run finished before the kill: make the study longer"
    );
    // Every file there is whole (atomic writes): it parses.
    for (p, _, bytes) in &before {
        serde_json::from_slice::<study::GroupFile>(bytes)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    }
    let out_text = Command::new(exe)
        .args(["study", "run"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .arg("--resume")
        .output()
        .unwrap();
    assert!(
        out_text.status.success(),
        "{}",
        String::from_utf8_lossy(&out_text.stderr)
    );
    let said = String::from_utf8_lossy(&out_text.stdout);
    assert!(
        said.contains(&format!("{} already finished, skipped", before.len())),
        "{said}"
    );
    for (p, m, bytes) in &before {
        assert_eq!(
            std::fs::metadata(p).unwrap().modified().unwrap(),
            *m,
            "{} was rewritten",
            p.display()
        );
        assert_eq!(&std::fs::read(p).unwrap(), bytes);
    }
    // And the resumed study's summary is the uninterrupted one.
    let fresh = dir.path().join("fresh");
    run_all(&Study::load(&file).unwrap(), &fresh, None);
    assert_eq!(summary(&[out]), summary(&[fresh]));
}

#[test]
fn explicit_cases_have_their_columns_and_edited_files_are_refused() {
    // Explicit cases only, one of them setting a path no axis has.
    let text = "name = \"cases\"\nvehicles = [\"toyota-prius-like\"]\ncycles = [\"udds\"]\nstrategies = [\"dp\", \"rule-cdcs\"]\nsoc_step = 0.01\n[[case]]\n\"battery.capacity_ah\" = 5.0\n[[case]]\n\"battery.capacity_ah\" = 7.0\n\"chassis.mass_kg\" = 1700.0\n";
    let (dir, file) = setup(text);
    let s = Study::load(&file).unwrap();
    assert_eq!(s.groups.len(), 2);
    let out = dir.path().join("out");
    run_all(&s, &out, None);
    let csv = summary(std::slice::from_ref(&out));
    let header = csv.lines().next().unwrap();
    assert!(
        header.starts_with("vehicle,battery.capacity_ah,chassis.mass_kg,cycle"),
        "{header}"
    );
    assert!(
        csv.contains("toyota-prius-like,7.0,1700.0,udds,dp"),
        "{csv}"
    );
    let m = study::merge(std::slice::from_ref(&out)).unwrap();
    study::write_merged(&m, Some(&s), &dir.path().join("merged")).unwrap();
    let report = std::fs::read_to_string(dir.path().join("merged/report.md")).unwrap();
    assert!(
        report.contains("## Explicit cases") && report.contains("chassis.mass_kg = 1700.0"),
        "{report}"
    );
    // A section where a dotted path was meant.
    let e = load_err("name = \"x\"\nvehicles = [\"v60-phev-like\"]\ncycles = [\"udds\"]\n[[case]]\nbattery.capacity_ah = 5.0\n");
    assert!(
        e.contains("is a section") && e.contains("\"battery.field\""),
        "{e}"
    );
    // An edited index (a short hash) is refused, not a panic.
    let index = out.join("study.json");
    let t = std::fs::read_to_string(&index).unwrap();
    std::fs::write(&index, t.replacen(&s.hash, "abc", 1)).unwrap();
    let e = study::merge(std::slice::from_ref(&out))
        .unwrap_err()
        .to_string();
    assert!(e.contains("64 hexadecimal digits"), "{e}");
    // A shard count no study needs.
    let e = study::parse_shard("0/100000000000")
        .unwrap_err()
        .to_string();
    assert!(e.contains("at most"), "{e}");
}
