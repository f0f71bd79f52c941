//! FASTSim 3.1.0 itself as the peer of the engine thermal model: replays
//! FASTSim's own per-step engine history (fuel power, shaft power, achieved
//! speed) through [`EngineThermal::step`] and compares the temperature and
//! efficiency coefficient with FASTSim's, step by step.
//!
//! The histories are written by `scripts/fastsim-peer/run.sh` (which installs
//! `fastsim==3.1.0` from PyPI into a venv, runs FASTSim on the bundled files
//! and then runs this test with `EMSBENCH_FASTSIM_PEER` set; `.ci/run` calls
//! it). Without that variable the test has no peer to compare with and says
//! so; with it, a missing or empty history fails.

use emsbench::vehicle::library;

/// Largest temperature difference to FASTSim over a cycle \[K\].
const TEMP_TOL_K: f64 = 0.05;
/// Largest efficiency-coefficient difference to FASTSim.
const COEFF_TOL: f64 = 1e-3;

#[test]
fn the_thermal_model_replays_fastsims_engine_temperature() {
    let Ok(dir) = std::env::var("EMSBENCH_FASTSIM_PEER") else {
        eprintln!("EMSBENCH_FASTSIM_PEER unset: no FASTSim histories (scripts/fastsim-peer/run.sh makes them)");
        return;
    };
    let th = library::entry("hyundai-sonata-fastsim")
        .unwrap()
        .vehicle()
        .unwrap()
        .engine
        .thermal
        .unwrap();
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("history-2021_Hyundai")
        })
        .collect();
    files.sort();
    // One history per Sonata run FASTSim completed (fastsim-runs.csv).
    let runs = std::fs::read_to_string(format!("{dir}/fastsim-runs.csv")).unwrap();
    let completed = runs
        .lines()
        .filter(|l| l.starts_with("2021_Hyundai") && l.split(',').nth(3) == Some("1"))
        .count();
    assert!(completed >= 2, "{completed} completed Sonata runs in {dir}");
    assert_eq!(files.len(), completed, "histories in {dir}");
    println!("| history | steps | max |ΔT| K | max |Δc| | FASTSim T_end K |");
    for f in files {
        let mut r = csv::Reader::from_path(&f).unwrap();
        let rows: Vec<Vec<f64>> = r
            .records()
            .map(|x| x.unwrap().iter().map(|v| v.parse().unwrap()).collect())
            .collect();
        assert!(rows.len() > 100);
        let mut t = rows[0][4];
        let (mut dt_max, mut dc_max) = (0.0f64, 0.0f64);
        for k in 1..rows.len() {
            let (p, q) = (&rows[k - 1], &rows[k]);
            let s = th.step(t, p[1], p[2], p[3], q[0] - p[0]);
            t = s.temp_k;
            dt_max = dt_max.max((t - q[4]).abs());
            dc_max = dc_max.max((s.coefficient - q[5]).abs());
        }
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        println!(
            "| {name} | {} | {dt_max:.2e} | {dc_max:.2e} | {:.2} |",
            rows.len(),
            rows[rows.len() - 1][4]
        );
        assert!(dt_max < TEMP_TOL_K, "{name}: temperature off by {dt_max} K");
        assert!(dc_max < COEFF_TOL, "{name}: coefficient off by {dc_max}");
    }
}
