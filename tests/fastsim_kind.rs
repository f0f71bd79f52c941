//! The `fastsim` import kind and the `fastsim-rgwdb` strategy without FASTSim
//! itself (tests/fastsim_peer.rs compares them with FASTSim 3.1.0): the
//! layout's candidates are FASTSim's equations, the DP is at or below
//! FASTSim's controller on the same model, the controller is deterministic and
//! refused elsewhere, and bad `[fastsim]` input names its field.

use emsbench::model::Model;
use emsbench::powertrain::{Mode, Powertrain, StepData};
use emsbench::sim::{self, SimOptions};
use emsbench::solver::{solve_dp, DpSettings, DpStatus, Problem};
use emsbench::strategy::{self, FastsimRgwdb, StrategySettings};
use emsbench::vehicle::fastsim::{FastsimFile, ImportKind};
use emsbench::vehicle::{Factors, Vehicle, VehicleConfig};

const PRIUS: &str = "vehicles/fastsim/2016_TOYOTA_Prius_Two.yaml";
const SONATA: &str = "vehicles/fastsim/2021_Hyundai_Sonata_Hybrid_Blue_thrml.yaml";

fn import_text(file: &str) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
    FastsimFile::load(&path)
        .unwrap()
        .import(ImportKind::Fastsim)
        .unwrap()
        .0
}

fn model(file: &str) -> Model {
    let cfg = VehicleConfig::from_toml(&import_text(file), file).unwrap();
    Model::new(Vehicle::from_config(cfg).unwrap())
}

fn opts() -> SimOptions {
    SimOptions {
        factors: Some(Factors {
            s_dis: 2.9,
            s_chg: 2.9,
            s_sustain: 2.9,
            derived_for: None,
        }),
        ..SimOptions::default()
    }
}

#[test]
fn the_fastsim_candidates_are_fastsims_equations() {
    let m = model(SONATA);
    let Powertrain::Fastsim(p) = &m.powertrain else {
        panic!("not the fastsim layout")
    };
    let cycle = emsbench::cycle::builtin("udds").unwrap();
    let tables = m.tables(&cycle).unwrap();
    let aux = m.vehicle.battery.aux_power_w;
    let mut driving = 0;
    for t in &tables {
        let StepData::Fastsim(s) = &t.step else {
            panic!("not a fastsim step")
        };
        // FASTSim's transmission.
        let eta = p.transmission_efficiency;
        let want_in = match t.mode {
            Mode::Standstill => 0.0,
            _ if t.demand.wheel_power_w > 0.0 => t.demand.wheel_power_w / eta,
            _ => t.demand.wheel_power_w * eta,
        };
        assert!((s.p_in_w - want_in).abs() <= 1e-9 * want_in.abs().max(1.0));
        if t.mode == Mode::Traction {
            // Engine off: the motor takes all of it, the battery FASTSim's chemical power.
            let i = s.find_off(0).unwrap();
            let el = s.p_in_w / p.motor_curve.efficiency_at(s.p_in_w) + aux;
            let eta_b = p.battery_efficiency_at(el);
            assert!((t.power_w[i] - el / eta_b).abs() < 1e-6, "{}", t.power_w[i]);
            assert!(t.fuel_g[i].abs() < 1e-300, "{}", t.fuel_g[i]);
            driving += 1;
        }
        // Engine on at each level: FASTSim's fuel power over the step.
        for (l, &pfc) in p.engine_levels.iter().enumerate() {
            if let Some(i) = s.find_on(l) {
                let want = p.engine_fuel_w(pfc) / m.vehicle.engine.lhv_j_per_g * t.dt_s();
                assert!((t.fuel_g[i] - want).abs() <= 1e-12 * want.max(1.0));
            }
        }
    }
    assert!(driving > 100);
    // The controller's operating point is an engine level.
    let k = p.controller.as_ref().unwrap();
    let best = k.frac_of_most_eff_pwr_to_run_fc * p.engine_peak_eff_w;
    assert!(p.engine_levels.iter().any(|&l| (l - best).abs() < 1e-6));
}

#[test]
fn the_dp_is_at_or_below_fastsims_controller_on_the_same_model() {
    // The Prius (no engine thermal model: the DP's problem is the simulator's).
    let m = model(PRIUS);
    for name in ["udds", "hwfet"] {
        let cycle = emsbench::cycle::builtin(name).unwrap();
        let mut rg = FastsimRgwdb::new();
        let r = sim::simulate(&m, &cycle, &mut rg, &opts()).unwrap();
        let p = Problem::build(&m, &cycle, 0.001).unwrap();
        let dp = solve_dp(&p, &DpSettings::default(), &|_| {}).unwrap();
        assert_eq!(dp.status, DpStatus::Optimal, "{name}");
        assert!(
            dp.fuel_g <= r.metrics.fuel_corrected_g,
            "{name}: DP {} g above fastsim-rgwdb {} g",
            dp.fuel_g,
            r.metrics.fuel_corrected_g
        );
    }
}

#[test]
fn fastsims_controller_is_deterministic_and_runs_only_on_its_layout() {
    let m = model(PRIUS);
    let cycle = emsbench::cycle::builtin("hwfet").unwrap();
    let run = || {
        let mut s = strategy::build("fastsim-rgwdb", &StrategySettings::default(), None).unwrap();
        sim::simulate(&m, &cycle, s.as_mut(), &opts()).unwrap()
    };
    let (a, b) = (run(), run());
    assert_eq!(a.metrics.fuel_g.to_bits(), b.metrics.fuel_g.to_bits());
    assert_eq!(a.trajectory.path(), b.trajectory.path());
    // On the p2 import: refused with what to do.
    let p2 = Model::new(
        emsbench::vehicle::library::entry("hyundai-sonata-fastsim")
            .unwrap()
            .vehicle()
            .unwrap(),
    );
    let mut s = FastsimRgwdb::new();
    let e = sim::simulate(&p2, &cycle, &mut s, &opts())
        .unwrap_err()
        .to_string();
    assert!(e.contains("--kind fastsim") && e.contains("p2"), "{e}");
}

#[test]
fn bad_fastsim_sections_name_their_field() {
    let text = import_text(SONATA);
    let cases: [(&str, &str, &str); 4] = [
        (
            "transmission_efficiency = 0.98",
            "transmission_efficiency = 1.2",
            "fastsim.transmission_efficiency",
        ),
        (
            "battery_energy_j = 5760000.0",
            "battery_energy_j = -1.0",
            "fastsim.battery_energy_j",
        ),
        (
            "temp_fc_allowed_off_k = 338.15\n",
            "",
            "fastsim.controller.temp_fc_forced_on_k",
        ),
        (
            "frac_pwr_demand_fc_forced_on = 0.4216108997716131",
            "frac_pwr_demand_fc_forced_on = 1.5",
            "fastsim.controller.frac_pwr_demand_fc_forced_on",
        ),
    ];
    for (from, to, field) in cases {
        assert!(text.contains(from), "{from}");
        let bad = text.replacen(from, to, 1);
        let e = VehicleConfig::from_toml(&bad, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains(field) && e.contains("bad.toml:"), "{field}: {e}");
    }
    // A [fastsim] section in another layout's file.
    let p2 = emsbench::vehicle::library::entry("hyundai-sonata-fastsim")
        .unwrap()
        .toml;
    let fs = &text[text.find("\n[fastsim]").unwrap()..text.find("\n[fastsim.controller]").unwrap()];
    let e = VehicleConfig::from_toml(&format!("{p2}{fs}"), "p2.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("[fastsim]") && e.contains("p2"), "{e}");
}
