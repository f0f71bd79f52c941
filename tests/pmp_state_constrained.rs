//! The state-constrained PMP (issue 29) on problems nobody here chose:
//! generated cycles (the Markov generator fitted on UDDS and HWFET, on
//! rolling hills), two Prius layouts and the Sonata, their batteries at 30 % and
//! 60 % of their capacity, on climbs that empty them. Where the battery meets its SoC window the shooting
//! cuts the cycle into arcs, each with its own co-state. On every problem the
//! PMP is `optimal` within 0.5 % of the DP (or inside the DP's bracket), or
//! says honestly that it is not; never below the DP's proven lower bound.

use emsbench::cycle::{self, DriveCycle};
use emsbench::model::Model;
use emsbench::sim::SimOptions;
use emsbench::solver::{shoot_pmp, PmpSettings};
use emsbench::vehicle::{library, Vehicle};

mod reference;

/// The DP's SoC spacing: the command line's default.
const STEP: f64 = 0.001;
/// An `optimal` PMP within this of the DP (the goal).
const PMP_VS_DP: f64 = 0.005;
/// Rounding of the fuel comparison with the DP's lower bound \[g\].
const BOUND_TOL_G: f64 = 1e-6;

/// A library car with its battery's capacity scaled by `factor`.
fn car(name: &str, factor: f64) -> Model {
    let mut cfg = library::entry(name).unwrap().config().unwrap();
    cfg.battery.capacity_ah *= factor;
    Model::new(Vehicle::from_config(cfg).unwrap())
}

/// A generated cycle of `minutes` over hills of `grade` (a 12 km wavelength
/// in distance: climbs long enough to empty a small battery).
fn hilly_synth(seed: u64, minutes: f64, grade: f64) -> DriveCycle {
    let c = cycle::synth::generate(&["udds".into(), "hwfet".into()], seed, minutes).unwrap();
    let mut x = 0.0;
    let g: Vec<f64> = c
        .speed_mps()
        .iter()
        .map(|v| {
            x += v;
            grade * (2.0 * std::f64::consts::PI * x / 12_000.0).sin()
        })
        .collect();
    DriveCycle::new(
        format!("{}-hills{}", c.name(), grade),
        c.time_s().to_vec(),
        c.speed_mps().to_vec(),
        Some(g),
    )
    .unwrap()
}

struct Row {
    label: String,
    dp_g: f64,
    lower_g: f64,
    pmp_g: f64,
    status: &'static str,
    optimal: bool,
    arcs: usize,
    solve_s: f64,
}

fn solve(model: &Model, c: &DriveCycle, label: String) -> Row {
    let tables = model.tables(c).unwrap();
    let dp = reference::certified_dp(model, c, &tables, STEP, &label);
    let lower_g = reference::lower_bound_g(&dp, &label);
    let pmp = shoot_pmp(
        model,
        c,
        &tables,
        &PmpSettings::default(),
        &SimOptions::default(),
    )
    .unwrap();
    Row {
        label,
        dp_g: dp.fuel_g,
        lower_g,
        pmp_g: pmp.run.metrics.fuel_corrected_g,
        status: pmp.status.as_str(),
        optimal: pmp.status.is_optimal(),
        arcs: pmp.arcs.len(),
        solve_s: pmp.solve_s,
    }
}

#[test]
fn the_state_constrained_pmp_meets_the_dp_where_the_window_binds() {
    let mut cases: Vec<(Model, DriveCycle, String)> = Vec::new();
    for (name, factor) in [
        ("toyota-prius-like", 0.3),
        ("toyota-prius-like", 0.6),
        ("toyota-prius-fastsim", 0.3),
        ("toyota-prius-fastsim", 0.6),
        ("hyundai-sonata-hybrid-like", 0.3),
        ("hyundai-sonata-hybrid-like", 0.6),
    ] {
        for (seed, grade) in [(1, 0.03), (2, 0.04), (3, 0.05), (4, 0.06)] {
            let c = hilly_synth(seed, 30.0, grade);
            let label = format!("{name} ×{factor} {}", c.name());
            cases.push((car(name, factor), c, label));
        }
    }
    let rows: Vec<Row> = std::thread::scope(|scope| {
        let per = cases.len().div_ceil(2);
        let handles: Vec<_> = cases
            .chunks(per)
            .map(|chunk| {
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|(m, c, l)| solve(m, c, l.clone()))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    println!("| problem | DP g | DP lower g | PMP g | gap | status | arcs | PMP s |");
    println!("|---|---|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {:.2} | {:.2} | {:.2} | {:+.3} % | {} | {} | {:.2} |",
            r.label,
            r.dp_g,
            r.lower_g,
            r.pmp_g,
            100.0 * (r.pmp_g - r.dp_g) / r.dp_g,
            r.status,
            r.arcs,
            r.solve_s
        );
    }
    for r in &rows {
        // No strategy is below the optimum: a PMP below the DP's proven lower
        // bound would be a modelling difference.
        assert!(
            r.pmp_g >= r.lower_g - BOUND_TOL_G,
            "{}: PMP {} g below the DP's lower bound {} g",
            r.label,
            r.pmp_g,
            r.lower_g
        );
        if r.optimal {
            let gap = (r.pmp_g - r.dp_g) / r.dp_g;
            assert!(
                gap <= PMP_VS_DP,
                "{}: `optimal` PMP {:.2} g is {:+.2} % above the DP's {:.2} g",
                r.label,
                r.pmp_g,
                100.0 * gap,
                r.dp_g
            );
        }
    }
    // The set exercises the state constraint (many problems need arcs) and
    // the arcs solve a good share of them; the others say so. Measured
    // (2026-12-22): 14 of 24 with arcs, 17 optimal, each within 0.07 % of
    // the DP; 5 `state_constrained` (boundary arcs, +0.01 … +1.4 %), 2
    // `target_missed` (+5.4 %, +8.3 %).
    let with_arcs = rows.iter().filter(|r| r.arcs > 0).count();
    let optimal = rows.iter().filter(|r| r.optimal).count();
    println!(
        "{with_arcs} of {} problems solved with arcs; {optimal} optimal",
        rows.len()
    );
    assert!(
        with_arcs >= 8,
        "only {with_arcs} problems where the window binds"
    );
    assert!(
        2 * optimal >= rows.len(),
        "only {optimal} of {} optimal",
        rows.len()
    );
}
