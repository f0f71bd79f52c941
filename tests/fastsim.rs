//! FASTSim's vehicle files (vehicles/fastsim/, Apache-2.0 with its LICENSE and
//! NOTICE): the chassis read from them gives FASTSim's own road-load energies on
//! UDDS and HWFET (`reference-fastsim-3.1.0.csv`) within 1 %; files that are not
//! FASTSim hybrids are refused with the path in the file.

use emsbench::cycle;
use emsbench::model::Demand;
use emsbench::vehicle::fastsim::FastsimFile;

/// Road-load energies within this of FASTSim's (issue 18: 1 %).
const ROAD_LOAD_REL_TOL: f64 = 0.01;

const DIR: &str = "vehicles/fastsim";

/// `(vehicle, cycle) → (drag J, rolling J)` from FASTSim's reference results.
fn reference() -> Vec<(String, String, f64, f64)> {
    let text = std::fs::read_to_string(format!("{DIR}/reference-fastsim-3.1.0.csv")).unwrap();
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (v, c, d, rr) = (
        col("vehicle"),
        col("cycle"),
        col("drag_energy_j"),
        col("rolling_energy_j"),
    );
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            (
                rec[v].to_string(),
                rec[c].to_string(),
                rec[d].parse().unwrap(),
                rec[rr].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn road_load_energies_match_fastsim_within_one_percent() {
    let refs = reference();
    assert_eq!(refs.len(), 4);
    for (vehicle, cycle_name, drag_ref, rolling_ref) in refs {
        let file =
            FastsimFile::load(std::path::Path::new(&format!("{DIR}/{vehicle}.yaml"))).unwrap();
        let chassis = file.chassis().unwrap();
        let c = cycle::builtin(&cycle_name).unwrap();
        let (mut drag, mut rolling) = (0.0, 0.0);
        for k in 0..c.steps() {
            let d = Demand::new(&chassis, &c.step(k));
            drag += d.aero_n * d.speed_mps * d.dt_s;
            rolling += d.rolling_n * d.speed_mps * d.dt_s;
        }
        let (ed, er) = (drag / drag_ref - 1.0, rolling / rolling_ref - 1.0);
        println!(
            "{vehicle} {cycle_name}: drag {drag:.0} J vs {drag_ref:.0} ({:+.3} %), rolling {rolling:.0} J vs {rolling_ref:.0} ({:+.3} %)",
            100.0 * ed,
            100.0 * er
        );
        assert!(
            ed.abs() < ROAD_LOAD_REL_TOL,
            "{vehicle} {cycle_name} drag {ed}"
        );
        assert!(
            er.abs() < ROAD_LOAD_REL_TOL,
            "{vehicle} {cycle_name} rolling {er}"
        );
    }
}

#[test]
fn files_that_are_not_fastsim_hybrids_are_refused_with_the_path() {
    let err = |text: &str| {
        FastsimFile::parse(text, "x.yaml")
            .and_then(|f| f.hybrid_kind().map(|_| ()))
            .unwrap_err()
            .to_string()
    };
    // Not FASTSim's at all.
    let e = err("name: a shopping list\nitems: [milk]\n");
    assert!(
        e.contains("x.yaml") && e.contains("`pt_type`") && e.contains("not a FASTSim"),
        "{e}"
    );
    // Not YAML.
    let e = err("pt_type: [unclosed\n");
    assert!(e.contains("not a YAML file"), "{e}");
    // A conventional car: nothing to split.
    let e = err("name: c\npt_type:\n  ConventionalVehicle:\n    fc: {}\nchassis: {}\nmass_kilograms: 1500\n");
    assert!(
        e.contains("`pt_type`") && e.contains("ConventionalVehicle") && e.contains("only hybrids"),
        "{e}"
    );
    // A missing chassis value names its path.
    let sonata =
        std::fs::read_to_string(format!("{DIR}/2021_Hyundai_Sonata_Hybrid_Blue_thrml.yaml"))
            .unwrap();
    let f = FastsimFile::parse(&sonata.replace("  drag_coef: 0.24\n", ""), "s.yaml").unwrap();
    let e = f.chassis().unwrap_err().to_string();
    assert!(
        e.contains("s.yaml") && e.contains("`chassis.drag_coef`: missing"),
        "{e}"
    );
    let f = FastsimFile::parse(
        &sonata.replace("drag_coef: 0.24", "drag_coef: fast"),
        "s.yaml",
    )
    .unwrap();
    let e = f.chassis().unwrap_err().to_string();
    assert!(
        e.contains("`chassis.drag_coef`") && e.contains("not a finite number"),
        "{e}"
    );
    assert_eq!(
        FastsimFile::parse(&sonata, "s.yaml")
            .unwrap()
            .hybrid_kind()
            .unwrap(),
        "HEV"
    );
}

use emsbench::model::Model;
use emsbench::solver::{DpSettings, DpStatus};
use emsbench::vehicle::fastsim::ImportKind;
use emsbench::vehicle::{library, Vehicle, VehicleConfig};

const PRIUS: &str = "2016_TOYOTA_Prius_Two";
const SONATA: &str = "2021_Hyundai_Sonata_Hybrid_Blue_thrml";

fn source(vehicle: &str) -> FastsimFile {
    FastsimFile::load(std::path::Path::new(&format!("{DIR}/{vehicle}.yaml"))).unwrap()
}

/// A library file without its `[factors]` block (derived after the import).
fn without_factors(text: &str) -> String {
    let start = text.find("[factors]").unwrap();
    let end = start + text[start..].find("[control]").unwrap();
    format!("{}{}", &text[..start], &text[end..])
}

#[test]
fn the_library_imports_are_what_the_importer_writes() {
    for (vehicle, kind, entry) in [
        (PRIUS, ImportKind::PowerSplit, "toyota-prius-fastsim"),
        (SONATA, ImportKind::P2, "hyundai-sonata-fastsim"),
    ] {
        let (text, import) = source(vehicle).import(kind).unwrap();
        let lib = library::entry(entry).unwrap().toml;
        assert_eq!(
            without_factors(lib).replace(" (in the emsbench sources)", ""),
            text,
            "{entry}: re-import with `emsbench vehicle import`"
        );
        // Both kinds of both files import and build.
        for k in [ImportKind::P2, ImportKind::PowerSplit] {
            let (t, _) = source(vehicle).import(k).unwrap();
            let v = Vehicle::from_config(VehicleConfig::from_toml(&t, "import").unwrap()).unwrap();
            assert_eq!(Model::new(v).powertrain.kind(), k.kind());
        }
        // The battery resistances lose what FASTSim loses at the matching power.
        let v = 250.0;
        let ([r_d, _], [i_d, _]) = import.battery_resistances(v);
        let p = v * i_d - r_d * i_d * i_d;
        assert!((p / import.battery_power_w - 1.0).abs() < 1e-9, "{p}");
        let chem = v * i_d;
        assert!((p / chem - import.battery_efficiency.0).abs() < 1e-9);
    }
    // The Sonata's engine thermal model is imported, its battery's named as
    // left out; the Prius has none.
    let (_, sonata) = source(SONATA).import(ImportKind::P2).unwrap();
    assert!(sonata.thermal.is_some());
    assert!(!sonata
        .left_out
        .iter()
        .any(|(p, _)| p == "pt_type.HEV.fc.thrml"));
    assert!(sonata
        .left_out
        .iter()
        .any(|(p, _)| p == "pt_type.HEV.res.thrml"));
    let (_, prius) = source(PRIUS).import(ImportKind::P2).unwrap();
    assert!(prius.thermal.is_none());
}

/// FASTSim's reference row: (vehicle, cycle, fuel energy J, start SoC).
fn fastsim_fuel() -> Vec<(String, String, f64, f64)> {
    let text = std::fs::read_to_string(format!("{DIR}/reference-fastsim-3.1.0.csv")).unwrap();
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (v, c, f, s) = (
        col("vehicle"),
        col("cycle"),
        col("fuel_energy_j"),
        col("soc_start"),
    );
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            (
                rec[v].to_string(),
                rec[c].to_string(),
                rec[f].parse().unwrap(),
                rec[s].parse().unwrap(),
            )
        })
        .collect()
}

/// The DP's fuel energy [J] of a vehicle file on a cycle, charge-sustaining
/// from `soc`, as `emsbench dp` solves it (over SoC × engine temperature for a
/// car with an engine thermal model, from the file's start temperature).
fn dp_fuel_energy_j(mut cfg: VehicleConfig, cycle_name: &str, soc: f64) -> f64 {
    cfg.battery.soc_init = soc;
    cfg.battery.soc_final = soc;
    let v = Vehicle::from_config(cfg).unwrap();
    let lhv = v.engine.lhv_j_per_g;
    let model = Model::new(v);
    let c = cycle::builtin(cycle_name).unwrap();
    let (_, run) = emsbench::solver::dp_on_cycle(
        &model,
        &c,
        &DpSettings::default(),
        &|_| {},
        std::time::Instant::now(),
    )
    .unwrap();
    assert_eq!(run.solution.status, DpStatus::Optimal, "{cycle_name}");
    run.solution.fuel_g * lhv
}

#[test]
fn the_optimum_on_the_imported_cars_against_fastsims_own_controller() {
    println!("| car | cycle | FASTSim MJ | emsbench | DP MJ | DP vs FASTSim |");
    for (vehicle, cycle_name, fastsim_j, soc) in fastsim_fuel() {
        let entries: &[&str] = if vehicle == PRIUS {
            &["toyota-prius-fastsim", "toyota-prius-fastsim-p2"]
        } else {
            &["hyundai-sonata-fastsim"]
        };
        for &entry in entries {
            let cfg = if entry == "toyota-prius-fastsim-p2" {
                // FASTSim's own topology for the Prius: the P2 import.
                let (text, _) = source(PRIUS).import(ImportKind::P2).unwrap();
                let mut cfg = VehicleConfig::from_toml(&text, "p2 import").unwrap();
                cfg.factors = library::entry("toyota-prius-fastsim")
                    .unwrap()
                    .config()
                    .unwrap()
                    .factors;
                cfg
            } else {
                library::entry(entry).unwrap().config().unwrap()
            };
            let dp_j = dp_fuel_energy_j(cfg, &cycle_name, soc);
            let gap = dp_j / fastsim_j - 1.0;
            println!(
                "| {vehicle} | {cycle_name} | {:.3} | {entry} | {:.3} | {:+.2} % |",
                fastsim_j / 1e6,
                dp_j / 1e6,
                100.0 * gap
            );
            // On FASTSim's own (parallel, power-based) topology the optimum is
            // below FASTSim's rule-based controller. The power-split sends part
            // of the engine's power through MG1 and MG2 (losses FASTSim's
            // parallel model of the Prius does not have): within 2 % of it.
            if entry.ends_with("p2") || vehicle == SONATA {
                assert!(
                    gap < 0.0,
                    "{entry} {cycle_name}: DP {dp_j} ≥ FASTSim {fastsim_j}"
                );
            } else {
                assert!(gap.abs() < 0.02, "{entry} {cycle_name}: {gap}");
            }
        }
    }
}

#[test]
fn bad_fastsim_files_are_refused_with_the_path_in_the_file() {
    let prius = std::fs::read_to_string(format!("{DIR}/{PRIUS}.yaml")).unwrap();
    let import = |text: &str| {
        FastsimFile::parse(text, "p.yaml")
            .and_then(|f| f.import(ImportKind::PowerSplit).map(|_| ()))
            .unwrap_err()
            .to_string()
    };
    // A battery-electric car: nothing to split.
    let e = import(&prius.replace("pt_type:\n  HEV:", "pt_type:\n  BEV:"));
    assert!(
        e.contains("`pt_type`") && e.contains("BEV") && e.contains("only hybrids"),
        "{e}"
    );
    // A missing field.
    let e = import(&prius.replace("      pwr_out_max_watts: 71000.0\n", ""));
    assert!(
        e.contains("`pt_type.HEV.fc.pwr_out_max_watts`: missing"),
        "{e}"
    );
    // A non-monotone efficiency grid.
    let grid = "            - - 0.0\n              - 0.005\n              - 0.015\n";
    assert!(prius.contains(grid), "the Prius file's layout changed");
    let e = import(&prius.replacen(
        grid,
        "            - - 0.0\n              - 0.015\n              - 0.005\n",
        1,
    ));
    assert!(
        e.contains("`pt_type.HEV.fc.eff_interp_from_pwr_out.data.grid`")
            && e.contains("not monotone"),
        "{e}"
    );
    // A driveline efficiency that is a map.
    let e = import(&prius.replace(
        "      eff_interp: 0.98\n",
        "      eff_interp:\n        Speed: [1, 2]\n",
    ));
    assert!(
        e.contains("`pt_type.HEV.transmission.eff_interp`") && e.contains("constant"),
        "{e}"
    );
}

#[test]
fn the_import_command_writes_a_file_the_other_commands_take_and_refuses_with_a_path() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("prius.toml");
    let exe = env!("CARGO_BIN_EXE_emsbench");
    let run = |args: &[&str]| std::process::Command::new(exe).args(args).output().unwrap();
    let o = run(&[
        "vehicle",
        "import",
        "--fastsim",
        &format!("{DIR}/{PRIUS}.yaml"),
        "--kind",
        "power-split",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("kind = \"power-split\"") && text.contains("ASSUMED"));
    let o = run(&["dp", "--cycle", "udds", "--vehicle", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // A battery-electric car: one message with the path, a non-zero exit.
    let bev = dir.path().join("bev.yaml");
    let prius = std::fs::read_to_string(format!("{DIR}/{PRIUS}.yaml")).unwrap();
    std::fs::write(&bev, prius.replace("pt_type:\n  HEV:", "pt_type:\n  BEV:")).unwrap();
    let o = run(&[
        "vehicle",
        "import",
        "--fastsim",
        bev.to_str().unwrap(),
        "--kind",
        "p2",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("bev.yaml") && err.contains("`pt_type`"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn an_import_without_a_kind_is_refused_with_the_kinds_and_what_they_mean() {
    let exe = env!("CARGO_BIN_EXE_emsbench");
    let o = std::process::Command::new(exe)
        .args([
            "vehicle",
            "import",
            "--fastsim",
            &format!("{DIR}/{PRIUS}.yaml"),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(o.stdout.is_empty());
    for k in ImportKind::ALL {
        assert!(
            err.contains(&format!("  {}: {}", k.name(), k.meaning())),
            "{err}"
        );
    }
    assert!(err.contains("--kind"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn an_edited_vehicle_keeping_its_library_factors_is_warned_about() {
    let dir = tempfile::tempdir().unwrap();
    let exe = env!("CARGO_BIN_EXE_emsbench");
    let run = |file: &std::path::Path| {
        std::process::Command::new(exe)
            .args([
                "simulate",
                "--cycle",
                "nedc",
                "--strategy",
                "rule-cdcs",
                "--vehicle",
            ])
            .arg(file)
            .output()
            .unwrap()
    };
    let lib = library::entry("bmw-330e-like").unwrap().toml;
    // As printed: no warning.
    let same = dir.path().join("same.toml");
    std::fs::write(&same, lib).unwrap();
    let o = run(&same);
    assert!(o.status.success());
    assert!(!String::from_utf8_lossy(&o.stderr).contains("warning"));
    // A heavier car with the library's factors: a warning that says what to do.
    let edited = dir.path().join("heavier.toml");
    let text = lib;
    let start = text.find("mass_kg = ").unwrap();
    let end = start + text[start..].find('\n').unwrap();
    let text = format!("{}mass_kg = 1950.0{}", &text[..start], &text[end..]);
    std::fs::write(&edited, &text).unwrap();
    let o = run(&edited);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: ") && err.contains("derived for other parameters"),
        "{err}"
    );
    assert!(err.contains("Delete the [factors] section"), "{err}");
    // Every library car's factors match its parameters.
    for e in library::LIBRARY {
        let v = e.vehicle().unwrap();
        let f = v.factors.expect("library cars carry factors");
        assert_eq!(
            f.derived_for,
            Some(emsbench::vehicle::fingerprint(&v.config)),
            "{}: set derived_for to the fingerprint",
            e.name
        );
    }
}
