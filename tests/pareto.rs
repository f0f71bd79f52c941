//! Fuel against battery use: zero weights are the least-fuel problem bit for
//! bit; the DP's front is monotone; the weighted optimum is no worse in its
//! own objective than any strategy's run.

use emsbench::analysis::{pareto, Objective};
use emsbench::cycle::{self, DriveCycle};
use emsbench::model::Model;
use emsbench::sim::{self, trajectory_csv, SimOptions};
use emsbench::solver::{self, DpSettings, PmpSettings};

/// The front's tolerance per SoC step of its grid (relative).
const FRONT_GRID_ERROR_PER_STEP: f64 = 5.0;
use emsbench::strategy::{self, StrategySettings};
use emsbench::vehicle::{library, BatteryWeights};

fn model(name: &str) -> Model {
    Model::new(library::entry(name).unwrap().vehicle().unwrap())
}

/// A home-made cycle: 0 → 100 km/h, a cruise with a hill, stop-and-go, repeated.
fn hilly() -> DriveCycle {
    let mut t = Vec::new();
    let (mut v, mut g) = (Vec::new(), Vec::new());
    for k in 0..=900 {
        let x = k as f64;
        t.push(x);
        let speed = match k {
            0..=100 => x * 0.28,
            101..=500 => 28.0,
            501..=560 => 28.0 - (x - 500.0) * 0.45,
            _ => (1.0 + 5.0 * (1.0 - ((x - 560.0) / 12.0).cos())).min((900.0 - x) * 0.5),
        };
        v.push(speed);
        g.push(if (200..350).contains(&k) {
            0.05
        } else if (350..450).contains(&k) {
            -0.04
        } else {
            0.0
        });
    }
    DriveCycle::new("hilly", t, v, Some(g)).unwrap()
}

fn dp_run(m: &Model, c: &DriveCycle, w: BatteryWeights, step: f64) -> sim::SimResult {
    let settings = DpSettings {
        soc_step: step,
        battery: w,
        ..DpSettings::default()
    };
    let (_, r) = solver::dp_on_cycle(m, c, &settings, &|_| {}, std::time::Instant::now()).unwrap();
    r.run.unwrap()
}

#[test]
fn zero_weights_are_the_least_fuel_problem_bit_for_bit() {
    for (car, c) in [
        ("v60-phev-like", cycle::builtin("wltc3b").unwrap()),
        ("toyota-prius-like", hilly()),
    ] {
        let m = model(car);
        let plain = dp_run(&m, &c, BatteryWeights::default(), 0.002);
        let explicit = dp_run(
            &m,
            &c,
            BatteryWeights {
                loss_g_per_kj: 0.0,
                wear_g_per_ah: 0.0,
            },
            0.002,
        );
        assert_eq!(
            trajectory_csv(&plain.trajectory),
            trajectory_csv(&explicit.trajectory)
        );
        // ecms-battery with zero weights is ecms-blended, step for step.
        let mut zero = StrategySettings::default();
        zero.ecms.battery_loss_g_per_kj = 0.0;
        zero.ecms.battery_wear_g_per_ah = 0.0;
        let run = |name: &str, st: &StrategySettings| {
            let mut s = strategy::build(name, st, None).unwrap();
            sim::simulate(&m, &c, s.as_mut(), &SimOptions::default()).unwrap()
        };
        let (a, b) = (run("ecms-battery", &zero), run("ecms-blended", &zero));
        assert_eq!(
            trajectory_csv(&a.trajectory),
            trajectory_csv(&b.trajectory),
            "{car}"
        );
        // The PMP's Hamiltonian likewise.
        let tables = m.tables(&c).unwrap();
        let p0 = solver::shoot_pmp(
            &m,
            &c,
            &tables,
            &PmpSettings::default(),
            &SimOptions::default(),
        )
        .unwrap();
        let p1 = solver::shoot_pmp(
            &m,
            &c,
            &tables,
            &PmpSettings {
                battery: BatteryWeights::default(),
                ..PmpSettings::default()
            },
            &SimOptions::default(),
        )
        .unwrap();
        assert_eq!(p0.s0.to_bits(), p1.s0.to_bits());
        assert_eq!(
            trajectory_csv(&p0.run.trajectory),
            trajectory_csv(&p1.run.trajectory)
        );
    }
}

#[test]
fn the_front_is_monotone_and_the_weighted_optimum_beats_every_strategy_in_its_objective() {
    let step = 0.002;
    for (car, c, objective) in [
        (
            "v60-phev-like",
            cycle::resolve("udds*3").unwrap(),
            Objective::Loss,
        ),
        ("toyota-prius-like", hilly(), Objective::Loss),
        (
            "bmw-330e-like",
            cycle::resolve("wltc3b*2").unwrap(),
            Objective::Wear,
        ),
    ] {
        let m = model(car);
        let tables = m.tables(&c).unwrap();
        let weights = objective.default_weights();
        let strategies: Vec<String> = ["ecms-blended", "ecms-battery", "rule-cdcs", "aecms"]
            .map(String::from)
            .to_vec();
        let dp = DpSettings {
            soc_step: step,
            ..DpSettings::default()
        };
        let p = pareto(
            &m,
            &c,
            &tables,
            objective,
            &weights,
            &strategies,
            &StrategySettings::default(),
            &dp,
        )
        .unwrap();
        assert_eq!(p.front.len(), weights.len());
        // The weighted DP has no proven bound (it minimises another objective):
        // the front's order holds to its grid's error, measured below 4 SoC
        // steps' worth (relative) on the built-in car.
        let tol = FRONT_GRID_ERROR_PER_STEP * step;
        let measure = |f: &emsbench::analysis::pareto::FrontPoint| match objective {
            Objective::Loss => f.battery_loss_kj,
            Objective::Wear => f.ah_throughput,
        };
        for w in p.front.windows(2) {
            // More weight: no more battery use, no less fuel (within the grid's tolerance).
            assert!(
                measure(&w[1]) <= measure(&w[0]) * (1.0 + tol) + 1e-9,
                "{car}: {:?} → {:?}",
                w[0],
                w[1]
            );
            assert!(
                w[1].fuel_corrected_g >= w[0].fuel_corrected_g * (1.0 - tol) - 1e-9,
                "{car}: {:?} → {:?}",
                w[0],
                w[1]
            );
        }
        let (first, last) = (&p.front[0], p.front.last().unwrap());
        assert!(
            measure(last) < measure(first),
            "{car}: the weights change nothing: {:?}",
            p.front
        );
        // The weighted optimum against every strategy, in its own objective.
        for q in &p.front {
            let objective_of = |fuel: f64, b: f64| fuel + q.weight * b;
            let front_value = objective_of(q.fuel_corrected_g, measure(q));
            for s in &p.strategies {
                let (Some(f), Some(l), Some(ah)) =
                    (s.fuel_corrected_g, s.battery_loss_kj, s.ah_throughput)
                else {
                    continue;
                };
                let b = match objective {
                    Objective::Loss => l,
                    Objective::Wear => ah,
                };
                assert!(
                    front_value <= objective_of(f, b) * (1.0 + tol) + 1e-6,
                    "{car} w={}: DP {front_value} > {} {}",
                    q.weight,
                    s.strategy,
                    objective_of(f, b)
                );
            }
        }
        // Every strategy lies on or above the front in fuel at its battery use.
        for s in &p.strategies {
            if let Some(g) = s.fuel_above_front_g {
                assert!(g >= -tol * first.fuel_corrected_g - 1e-6, "{car}: {s:?}");
            }
        }
    }
}

#[test]
fn bad_weights_are_refused() {
    let m = model("toyota-prius-like");
    let c = cycle::builtin("udds").unwrap();
    let tables = m.tables(&c).unwrap();
    let dp = DpSettings::default();
    for bad in [vec![-0.1], vec![f64::NAN], vec![]] {
        let e = pareto(
            &m,
            &c,
            &tables,
            Objective::Loss,
            &bad,
            &[],
            &StrategySettings::default(),
            &dp,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("weight"), "{e}");
    }
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_emsbench"))
        .args(["dp", "--cycle", "udds", "--loss-weight", "-1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("loss weight must be a finite number ≥ 0")
    );
}

#[test]
fn the_loss_decomposition_adds_up_to_the_runs_totals() {
    use emsbench::analysis::losses;
    for (car, c) in [
        ("v60-phev-like", cycle::resolve("trip2").unwrap()),
        ("toyota-prius-like", hilly()),
        ("bmw-i3-rex-like", cycle::resolve("us06*2").unwrap()),
    ] {
        let m = model(car);
        for name in ["rule-cdcs", "ecms-blended", "ecms-battery"] {
            let mut s = strategy::build(name, &StrategySettings::default(), None).unwrap();
            let run = sim::simulate(&m, &c, s.as_mut(), &SimOptions::default()).unwrap();
            let split = losses::split(&run.trajectory);
            let (loss, ah) = split.totals();
            assert!(
                (loss - run.metrics.battery_loss_kj).abs() <= 1e-9 * loss.max(1.0),
                "{car} {name}"
            );
            assert!(
                (ah - run.metrics.ah_throughput).abs() <= 1e-9 * ah.max(1.0),
                "{car} {name}"
            );
            let time: f64 = split.time_s.iter().sum();
            assert!((time - c.duration_s()).abs() < 1e-6, "{car} {name}");
            // Regeneration only while braking and charging; electric modes discharge.
            for k in 0..run.trajectory.points.len() {
                let mode = losses::mode_of(&run.trajectory, k);
                let sample = &run.trajectory.samples[k];
                match mode {
                    losses::Mode::Regeneration => assert!(sample.battery_w < 0.0),
                    losses::Mode::ElectricBelow100 | losses::Mode::ElectricAbove100 => {
                        assert!(!sample.engine_on && sample.battery_w >= 0.0)
                    }
                    losses::Mode::Assist => assert!(sample.engine_on && sample.battery_w >= 0.0),
                    losses::Mode::EngineCharging => {
                        assert!(sample.engine_on && sample.battery_w < 0.0)
                    }
                    losses::Mode::Other => assert!(!sample.engine_on),
                }
            }
        }
    }
}

/// `pareto --tolerance`: the least-fuel point is certified (refined until its
/// bracket is within the tolerance, every strategy at or above its bound); a
/// weighted point says why it has no bound instead of a figure.
#[test]
fn the_least_fuel_point_is_certified_and_a_weighted_point_says_it_has_no_bound() {
    let m = model("bmw-330e-like");
    let c = cycle::resolve("artemis-motorway150").unwrap();
    let tables = m.tables(&c).unwrap();
    let t = emsbench::solver::Tolerance { pct: 0.3, g: 2.0 };
    let dp = DpSettings {
        tolerance: Some(t),
        ..DpSettings::default()
    };
    let strategies = ["pmp", "ecms-blended"].map(String::from).to_vec();
    let p = pareto(
        &m,
        &c,
        &tables,
        Objective::Loss,
        &[0.0, 0.5],
        &strategies,
        &StrategySettings::default(),
        &dp,
    )
    .unwrap();
    let (least, weighted) = (&p.front[0], &p.front[1]);
    let l = least.lower_bound_g.expect("a bound at w = 0");
    let b = least.bracket_g.unwrap();
    // At the default grid this case's bracket is 4.1 g (5.4 %): the tolerance
    // takes refinement.
    assert!(least.refinements >= 1, "{least:?}");
    assert!(least.soc_step < DpSettings::default().soc_step, "{least:?}");
    assert!(
        least.certified && b >= 0.0 && b <= t.allowed_g(l),
        "{least:?}"
    );
    assert!(weighted.lower_bound_g.is_none() && !weighted.certified);
    assert!(
        weighted
            .lower_bound_note
            .as_deref()
            .is_some_and(|n| n.contains("weights")),
        "{weighted:?}"
    );
    for s in &p.strategies {
        let f = s.fuel_corrected_g.unwrap();
        assert!(f >= l, "{}: {f} g below the bound {l} g", s.strategy);
    }
}
