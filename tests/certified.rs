//! The certified DP on problems nobody here chose (issue 28's "must show"):
//! generated cycles, five library cars with batteries from 0.5× to 2× their
//! own, started near their SoC target so that the target binds. On every one:
//! the proven lower bound is below the DP's path and below every strategy's
//! corrected fuel (PMP's included where it ends optimal), and the bracket
//! narrows as the grid refines.

use emsbench::cycle::DriveCycle;
use emsbench::model::Model;
use emsbench::sim::{simulate_tables, SimOptions};
use emsbench::solver::{shoot_pmp, solve_certified, DpSettings, DpStatus, PmpSettings, Problem};
use emsbench::strategy::{build, StrategySettings};
use emsbench::vehicle::{library, Vehicle};
use rayon::prelude::*;

/// Problems generated (each a cycle × car × battery size).
const PROBLEMS: u64 = 36;
/// The coarse and the fine grid whose brackets are compared.
const COARSE: f64 = 0.004;
const FINE: f64 = 0.001;
/// How much wider the fine grid's bracket may come out than the coarse one's,
/// relative to the bound: a finer uniform grid is not always a better path
/// (measured: the Sonata at 0.67× on gen29, +0.04 g at 0.001 against 0.004),
/// and the bound's search starts from each DP's co-state.
const SHRINK_SLACK: f64 = 0.002;

/// A small deterministic generator (xorshift64*), so that every run draws the
/// same problems.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// Micro-trips at 1 Hz: accelerate to a cruise speed, hold it, brake to a stop,
/// wait; 5 to 9 of them.
fn cycle(seed: u64) -> DriveCycle {
    let mut r = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let mut v = vec![0.0f64];
    for _ in 0..(5 + (r.next() * 5.0) as usize) {
        let top = r.range(6.0, 30.0);
        let (acc, dec) = (r.range(0.4, 1.6), r.range(0.5, 1.3));
        while v.last().unwrap() + acc < top {
            v.push(v.last().unwrap() + acc);
        }
        for _ in 0..(r.range(10.0, 90.0) as usize) {
            // A little speed noise while cruising.
            v.push((top + r.range(-0.3, 0.3)).max(0.0));
        }
        while *v.last().unwrap() > dec {
            v.push(v.last().unwrap() - dec);
        }
        let stop = r.range(3.0, 25.0) as usize;
        v.resize(v.len() + stop, 0.0);
    }
    let t = (0..v.len()).map(|i| i as f64).collect();
    DriveCycle::new(format!("gen{seed}"), t, v, None).unwrap()
}

const CARS: [&str; 5] = [
    "v60-phev-like",
    "toyota-prius-like",
    "bmw-330e-like",
    "bmw-i3-rex-like",
    "hyundai-sonata-hybrid-like",
];

struct Outcome {
    label: String,
    fuel: [f64; 2],
    lower: [f64; 2],
    least_other: (String, f64),
}

fn solve(model: &Model, c: &DriveCycle, step: f64) -> (f64, f64) {
    let tables = model.tables(c).unwrap();
    let p = Problem::from_tables(model, c, &tables, step);
    let settings = DpSettings {
        soc_step: step,
        ..DpSettings::default()
    };
    let sol = solve_certified(&p, &settings, None, &|_| {}).unwrap();
    assert_eq!(sol.status, DpStatus::Optimal, "{}", c.name());
    let lower = sol.certificate.as_ref().and_then(|c| c.lower_bound_g());
    (sol.fuel_g, lower.expect("a lower bound"))
}

fn problem(seed: u64) -> Option<Outcome> {
    let mut r = Rng(seed ^ 0xD1B5_4A32_D192_ED03);
    let name = CARS[(seed as usize) % CARS.len()];
    let mut cfg = library::entry(name).unwrap().config().unwrap();
    let scale = r.range(0.5, 2.0);
    cfg.battery.capacity_ah *= scale;
    // Near the target, so that the final constraint binds (a plug-in started
    // full drives these short cycles on electricity alone).
    cfg.battery.soc_init = (cfg.battery.soc_final + r.range(0.0, 0.04)).min(cfg.battery.soc_max);
    let model = Model::new(Vehicle::from_config(cfg).unwrap());
    let c = cycle(seed);
    // A generated cycle the car cannot follow is not a problem of the solver.
    let tables = model.tables(&c).ok()?;
    let (coarse, fine) = (solve(&model, &c, COARSE), solve(&model, &c, FINE));
    let opts = SimOptions::default();
    let settings = StrategySettings::default();
    let mut others: Vec<(String, f64)> = ["rule-cdcs", "ecms-cdcs", "ecms-blended", "aecms"]
        .iter()
        .filter_map(|s| {
            let mut strat = build(s, &settings, None).ok()?;
            let run = simulate_tables(
                &model,
                &c,
                &tables,
                strat.as_mut(),
                &opts,
                std::time::Instant::now(),
            )
            .ok()?;
            Some((s.to_string(), run.metrics.fuel_corrected_g))
        })
        .collect();
    if let Ok(pmp) = shoot_pmp(&model, &c, &tables, &PmpSettings::default(), &opts) {
        if pmp.status.is_optimal() {
            others.push(("pmp".into(), pmp.run.metrics.fuel_corrected_g));
        }
    }
    let least_other = others
        .into_iter()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("a strategy ran");
    Some(Outcome {
        label: format!("{} {name} ×{scale:.2} ({} s)", c.name(), c.steps()),
        fuel: [coarse.0, fine.0],
        lower: [coarse.1, fine.1],
        least_other,
    })
}

#[test]
fn the_lower_bound_holds_on_generated_problems_and_the_bracket_narrows() {
    let outcomes: Vec<Outcome> = (0..PROBLEMS).into_par_iter().filter_map(problem).collect();
    println!(
        "| problem | DP {COARSE} g | L g | bracket g | DP {FINE} g | L g | bracket g | least strategy |"
    );
    for o in &outcomes {
        println!(
            "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {} {:.2} |",
            o.label,
            o.fuel[0],
            o.lower[0],
            o.fuel[0] - o.lower[0],
            o.fuel[1],
            o.lower[1],
            o.fuel[1] - o.lower[1],
            o.least_other.0,
            o.least_other.1
        );
    }
    assert!(
        outcomes.len() >= 30,
        "only {} problems solved",
        outcomes.len()
    );
    for o in &outcomes {
        for k in 0..2 {
            assert!(
                o.lower[k] <= o.fuel[k],
                "{}: L {} above the path {}",
                o.label,
                o.lower[k],
                o.fuel[k]
            );
            assert!(
                o.lower[k] <= o.least_other.1,
                "{}: {} {} below the lower bound {}",
                o.label,
                o.least_other.0,
                o.least_other.1,
                o.lower[k]
            );
        }
        // Both bounds hold for the one problem (each solve's search starts
        // from its own DP's co-state, and without a tolerance stops after two
        // prices): the better one brackets both paths.
        let l = o.lower[0].max(o.lower[1]);
        let (b0, b1) = (o.fuel[0] - l, o.fuel[1] - l);
        assert!(
            b1 <= b0 + SHRINK_SLACK * l.abs(),
            "{}: bracket {b0} → {b1}",
            o.label
        );
    }
    let total = |k: usize| {
        outcomes
            .iter()
            .map(|o| o.fuel[k] - o.lower[0].max(o.lower[1]))
            .sum::<f64>()
    };
    assert!(total(1) < total(0), "{} → {}", total(0), total(1));
}
