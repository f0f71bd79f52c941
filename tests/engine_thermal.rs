//! The engine's thermal model (`[engine.thermal]`, FASTSim 3's
//! `FuelConverterThermal`): imported from the Sonata's `fc.thrml`, carried by
//! the simulator as a state (temperature and coefficient in the trajectory),
//! its start a problem setting; bad sections refused naming the YAML path or
//! the TOML field.

use emsbench::cycle;
use emsbench::model::Model;
use emsbench::sim::{simulate, trajectory_csv, SimOptions};
use emsbench::strategy;
use emsbench::vehicle::fastsim::{FastsimFile, ImportKind};
use emsbench::vehicle::{library, Vehicle, VehicleConfig};

const SONATA_YAML: &str = "vehicles/fastsim/2021_Hyundai_Sonata_Hybrid_Blue_thrml.yaml";

fn sonata_yaml() -> String {
    std::fs::read_to_string(SONATA_YAML).unwrap()
}

fn import_err(text: &str) -> String {
    FastsimFile::parse(text, "s.yaml")
        .and_then(|f| f.import(ImportKind::P2).map(|_| ()))
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_thermal_sections_in_fastsim_files_name_the_yaml_path() {
    let y = sonata_yaml();
    let cap = "heat_capacitance_joules_per_kelvin: 72132.17831078888";
    assert!(y.contains(cap), "the Sonata file's layout changed");
    let e = import_err(&y.replace(cap, "heat_capacitance_joules_per_kelvin: -5.0"));
    assert!(
        e.contains(
            "`pt_type.HEV.fc.thrml.FuelConverterThermal.heat_capacitance_joules_per_kelvin`"
        ) && e.contains("must be > 0"),
        "{e}"
    );
    let e = import_err(&y.replace("tstat_te_sto_kelvin: 358.15", "tstat_te_sto_kelvin: 280.0"));
    assert!(
        e.contains("`pt_type.HEV.fc.thrml.FuelConverterThermal.tstat_te_sto_kelvin`")
            && e.contains("ambient"),
        "{e}"
    );
    let e = import_err(&y.replace("            Exponential:\n", "            Quadratic:\n"));
    assert!(
        e.contains("`pt_type.HEV.fc.thrml.FuelConverterThermal.fc_eff_model`")
            && e.contains("Exponential and Linear"),
        "{e}"
    );
}

fn library_sonata_toml() -> String {
    library::entry("hyundai-sonata-fastsim")
        .unwrap()
        .toml
        .to_string()
}

fn toml_err(text: &str) -> String {
    VehicleConfig::from_toml(text, "v.toml")
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_thermal_sections_in_vehicle_files_name_the_toml_field() {
    let t = library_sonata_toml();
    let cap = "heat_capacitance_j_per_k = 72132.17831078888";
    assert!(t.contains(cap));
    let e = toml_err(&t.replace(cap, "heat_capacitance_j_per_k = -1.0"));
    assert!(
        e.contains("v.toml") && e.contains("engine.thermal.heat_capacitance_j_per_k"),
        "{e}"
    );
    let e = toml_err(&t.replace("tstat_start_open_k = 358.15", "tstat_start_open_k = 290.0"));
    assert!(
        e.contains("engine.thermal.tstat_start_open_k") && e.contains("ambient"),
        "{e}"
    );
    let e = toml_err(&t.replace("model = \"exponential\"", "model = \"quadratic\""));
    assert!(
        e.contains("v.toml") && e.contains("quadratic") && e.contains("exponential"),
        "{e}"
    );
    // A typo inside the section is refused too (no silent default).
    let e = toml_err(&t.replace("lag_k =", "lagk ="));
    assert!(e.contains("lagk"), "{e}");
}

/// ECMS on the library Sonata from `temp_k` on UDDS: (fuel g, final
/// temperature K, trajectory CSV).
fn run(temp_k: Option<f64>) -> (f64, f64, String) {
    let v = library::entry("hyundai-sonata-fastsim")
        .unwrap()
        .vehicle()
        .unwrap();
    let model = Model::new(v);
    let c = cycle::builtin("udds").unwrap();
    let mut s = strategy::build("ecms-cdcs", &Default::default(), None).unwrap();
    let opts = SimOptions {
        engine_temp_start_k: temp_k,
        ..SimOptions::default()
    };
    let r = simulate(&model, &c, s.as_mut(), &opts).unwrap();
    let last = r.trajectory.samples.last().unwrap();
    (
        r.metrics.fuel_g,
        last.engine_temp_k.unwrap(),
        trajectory_csv(&r.trajectory),
    )
}

#[test]
fn the_simulator_carries_the_engine_temperature() {
    let (cold_g, cold_end, cold_csv) = run(None);
    let (hot_g, hot_end, hot_csv) = run(Some(363.0));
    // A cold start burns more: the coefficient is 0.19 at 22 °C.
    assert!(cold_g > 1.2 * hot_g, "cold {cold_g} g, hot {hot_g} g");
    // The engine warms from cold; hot, the thermostat holds it near its
    // opening (358–363 K).
    assert!(cold_end > 330.0 && cold_end < 365.0, "{cold_end}");
    assert!(hot_end > 350.0 && hot_end < 366.0, "{hot_end}");
    // The trajectory has the temperature and the coefficient, the first row
    // at the start temperature.
    let header = hot_csv.lines().next().unwrap();
    assert!(
        header.ends_with(",engine_temp_k,thermal_coefficient"),
        "{header}"
    );
    let first: Vec<&str> = hot_csv.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(first[first.len() - 2], "363");
    assert!(cold_csv.lines().nth(1).unwrap().contains(",295.15,"));
    // Bit for bit the same run again.
    assert_eq!(run(Some(363.0)).2, hot_csv);
}

#[test]
fn without_a_thermal_section_nothing_changes() {
    // The section removed: the engine is warm (coefficient 1), no thermal
    // columns, and the start temperature is ignored.
    let t = library_sonata_toml();
    let start = t.find("\n[engine.thermal]").unwrap();
    let end = start + 1 + t[start + 1..].find("\n[gearbox]").unwrap();
    let warm = format!("{}{}", &t[..start], &t[end..]);
    let v = Vehicle::from_config(VehicleConfig::from_toml(&warm, "warm").unwrap()).unwrap();
    assert!(v.engine.thermal.is_none());
    let model = Model::new(v);
    let c = cycle::builtin("udds").unwrap();
    let mut s = strategy::build("ecms-cdcs", &Default::default(), None).unwrap();
    let r = simulate(&model, &c, s.as_mut(), &SimOptions::default()).unwrap();
    assert!(r
        .trajectory
        .samples
        .iter()
        .all(|s| s.engine_temp_k.is_none()));
    assert!(!trajectory_csv(&r.trajectory).contains("engine_temp_k"));
    // Warm throughout burns less than FASTSim's coefficient allows even hot.
    assert!(r.metrics.fuel_g < run(Some(363.0)).0);
}

#[test]
fn the_cli_takes_a_start_temperature_and_refuses_it_without_a_model() {
    let exe = env!("CARGO_BIN_EXE_emsbench");
    let o = std::process::Command::new(exe)
        .args([
            "simulate",
            "--vehicle",
            "hyundai-sonata-fastsim",
            "--cycle",
            "udds",
            "--strategy",
            "ecms-cdcs",
            "--engine-temp-start",
            "363",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = std::process::Command::new(exe)
        .args([
            "simulate",
            "--vehicle",
            "toyota-prius-fastsim",
            "--cycle",
            "udds",
            "--engine-temp-start",
            "363",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("--engine-temp-start") && e.contains("[engine.thermal]"),
        "{e}"
    );
}
