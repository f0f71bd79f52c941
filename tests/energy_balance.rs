//! The energy balance of the shared model closes for every layout (the default
//! through-the-road car, the P2 and the series cars of the library): over a whole
//! cycle, the energy at the wheels (computed here from the road-load equation,
//! independently of the model) reconciles with fuel energy, battery energy and
//! every loss, under the rule-based baseline and ECMS.

use emsbench::cycle::{self, DriveCycle};
use emsbench::model::Model;
use emsbench::sim::{simulate, SimOptions};
use emsbench::strategy;
use emsbench::vehicle::Vehicle;

/// Relative tolerance of the balance (the issue asks for 0.1 %).
const BALANCE_REL_TOL: f64 = 1e-3;

/// Road-load wheel energy `Σ F·v·dt` by the SPEC §1 formula, written out here.
fn wheel_energy_j(v: &Vehicle, c: &DriveCycle) -> (f64, f64) {
    let ch = &v.chassis;
    let (mut pos, mut net) = (0.0, 0.0);
    for k in 0..c.steps() {
        let dt = c.time_s()[k + 1] - c.time_s()[k];
        let vm = 0.5 * (c.speed_mps()[k] + c.speed_mps()[k + 1]);
        if vm <= 0.0 {
            continue;
        }
        let a = (c.speed_mps()[k + 1] - c.speed_mps()[k]) / dt;
        let f = ch.mass_kg * ch.rotating_mass_factor * a
            + 0.5 * ch.air_density_kgpm3 * ch.drag_coefficient * ch.frontal_area_m2 * vm * vm
            + ch.mass_kg * ch.gravity_mps2 * ch.rolling_resistance;
        let e = f * vm * dt;
        net += e;
        pos += e.max(0.0);
    }
    (pos, net)
}

fn check(name: &str) {
    for file in [
        None,
        Some("vehicles/bmw-330e-like.toml"),
        Some("vehicles/bmw-i3-rex-like.toml"),
        Some("vehicles/toyota-prius-like.toml"),
        Some("vehicles/toyota-prius-fastsim.toml"),
        Some("vehicles/hyundai-sonata-fastsim.toml"),
    ] {
        let vehicle = match file {
            None => Vehicle::builtin(),
            Some(f) => Vehicle::load(std::path::Path::new(f)).unwrap(),
        };
        // From the start SoC, and from just above the target (the engine and
        // the genset then work from the first steps).
        let low = vehicle.config.battery.soc_final + 0.01;
        for (strategy, soc_init) in [
            ("rule-cdcs", None),
            ("ecms-blended", None),
            ("rule-cdcs", Some(low)),
            ("ecms-cdcs", Some(low)),
        ] {
            check_one(&vehicle, name, strategy, soc_init);
        }
    }
}

fn check_one(vehicle: &Vehicle, name: &str, strategy: &str, soc_init: Option<f64>) {
    let c = cycle::builtin(name).unwrap();
    let model = Model::new(vehicle.clone());
    let mut s = strategy::build(strategy, &Default::default(), None).unwrap();
    let opts = SimOptions {
        soc_init,
        ..SimOptions::default()
    };
    let run = simulate(&model, &c, s.as_mut(), &opts).unwrap();
    let name = format!(
        "{} {name} {strategy} from {soc_init:?}",
        vehicle.config.name
    );
    balance(vehicle, &c, &run.trajectory, &name);
}

/// Checks the three balances of a run's trajectory on `c`.
fn balance(vehicle: &Vehicle, c: &DriveCycle, t: &emsbench::sim::Trajectory, name: &str) {
    let (wheel_pos, wheel_net) = wheel_energy_j(vehicle, c);
    let mut delivered = 0.0; // front + rear − friction at the wheels
    let (mut fuel, mut chem) = (0.0, 0.0);
    let mut losses = 0.0;
    for (k, (p, b)) in t.points.iter().zip(&t.battery).enumerate() {
        let dt = c.time_s()[k + 1] - c.time_s()[k];
        delivered += p.delivered_w() * dt;
        fuel += p.fuel_w * dt;
        chem += b.chemical_w * dt;
        // Every loss, written out here rather than through `losses_w`.
        let engine_loss = p.fuel_w - p.engine_torque_nm * p.engine_radps;
        let machines: f64 = p
            .machines
            .iter()
            .map(|m| m.loss_w + m.transmission_loss_w)
            .sum();
        losses += (engine_loss
            + p.clutch_loss_w
            + p.driveline_loss_w
            + machines
            + p.friction_brake_w
            + p.aux_w
            + b.loss_w)
            * dt;
    }
    // 1. The model puts exactly the demanded power at the wheels.
    assert!(
        (delivered - wheel_net).abs() <= BALANCE_REL_TOL * wheel_pos,
        "{name}: wheels {delivered} vs road load {wheel_net}"
    );
    // 2. Sources = wheel energy + losses (the start fuel is not a power flow).
    let sources = fuel + chem;
    let sinks = wheel_net + losses;
    let rel = (sources - sinks).abs() / sources;
    println!("{name}: fuel {:.3} MJ + battery {:.3} MJ = wheels {:.3} MJ + losses {:.3} MJ; mismatch {:.2e}", fuel / 1e6, chem / 1e6, wheel_net / 1e6, losses / 1e6, rel);
    assert!(rel <= BALANCE_REL_TOL, "{name}: balance off by {rel}");
    // 3. The battery's energy matches its SoC change within the Voc variation.
    let soc0 = t.samples[0].soc;
    let soc_n = t.samples.last().unwrap().soc;
    let e_soc = vehicle.battery.energy_between_j(soc_n, soc0);
    assert!(
        (chem - e_soc).abs() <= 0.01 * e_soc.abs().max(1e5),
        "{name}: chem {chem} vs ΔSoC energy {e_soc}"
    );
}

#[test]
fn energy_balance_nedc() {
    check("nedc");
}

#[test]
fn energy_balance_wltc3b() {
    check("wltc3b");
}

/// The n-state DP's path on the thermal Sonata (SoC × engine temperature, from
/// the file's cold start): its replay, whose fuel each step is the warm map's
/// over the thermal coefficient, closes the same balances.
#[test]
fn energy_balance_of_the_thermal_dp_path() {
    let vehicle =
        Vehicle::load(std::path::Path::new("vehicles/hyundai-sonata-fastsim.toml")).unwrap();
    assert!(vehicle.engine.thermal.is_some());
    let c = cycle::builtin("nedc").unwrap();
    let settings = emsbench::solver::DpSettings {
        soc_step: 0.002,
        ..Default::default()
    };
    let model = Model::new(vehicle.clone());
    let (_, dp) =
        emsbench::solver::dp_on_cycle(&model, &c, &settings, &|_| {}, std::time::Instant::now())
            .unwrap();
    assert!(
        !dp.solution.slow_axes.is_empty(),
        "the temperature was a state"
    );
    let run = dp.run.expect("a feasible DP path");
    let t = &run.trajectory;
    assert!(
        t.samples
            .iter()
            .any(|x| x.thermal_coefficient.is_some_and(|k| k < 0.5)),
        "the cold engine's coefficient is in the path"
    );
    balance(
        &vehicle,
        &c,
        t,
        "hyundai-sonata-fastsim nedc dp (SoC × temperature)",
    );
}
