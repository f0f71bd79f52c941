//! PMP on cycles unlike the bundled trips (issue 14): repeated highway and
//! aggressive cycles, mixed compositions, a synthetic constant-speed cruise, a hilly
//! cruise, a km/h CSV written here and repeated, and an edited vehicle. On every one
//! the shooting must say `optimal` (or `inactive`), end within its SoC tolerance of
//! the target, and land within 1 % (or the DP's grid tolerance) of the DP.

use emsbench::cycle::{self, parse_csv, DriveCycle};
use emsbench::model::Model;
use emsbench::sim::SimOptions;
use emsbench::solver::{shoot_pmp, PmpSettings, PmpStatus};
use emsbench::vehicle::{Vehicle, VehicleConfig};

mod reference;

/// The DP's SoC spacing here: the command line's default.
const STEP: f64 = 0.001;
/// PMP within this of the DP where the target binds (Kim, Cha & Peng 2011: about 1 %).
const PMP_VS_DP: f64 = 0.01;
/// Where the target does not bind the DP burns little: PMP within this many grams.
const PMP_VS_DP_G: f64 = 2.0;

/// Samples of `speed(t)` [m/s] every second over `[0, duration]`.
fn sampled(
    name: &str,
    duration_s: usize,
    speed: impl Fn(f64) -> f64,
    grade: impl Fn(f64) -> f64,
) -> DriveCycle {
    let t: Vec<f64> = (0..=duration_s).map(|k| k as f64).collect();
    let v = t.iter().map(|&t| speed(t).max(0.0)).collect();
    let g = t.iter().map(|&t| grade(t)).collect();
    DriveCycle::new(name, t.clone(), v, Some(g)).unwrap()
}

/// Ramps from rest to `v` over `ramp` seconds, holds, and back to rest at `end`.
fn trapezoid(t: f64, v: f64, ramp: f64, end: f64) -> f64 {
    v * (t / ramp).min(1.0).min((end - t) / ramp).max(0.0)
}

/// Constant 100 km/h for an hour (every step the same: the Hamiltonian ties on all).
fn cruise() -> DriveCycle {
    sampled(
        "cruise100",
        3600,
        |t| trapezoid(t, 100.0 / 3.6, 30.0, 3600.0),
        |_| 0.0,
    )
}

/// 80 km/h over rolling hills: ±4 % grade with a 5 km wavelength.
fn hilly() -> DriveCycle {
    let v = 80.0 / 3.6;
    sampled(
        "hills80",
        3000,
        |t| trapezoid(t, v, 25.0, 3000.0),
        |t| 0.04 * (2.0 * std::f64::consts::PI * v * t / 5000.0).sin(),
    )
}

/// A 600 s highway trace in km/h, written as a CSV file's text and parsed.
fn highway_csv() -> DriveCycle {
    let mut text = String::from("time_s,speed_kmh\n");
    for k in 0..=600 {
        let t = k as f64;
        let wave = 100.0 + 12.0 * (t / 19.0).sin() + 6.0 * (t / 6.0).sin();
        let v = wave * (t / 40.0).min(1.0).min((600.0 - t) / 40.0).max(0.0);
        text.push_str(&format!("{t},{v:.2}\n"));
    }
    parse_csv(text.as_bytes(), "highway600.csv").unwrap()
}

fn composed(spec: &str) -> DriveCycle {
    cycle::resolve(spec).unwrap()
}

/// The built-in car 300 kg heavier with 30 % more drag.
fn heavy() -> Model {
    let mut cfg = VehicleConfig::builtin();
    cfg.chassis.mass_kg += 300.0;
    cfg.chassis.drag_coefficient *= 1.3;
    Model::new(Vehicle::from_config(cfg).unwrap())
}

struct Outcome {
    name: String,
    dp_g: f64,
    /// The DP's proven lower bound.
    lower_g: f64,
    dp_soc: f64,
    pmp_g: f64,
    pmp_soc: f64,
    status: PmpStatus,
    iterations: usize,
}

fn compare(model: &Model, c: &DriveCycle, label: &str) -> Outcome {
    let tables = model.tables(c).unwrap();
    let dp = reference::certified_dp(model, c, &tables, STEP, label);
    let lower_g = reference::lower_bound_g(&dp, label);
    let pmp = shoot_pmp(
        model,
        c,
        &tables,
        &PmpSettings::default(),
        &SimOptions::default(),
    )
    .unwrap();
    Outcome {
        name: label.to_string(),
        dp_g: dp.fuel_g,
        lower_g,
        dp_soc: *dp.soc.last().unwrap(),
        pmp_g: pmp.run.metrics.fuel_corrected_g,
        pmp_soc: pmp.run.metrics.soc_final,
        status: pmp.status,
        iterations: pmp.iterations,
    }
}

#[test]
fn pmp_meets_the_target_and_the_dp_on_cycles_unlike_the_trips() {
    let builtin = Model::new(Vehicle::builtin());
    let target = builtin.vehicle.config.battery.soc_final;
    let tol = PmpSettings::default().soc_tolerance;
    let hw = highway_csv();
    let mut cases: Vec<(&Model, DriveCycle, String)> = Vec::new();
    for spec in [
        "hwfet*4",
        "hwfet*6",
        "us06*3",
        "us06*5",
        "udds+hwfet*2+us06",
        "artemis-motorway+artemis-urban*3+hwfet",
        "wltc3b*2+hwfet*3",
    ] {
        cases.push((&builtin, composed(spec), spec.to_string()));
    }
    for n in [5, 8] {
        cases.push((
            &builtin,
            hw.repeat(n).unwrap(),
            format!("highway600.csv*{n}"),
        ));
    }
    cases.push((&builtin, cruise(), "cruise 100 km/h, 1 h".into()));
    cases.push((&builtin, hilly(), "hills ±4 %, 80 km/h".into()));
    let heavy = heavy();
    cases.push((
        &heavy,
        composed("hwfet*4"),
        "hwfet*4, +300 kg, cd ×1.3".into(),
    ));
    cases.push((
        &heavy,
        hw.repeat(6).unwrap(),
        "highway600.csv*6, +300 kg, cd ×1.3".into(),
    ));

    let outcomes: Vec<Outcome> = std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .iter()
            .map(|(m, c, label)| scope.spawn(move || compare(m, c, label)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    println!("| cycle | PMP corrected g | DP g | gap | PMP SoC_N | DP SoC_N | status | sims |");
    for o in &outcomes {
        println!(
            "| {} | {:.2} | {:.2} | {:+.3} % | {:.5} | {:.5} | {} | {} |",
            o.name,
            o.pmp_g,
            o.dp_g,
            100.0 * (o.pmp_g - o.dp_g) / o.dp_g.max(f64::MIN_POSITIVE),
            o.pmp_soc,
            o.dp_soc,
            o.status.as_str(),
            o.iterations
        );
    }
    let mut active = 0;
    for o in &outcomes {
        // Riding the lower SoC limit (the cruise drains to it before charging)
        // is said, not called optimal.
        if let PmpStatus::StateConstrained { .. } = o.status {
            continue;
        }
        assert!(
            o.status.is_optimal(),
            "{}: status {}",
            o.name,
            o.status.as_str()
        );
        if o.status == PmpStatus::Inactive {
            assert!(o.pmp_soc >= target, "{}", o.name);
            assert!(
                o.pmp_g <= o.dp_g + PMP_VS_DP_G,
                "{}: {} g against the DP's {} g",
                o.name,
                o.pmp_g,
                o.dp_g
            );
            continue;
        }
        active += 1;
        assert!(
            o.pmp_soc >= target && o.pmp_soc <= target + tol,
            "{}: SoC_N {} outside [{target}, {target} + {tol}]",
            o.name,
            o.pmp_soc
        );
        let gap = (o.pmp_g - o.dp_g) / o.dp_g;
        // Within 1 % of the DP, or inside the DP's bracket.
        let bracket = (o.dp_g - o.lower_g) / o.dp_g;
        assert!(
            gap.abs() <= PMP_VS_DP.max(bracket),
            "{}: PMP {:.2} g against the DP's {:.2} g ({:+.2} %)",
            o.name,
            o.pmp_g,
            o.dp_g,
            100.0 * gap
        );
        // Below the DP's proven lower bound would mean a modelling difference.
        assert!(
            o.pmp_g >= o.lower_g,
            "{}: PMP {} below the DP's lower bound {}",
            o.name,
            o.pmp_g,
            o.lower_g
        );
    }
    // The set exercises the binding target, not only the easy inactive case.
    assert!(active >= 10, "only {active} cycles with a binding target");
}

#[test]
fn the_status_says_whether_the_target_was_met() {
    let model = Model::new(Vehicle::builtin());
    let c = composed("hwfet*4");
    let tables = model.tables(&c).unwrap();
    let target = model.vehicle.config.battery.soc_final;
    let opts = SimOptions::default();
    // A tolerance no path of the candidate grid can meet: not `optimal`.
    let strict = PmpSettings {
        soc_tolerance: 1e-12,
        energy_tolerance_j: 0.0,
        ..PmpSettings::default()
    };
    let sol = shoot_pmp(&model, &c, &tables, &strict, &opts).unwrap();
    let residual = sol.run.metrics.soc_final - target;
    assert_eq!(sol.soc_residual.to_bits(), residual.to_bits());
    match sol.status {
        PmpStatus::Optimal => assert!((0.0..=1e-12).contains(&residual), "{residual}"),
        PmpStatus::TargetMissed { residual: r } => {
            assert_eq!(r.to_bits(), residual.to_bits());
            assert!(r > 1e-12);
            assert!(!sol.status.is_optimal());
        }
        ref other => panic!("unexpected status {}", other.as_str()),
    }
    // Out of simulations before the target is met: not `optimal` either.
    let short = PmpSettings {
        max_iterations: 4,
        ..PmpSettings::default()
    };
    let sol = shoot_pmp(&model, &c, &tables, &short, &opts).unwrap();
    assert_eq!(sol.status, PmpStatus::IterationLimit);
    assert!(!sol.status.is_optimal());
    assert!(sol.iterations <= 4);
    // The default: met within the tolerance, the run's own SoC says so.
    let sol = shoot_pmp(&model, &c, &tables, &PmpSettings::default(), &opts).unwrap();
    assert_eq!(sol.status, PmpStatus::Optimal);
    assert!((0.0..=PmpSettings::default().soc_tolerance).contains(&sol.soc_residual));
    assert_eq!(
        sol.soc_tolerance.to_bits(),
        PmpSettings::default().soc_tolerance.to_bits()
    );
    assert!(sol.switch_step.is_some(), "hwfet*4 needs the splice");
}

/// A climb of up to 10 % over half an hour at 40 km/h, then the descent: at
/// `s0 = 0` the path drains to the lower SoC limit on the climb and regenerates
/// back above the target downhill, so the final constraint looks inactive while
/// the state constraint binds on the way.
fn long_climb() -> DriveCycle {
    sampled(
        "climb 10 %",
        3999,
        |t| trapezoid(t, 40.0 / 3.6, 40.0, 3999.0),
        |t| 0.1 * (t / 600.0).sin(),
    )
}

#[test]
fn a_path_on_the_soc_limit_is_not_called_optimal() {
    let model = Model::new(Vehicle::builtin());
    let c = long_climb();
    let tables = model.tables(&c).unwrap();
    let sol = shoot_pmp(
        &model,
        &c,
        &tables,
        &PmpSettings::default(),
        &SimOptions::default(),
    )
    .unwrap();
    let soc_min = model.vehicle.config.battery.soc_min;
    let on_floor = sol
        .run
        .trajectory
        .samples
        .iter()
        .filter(|s| s.soc <= soc_min + 1e-4)
        .count();
    println!(
        "steep hills: {} with {on_floor} samples on the floor",
        sol.status.as_str()
    );
    assert!(on_floor > 0, "the test cycle must reach the floor");
    assert!(
        matches!(sol.status, PmpStatus::StateConstrained { .. }),
        "{}",
        sol.status.as_str()
    );
    assert!(!sol.status.is_optimal());
}

/// Short steep hills (±20 %, a 10 min wavelength) at 80 km/h: low trial factors
/// run out of battery on a climb. Those trials are the lower side of the
/// bracket, not the end of the shooting.
#[test]
fn a_trial_that_runs_out_of_battery_does_not_end_the_shooting() {
    let model = Model::new(Vehicle::builtin());
    let c = sampled(
        "hills±20%",
        3999,
        |t| trapezoid(t, 80.0 / 3.6, 40.0, 3999.0),
        |t| 0.2 * (t / 100.0).sin(),
    );
    let o = compare(&model, &c, "hills ±20 %");
    println!(
        "hills ±20 %: pmp {:.1} g, dp {:.1} g, {}",
        o.pmp_g,
        o.dp_g,
        o.status.as_str()
    );
    let gap = (o.pmp_g - o.dp_g) / o.dp_g;
    if o.status.is_optimal() {
        assert!(gap.abs() <= PMP_VS_DP, "{:+.2} %", 100.0 * gap);
    } else {
        assert!(
            matches!(o.status, PmpStatus::StateConstrained { .. }),
            "{}",
            o.status.as_str()
        );
    }
}
