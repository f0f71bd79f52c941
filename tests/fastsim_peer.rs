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

use emsbench::model::Model;
use emsbench::powertrain::{Fastsim, Powertrain};
use emsbench::sim::{self, SimOptions};
use emsbench::strategy::FastsimRgwdb;
use emsbench::vehicle::fastsim::{FastsimFile, ImportKind};
use emsbench::vehicle::{library, Factors, Vehicle, VehicleConfig};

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
        let rows = fastsim_steps(&f.to_string_lossy());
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

/// Largest relative difference to FASTSim's fuel energy.
const FUEL_REL_TOL: f64 = 0.01;
/// Largest difference to FASTSim's final SoC.
const SOC_TOL: f64 = 0.005;
/// The bounds where a named model difference applies (FASTSim's undelivered
/// demand, the battery's thermal model: see `undelivered_chemical_j` and the
/// replay test): the measured worst rows are +1.09 % fuel (Sonata NEDC hot:
/// +0.84 % against FASTSim with the battery's temperature held, as
/// `scripts/fastsim-peer/battery_thermal.py` measures) and −0.0139 SoC
/// (Sonata HWFET hot).
const NAMED_FUEL_REL_TOL: f64 = 0.015;
/// SoC bound of those rows.
const NAMED_SOC_TOL: f64 = 0.02;
/// A shortfall below this is rounding \[W\].
const SHORTFALL_TOL_W: f64 = 1.0;
/// emsbench's fuel heating value of the imports [J/g] (`fuel_lhv_mj_per_kg`).
const LHV_J_PER_G: f64 = 43e3;

/// FASTSim's bundled files by the peer's name.
fn fastsim_file(car: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("vehicles/fastsim/{car}.yaml"))
}

/// The `fastsim` import of a bundled file: its text and its model.
fn fastsim_import(car: &str) -> (String, Model) {
    let (text, _) = FastsimFile::load(&fastsim_file(car))
        .unwrap()
        .import(ImportKind::Fastsim)
        .unwrap();
    let model =
        Model::new(Vehicle::from_config(VehicleConfig::from_toml(&text, car).unwrap()).unwrap());
    (text, model)
}

/// A per-step history written by run_fastsim.py (steps-*.csv, history-*.csv),
/// one row of numbers per sample.
fn fastsim_steps(path: &str) -> Vec<Vec<f64>> {
    csv::Reader::from_path(path)
        .unwrap()
        .records()
        .map(|x| x.unwrap().iter().map(|v| v.parse().unwrap()).collect())
        .collect()
}

/// Equivalence factors for a run against FASTSim: only the final-SoC
/// correction uses them, and it is not compared.
fn comparison_factors() -> Option<Factors> {
    Some(Factors {
        s_dis: 3.0,
        s_chg: 3.0,
        s_sustain: 3.0,
        derived_for: None,
    })
}

/// The battery energy FASTSim did not draw where it delivered less than the
/// demand \[J of SoC\]: with the engine off and the motor at its dynamic limit,
/// FASTSim 3.1.0 books the motor's limit and the car still follows the trace
/// (its achieved speed counts the engine's power as available though it is
/// off). Per step, the chemical power the motor would have drawn for the whole
/// demand, less FASTSim's, on the layout's own curves.
fn undelivered_chemical_j(p: &Fastsim, aux_w: f64, steps: &[Vec<f64>]) -> (f64, f64, usize) {
    let (mut chem_j, mut wheel_j, mut n) = (0.0, 0.0, 0);
    for k in 1..steps.len() {
        let (prev, s) = (&steps[k - 1], &steps[k]);
        let dt = s[0] - prev[0];
        let tractive = s[2];
        if tractive <= 0.0 {
            continue;
        }
        let shortfall = p.transmission_in_w(tractive) - s[3] - s[5];
        if shortfall > SHORTFALL_TOL_W {
            let em = s[5] + shortfall;
            let chem = p.battery_chemical_w(p.motor_electrical_w(em) + aux_w);
            chem_j += (chem - s[8]) * dt;
            wheel_j += shortfall * dt;
            n += 1;
        }
    }
    (chem_j, wheel_j, n)
}

#[test]
fn fastsims_controller_on_the_fastsim_import_burns_what_fastsim_burns() {
    let Ok(dir) = std::env::var("EMSBENCH_FASTSIM_PEER") else {
        eprintln!(
            "EMSBENCH_FASTSIM_PEER unset: no FASTSim runs (scripts/fastsim-peer/run.sh makes them)"
        );
        return;
    };
    let runs = std::fs::read_to_string(format!("{dir}/fastsim-runs.csv")).unwrap();
    let mut checked = 0;
    let mut strict = 0;
    let mut failures = Vec::new();
    println!("| car | cycle | start | FASTSim MJ | fastsim-rgwdb MJ | Δ fuel | FASTSim SoC start→end | fastsim-rgwdb SoC end | Δ SoC | FASTSim undelivered kJ (steps) | Δ SoC less it | tolerance |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for line in runs.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (car, cycle_name, start) = (f[0], f[1], f[2]);
        if f[3] != "1" {
            println!("| {car} | {cycle_name} | {start} | FASTSim stops | | | | | | | | |");
            continue;
        }
        let num = |i: usize| f[i].parse::<f64>().unwrap();
        let (fuel_fs, soc0, soc_fs) = (num(4), num(5), num(6));
        let (text, model) = fastsim_import(car);
        let cycle = emsbench::cycle::builtin(cycle_name).unwrap();
        let opts = SimOptions {
            factors: comparison_factors(),
            soc_init: Some(soc0),
            engine_temp_start_k: (start == "hot").then_some(363.0),
            ..SimOptions::default()
        };
        let mut strategy = FastsimRgwdb::new();
        let r = sim::simulate(&model, &cycle, &mut strategy, &opts).unwrap();
        let fuel = r.metrics.fuel_g * LHV_J_PER_G;
        let soc = r.metrics.soc_final;
        let Powertrain::Fastsim(p) = &model.powertrain else {
            unreachable!()
        };
        let steps = fastsim_steps(&format!("{dir}/steps-{car}-{cycle_name}-{start}.csv"));
        let (chem_j, wheel_j, n) =
            undelivered_chemical_j(p, model.vehicle.battery.aux_power_w, &steps);
        let soc_delivered = soc_fs - chem_j / p.battery_energy_j;
        let d_fuel = fuel / fuel_fs - 1.0;
        // Parity where FASTSim delivered the whole demand with a battery of
        // fixed efficiency; the named differences' bounds elsewhere.
        let named = n > 0 || text.contains("res.thrml");
        let (fuel_tol, soc_tol) = if named {
            (NAMED_FUEL_REL_TOL, NAMED_SOC_TOL)
        } else {
            (FUEL_REL_TOL, SOC_TOL)
        };
        println!(
            "| {car} | {cycle_name} | {start} | {:.3} | {:.3} | {:+.2} % | {soc0:.4}→{soc_fs:.4} | {soc:.4} | {:+.4} | {:.1} ({n}) | {:+.4} | {} |",
            fuel_fs / 1e6,
            fuel / 1e6,
            100.0 * d_fuel,
            soc - soc_fs,
            wheel_j / 1e3,
            soc - soc_delivered,
            if named { "named" } else { "parity" }
        );
        if d_fuel.abs() > fuel_tol || (soc - soc_fs).abs() > soc_tol {
            failures.push(format!("{car} {cycle_name} {start}"));
        }
        if !named {
            strict += 1;
        }
        checked += 1;
    }
    assert!(checked >= 2, "{checked} completed FASTSim runs in {dir}");
    assert!(failures.is_empty(), "beyond the tolerances: {failures:?}");
    assert!(strict >= 1, "no run without a named difference in {dir}");
}

/// Largest difference of a step's fuel or battery chemical power to FASTSim's
/// in the replay, relative to the step's power (or 1 W).
const REPLAY_REL_TOL: f64 = 1e-6;
/// The same for the battery of a car whose file has a battery thermal model
/// (`res.thrml`, not imported: the efficiency is read at its start
/// temperature, FASTSim's battery warms and loses less): a bound on the
/// drift, measured at most 1.7 % of a step's power and 0.009 of SoC over a
/// cycle (Sonata, WLTC 3b).
const REPLAY_WARM_BATTERY_REL_TOL: f64 = 0.03;
/// SoC drift of that battery over a cycle.
const REPLAY_WARM_BATTERY_SOC_TOL: f64 = 0.015;

/// The `fastsim` layout's equations against FASTSim's own steps: FASTSim's
/// engine and motor powers replayed through the layout's engine, motor and
/// battery give FASTSim's fuel power and battery chemical power at every step,
/// and its SoC at the end (the controller aside).
#[test]
fn the_fastsim_layout_replays_fastsims_fuel_and_battery_step_by_step() {
    let Ok(dir) = std::env::var("EMSBENCH_FASTSIM_PEER") else {
        eprintln!(
            "EMSBENCH_FASTSIM_PEER unset: no FASTSim runs (scripts/fastsim-peer/run.sh makes them)"
        );
        return;
    };
    let runs = std::fs::read_to_string(format!("{dir}/fastsim-runs.csv")).unwrap();
    println!("| run | steps | max fuel Δ (rel) | max chem Δ (rel) | SoC end replay − FASTSim |");
    let mut replayed = 0;
    for line in runs.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if f[3] != "1" {
            continue;
        }
        let (car, cycle_name, start) = (f[0], f[1], f[2]);
        let (text, model) = fastsim_import(car);
        let Powertrain::Fastsim(p) = &model.powertrain else {
            unreachable!()
        };
        let warm_battery = text.contains("res.thrml");
        let (chem_tol, soc_tol) = if warm_battery {
            (REPLAY_WARM_BATTERY_REL_TOL, REPLAY_WARM_BATTERY_SOC_TOL)
        } else {
            (REPLAY_REL_TOL, 1e-6)
        };
        let steps = fastsim_steps(&format!("{dir}/steps-{car}-{cycle_name}-{start}.csv"));
        let (mut d_fuel, mut d_chem) = (0.0f64, 0.0f64);
        let mut soc = steps[0][1];
        for k in 1..steps.len() {
            let (prev, s) = (&steps[k - 1], &steps[k]);
            let dt = s[0] - prev[0];
            // FASTSim's auxiliaries are on the battery unless it cannot give
            // them, then on the engine (AuxOnResPriority).
            let fc_aux = s[12];
            let fuel = if s[4] > 0.5 {
                p.engine_fuel_w(s[3] + fc_aux) / s[11]
            } else {
                0.0
            };
            let em_el = if s[5].abs() < f64::MIN_POSITIVE {
                0.0
            } else {
                p.motor_electrical_w(s[5])
            };
            let chem = p.battery_chemical_w(em_el + s[9] - fc_aux);
            let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1.0);
            d_fuel = d_fuel.max(rel(fuel, s[10]));
            d_chem = d_chem.max(rel(chem, s[8]));
            soc -= chem * dt / p.battery_energy_j;
        }
        let d_soc = soc - steps[steps.len() - 1][1];
        println!(
            "| {car} {cycle_name} {start} | {} | {d_fuel:.1e} | {d_chem:.1e} | {d_soc:+.1e} |",
            steps.len()
        );
        assert!(
            d_fuel < REPLAY_REL_TOL,
            "{car} {cycle_name} {start}: fuel off by {d_fuel}"
        );
        assert!(
            d_chem < chem_tol,
            "{car} {cycle_name} {start}: battery off by {d_chem}"
        );
        assert!(
            d_soc.abs() < soc_tol,
            "{car} {cycle_name} {start}: SoC off by {d_soc}"
        );
        replayed += 1;
    }
    assert!(replayed >= 2, "{replayed} completed FASTSim runs in {dir}");
}

/// How close to the bottom of its window a battery counts as empty.
const EMPTY_SOC_TOL: f64 = 1e-3;
/// How far below the trace a speed counts as behind it [m/s].
const BEHIND_TOL_MPS: f64 = 0.1;

/// `fastsim-rgwdb` cannot finish the Prius's US06 (it meets a step the engine
/// cannot drive alone with the battery empty): FASTSim's own controller, run
/// by FASTSim with `trace_miss_opts = Allow`, empties the same battery on the
/// same cycle and falls behind the trace there. emsbench's trace is the same
/// for every strategy (so that gaps compare), so the replica stops where
/// FASTSim would slow down, and says why.
#[test]
fn fastsims_own_controller_empties_the_prius_battery_on_us06_too() {
    let Ok(dir) = std::env::var("EMSBENCH_FASTSIM_PEER") else {
        eprintln!(
            "EMSBENCH_FASTSIM_PEER unset: no FASTSim runs (scripts/fastsim-peer/run.sh makes them)"
        );
        return;
    };
    let car = "2016_TOYOTA_Prius_Two";
    let runs = std::fs::read_to_string(format!("{dir}/fastsim-runs-allow.csv")).unwrap();
    let row: Vec<&str> = runs
        .lines()
        .map(|l| l.split(',').collect::<Vec<_>>())
        .find(|f| f[0] == car && f[1] == "us06")
        .expect("FASTSim's Allow run of the Prius on US06");
    assert_eq!(
        row[3], "1",
        "FASTSim did not finish US06 with Allow: {row:?}"
    );
    let soc0: f64 = row[5].parse().unwrap();
    let (_, model) = fastsim_import(car);
    let Powertrain::Fastsim(p) = &model.powertrain else {
        unreachable!()
    };
    let target = emsbench::cycle::builtin("us06").unwrap();
    let cycle = model.follow(&target).unwrap();
    let opts = SimOptions {
        factors: comparison_factors(),
        soc_init: Some(soc0),
        ..SimOptions::default()
    };
    let err = sim::simulate(&model, &cycle, &mut FastsimRgwdb::new(), &opts).unwrap_err();
    let emsbench::error::SimError::BatteryInfeasible { step, soc, .. } = err.clone() else {
        panic!("not a battery stop: {err}");
    };
    assert!(soc - p.soc_min < EMPTY_SOC_TOL, "{err}");
    assert!(err.to_string().contains("battery empty"), "{err}");

    let steps = fastsim_steps(&format!("{dir}/steps-{car}-us06-cold-allow.csv"));
    assert_eq!(steps.len(), target.speed_mps().len());
    let empty = |k: usize| steps[k][1] - p.soc_min < EMPTY_SOC_TOL;
    let behind_when_empty: Vec<f64> = (0..steps.len())
        .filter(|&k| empty(k) && target.speed_mps()[k] - steps[k][13] > BEHIND_TOL_MPS)
        .map(|k| steps[k][0])
        .collect();
    let empty_s = (0..steps.len()).filter(|&k| empty(k)).count();
    println!(
        "Prius US06: fastsim-rgwdb stops at t = {:.0} s, SoC {soc:.6} (window from {}); FASTSim's own controller: battery empty {empty_s} s of {}, behind the trace with it empty at t = {behind_when_empty:?} s",
        target.time_s()[step],
        p.soc_min,
        steps.len()
    );
    assert!(
        behind_when_empty.iter().any(|t| (t - target.time_s()[step]).abs() < 60.0),
        "FASTSim is not behind the trace with its battery empty near t = {} s: {behind_when_empty:?}",
        target.time_s()[step]
    );
}
