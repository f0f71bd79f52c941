//! The layouts beyond the built-in car (issue 17): the library's P2 plug-in, series
//! range extender and charge-sustaining P2 hybrid. On each: the factors in its
//! file are its own, the DP is below every causal strategy (within the grid
//! tolerance) on bundled and home-made cycles, the PMP lands within 1 % of the DP
//! where the target binds, the P2's free gear choice is never worse than its shift
//! schedule; bad vehicle files are refused with file, line and field.

mod common;
mod reference;

use common::fails_with;
use emsbench::analysis::{vehicle_factors, FactorSource};
use emsbench::cycle::{self, DriveCycle};
use emsbench::model::Model;
use emsbench::sim::{simulate_tables, SimOptions};
use emsbench::solver::{
    shoot_pmp, solve_dp, DpSettings, DpStatus, PmpSettings, PmpStatus, Problem,
};
use emsbench::strategy::{self, StrategySettings};
use emsbench::vehicle::{library, Vehicle, VehicleConfig};

/// The DP's SoC spacing: the command line's default.
const STEP: f64 = 0.001;
/// PMP within this of the DP where the target binds.
const PMP_VS_DP: f64 = 0.01;
/// Factors in a library file against their derivation (they are rounded to 3
/// decimals).
const FACTOR_TOL: f64 = 2e-3;

fn lib(name: &str) -> Vehicle {
    library::entry(name).unwrap().vehicle().unwrap()
}

/// 100 km/h for `s` seconds after a 30 s ramp, back to rest at the end.
fn cruise(s: usize) -> DriveCycle {
    let t: Vec<f64> = (0..=s).map(|k| k as f64).collect();
    let v = t
        .iter()
        .map(|&t| 100.0 / 3.6 * (t / 30.0).min(1.0).min((s as f64 - t) / 30.0).max(0.0))
        .collect();
    DriveCycle::new("cruise100", t, v, None).unwrap()
}

/// 60 km/h over ±5 % hills of 3 km wavelength.
fn hills(s: usize) -> DriveCycle {
    let t: Vec<f64> = (0..=s).map(|k| k as f64).collect();
    let v0 = 60.0 / 3.6;
    let v = t
        .iter()
        .map(|&t| v0 * (t / 20.0).min(1.0).min((s as f64 - t) / 20.0).max(0.0))
        .collect();
    let g = t
        .iter()
        .map(|&t| 0.05 * (2.0 * std::f64::consts::PI * v0 * t / 3000.0).sin())
        .collect();
    DriveCycle::new("hills60", t, v, Some(g)).unwrap()
}

#[test]
fn library_factors_are_each_vehicles_own() {
    for e in &library::LIBRARY[1..] {
        let mut cfg = e.config().unwrap();
        let written = cfg.factors.take().expect("library files carry [factors]");
        let model = Model::new(Vehicle::from_config(cfg).unwrap());
        let (f, source) = vehicle_factors(&model, &Default::default()).unwrap();
        let sustaining = matches!(source, FactorSource::DpCostate { .. });
        println!(
            "{}: derived s_dis {:.4} s_chg {:.4} s_sustain {:.4} ({}) vs file {:?}",
            e.name,
            f.s_dis,
            f.s_chg,
            f.s_sustain,
            if sustaining { "DP" } else { "sweep" },
            written
        );
        for (a, b) in [
            (f.s_dis, written.s_dis),
            (f.s_chg, written.s_chg),
            (f.s_sustain, written.s_sustain),
        ] {
            assert!((a - b).abs() < FACTOR_TOL, "{}: {a} vs {b}", e.name);
        }
        assert_eq!(
            sustaining,
            !library::entry(e.name)
                .unwrap()
                .vehicle()
                .unwrap()
                .config
                .battery
                .soc_final
                .lt(&e.config().unwrap().battery.soc_init),
            "{}: a charge-sustaining problem takes the DP's s",
            e.name
        );
    }
}

struct Row {
    label: String,
    dp_g: f64,
    /// The DP's proven lower bound on the optimum.
    lower_g: f64,
    strategies: Vec<(String, f64)>,
    pmp: Option<(f64, PmpStatus)>,
    dp_soc_n: f64,
}

fn score(v: &Vehicle, c: &DriveCycle, label: &str) -> Row {
    let model = Model::new(v.clone());
    let tables = model.tables(c).unwrap();
    let dp = reference::certified_dp(&model, c, &tables, STEP, label);
    let settings = StrategySettings::default();
    let strategies = ["rule-cdcs", "ecms-blended", "ecms-cdcs", "aecms"]
        .iter()
        .map(|name| {
            let mut s = strategy::build(name, &settings, None).unwrap();
            let run = simulate_tables(
                &model,
                c,
                &tables,
                s.as_mut(),
                &SimOptions::default(),
                std::time::Instant::now(),
            )
            .unwrap();
            (name.to_string(), run.metrics.fuel_corrected_g)
        })
        .collect();
    let pmp = shoot_pmp(
        &model,
        c,
        &tables,
        &PmpSettings::default(),
        &SimOptions::default(),
    )
    .ok()
    .map(|r| (r.run.metrics.fuel_corrected_g, r.status));
    Row {
        label: label.to_string(),
        dp_g: dp.fuel_g,
        lower_g: dp
            .certificate
            .as_ref()
            .and_then(|c| c.lower_bound_g())
            .unwrap_or_else(|| panic!("{label}: no lower bound")),
        strategies,
        pmp,
        dp_soc_n: *dp.soc.last().unwrap(),
    }
}

#[test]
fn dp_is_below_every_strategy_on_every_layout() {
    let cases: Vec<(&str, DriveCycle)> = vec![
        ("bmw-330e-like", cycle::resolve("wltc3b*3").unwrap()),
        ("bmw-330e-like", cycle::resolve("us06*4").unwrap()),
        ("bmw-330e-like", cruise(3600)),
        ("bmw-i3-rex-like", cycle::resolve("wltc3b*6").unwrap()),
        ("bmw-i3-rex-like", cycle::resolve("hwfet*10").unwrap()),
        (
            "hyundai-sonata-hybrid-like",
            cycle::resolve("udds").unwrap(),
        ),
        (
            "hyundai-sonata-hybrid-like",
            cycle::resolve("hwfet").unwrap(),
        ),
        (
            "hyundai-sonata-hybrid-like",
            cycle::resolve("us06").unwrap(),
        ),
        ("hyundai-sonata-hybrid-like", hills(1800)),
        ("hyundai-sonata-hybrid-like", cruise(1800)),
        ("toyota-prius-like", cycle::resolve("udds").unwrap()),
        ("toyota-prius-like", cycle::resolve("hwfet").unwrap()),
        (
            "toyota-prius-like",
            cycle::resolve("artemis-motorway150").unwrap(),
        ),
        ("toyota-prius-like", hills(1800)),
        ("toyota-prius-like", cruise(1800)),
        ("toyota-prius-fastsim", cycle::resolve("udds").unwrap()),
        ("toyota-prius-fastsim", cycle::resolve("wltc3b").unwrap()),
        ("hyundai-sonata-fastsim", cycle::resolve("udds").unwrap()),
    ];
    let rows: Vec<Row> = std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .iter()
            .map(|(name, c)| {
                scope.spawn(move || score(&lib(name), c, &format!("{name} {}", c.name())))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    println!("| case | DP g | DP SoC_N | PMP | rule-cdcs | ecms-blended | ecms-cdcs | aecms |");
    for r in &rows {
        let pmp = r
            .pmp
            .as_ref()
            .map_or("—".into(), |(g, s)| format!("{g:.1} ({})", s.as_str()));
        let s: Vec<String> = r
            .strategies
            .iter()
            .map(|(_, g)| format!("{g:.1}"))
            .collect();
        println!(
            "| {} | {:.1} | {:.4} | {} | {} |",
            r.label,
            r.dp_g,
            r.dp_soc_n,
            pmp,
            s.join(" | ")
        );
    }
    for r in &rows {
        for (name, g) in &r.strategies {
            assert!(
                r.lower_g <= *g,
                "{}: {name} {g} below the DP's proven lower bound {}",
                r.label,
                r.lower_g
            );
        }
        // The PMP: within 1 % of the DP where it says optimal and the target
        // binds (the DP burns fuel), and never below the DP's lower bound.
        if let Some((g, status)) = &r.pmp {
            let g = *g;
            if *status == PmpStatus::Optimal && r.dp_g > 1.0 {
                assert!(
                    (g - r.dp_g).abs() <= PMP_VS_DP * r.dp_g,
                    "{}: PMP {g} vs DP {}",
                    r.label,
                    r.dp_g
                );
            }
            if status.is_optimal() {
                assert!(
                    g >= r.lower_g,
                    "{}: PMP {g} below the DP's lower bound {}",
                    r.label,
                    r.lower_g
                );
            }
        }
    }
}

#[test]
fn the_p2_free_gear_is_never_worse_than_its_schedule() {
    // WLTC 3b: beyond the plug-in's electric range three times over, and once
    // on the charge-sustaining hybrid.
    for (name, spec) in [
        ("bmw-330e-like", "wltc3b*3"),
        ("hyundai-sonata-hybrid-like", "wltc3b"),
    ] {
        let free = lib(name);
        let mut cfg = free.config.clone();
        cfg.control.gear_choice = Some(emsbench::powertrain::p2::GearChoice::Schedule);
        let scheduled = Vehicle::from_config(cfg).unwrap();
        let c = cycle::resolve(spec).unwrap();
        let dp = |v: &Vehicle| {
            let model = Model::new(v.clone());
            let p = Problem::build(&model, &c, STEP).unwrap();
            let sol = solve_dp(&p, &DpSettings::default(), &|_| {}).unwrap();
            assert_eq!(sol.status, DpStatus::Optimal);
            sol.fuel_g
        };
        let (a, b) = (dp(&free), dp(&scheduled));
        println!(
            "{name} {spec}: free gear {a:.2} g, shift schedule {b:.2} g ({:+.2} %)",
            100.0 * (a - b) / b
        );
        assert!(
            a < b,
            "{name}: the free gear choice finds nothing better on {spec}"
        );
    }
}

#[test]
fn a_vehicle_of_each_layout_with_its_sections_reads_and_round_trips() {
    for e in &library::LIBRARY {
        let cfg = e.config().unwrap();
        let again = VehicleConfig::from_toml(&cfg.to_toml(), "round-trip").unwrap();
        assert_eq!(cfg, again, "{}", e.name);
    }
}

/// A library file edited by `edit`, written to a temporary file.
fn edited(name: &str, tag: &str, edit: impl Fn(&str) -> String) -> std::path::PathBuf {
    let text = edit(library::entry(name).unwrap().toml);
    let path = std::env::temp_dir().join(format!("emsbench-{tag}-{}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn bad_vehicle_files_name_file_line_and_field() {
    let cases: Vec<(std::path::PathBuf, &str)> = vec![
        (
            edited("bmw-330e-like", "nogears", |s| {
                s.replace(
                    "ratios = [4.714, 3.143, 2.106, 1.667, 1.285, 1.000, 0.839, 0.667]",
                    "ratios = []",
                )
            }),
            "invalid `gearbox.ratios`: needs at least one gear",
        ),
        (
            edited("bmw-330e-like", "noclutch", |s| {
                let (a, b) = (s.find("[clutch]").unwrap(), s.find("[battery]").unwrap());
                format!("{}{}", &s[..a], &s[b..])
            }),
            "a p2 vehicle needs the section [clutch]",
        ),
        (
            edited("bmw-i3-rex-like", "bigset", |s| {
                s.replace("max_power_kw = 22.0", "max_power_kw = 40.0")
            }),
            "above the engine's peak power",
        ),
        (
            edited("bmw-330e-like", "isg", |s| {
                let isg = &library::LIBRARY[0].toml;
                let (a, b) = (isg.find("[isg]").unwrap(), isg.find("[battery]").unwrap());
                s.replace("[clutch]", &format!("{}[clutch]", &isg[a..b]))
            }),
            "the section [isg] belongs to a through-the-road vehicle",
        ),
        (
            edited("bmw-330e-like", "kind", |s| {
                s.replace("kind = \"p2\"", "kind = \"p3\"")
            }),
            "unknown variant `p3`",
        ),
        (
            edited("hyundai-sonata-hybrid-like", "share", |s| {
                s.replace("driven_axle_brake_share = 0.59", "rear_brake_share = 0.59")
            }),
            "belongs to a through-the-road vehicle",
        ),
    ];
    for (path, expected) in &cases {
        let p = path.to_str().unwrap();
        let msg = fails_with(&["dp", "--cycle", "nedc", "--vehicle", p], expected);
        assert!(msg.contains(p), "{msg}");
        if !msg.contains("needs the section") {
            // A value or section error names its line.
            let after = &msg[msg.find(p).unwrap() + p.len()..];
            assert!(after.starts_with(':'), "no line in {msg}");
        }
        std::fs::remove_file(path).ok();
    }
    fails_with(
        &["dp", "--cycle", "nedc", "--vehicle", "no-such-car"],
        "neither a file nor a library vehicle",
    );
    fails_with(&["vehicle", "--kind", "p3"], "unknown --kind `p3`");
}

#[test]
fn the_dominance_pruning_is_exact_on_the_power_split() {
    for (name, spec) in [
        ("toyota-prius-like", "udds"),
        ("toyota-prius-fastsim", "udds"),
    ] {
        let model = Model::new(lib(name));
        let c = cycle::resolve(spec).unwrap();
        let p = Problem::build(&model, &c, STEP).unwrap();
        let all: usize = p.steps.iter().map(|s| s.fuel_g.len()).sum();
        let kept: usize = p.steps.iter().map(|s| s.pareto.fuel_g.len()).sum();
        let solve = |prune: bool| {
            solve_dp(
                &p,
                &DpSettings {
                    prune,
                    ..DpSettings::default()
                },
                &|_| {},
            )
            .unwrap()
        };
        let (pruned, full) = (solve(true), solve(false));
        println!(
            "{name} {spec}: {:.1} candidates per step, {:.1} on the staircase: pruning removes {:.1} %; DP {:.3} g either way",
            all as f64 / p.steps.len() as f64,
            kept as f64 / p.steps.len() as f64,
            100.0 * (1.0 - kept as f64 / all as f64),
            pruned.fuel_g
        );
        assert_eq!(pruned.fuel_g.to_bits(), full.fuel_g.to_bits(), "{name}");
        assert_eq!(pruned.soc, full.soc, "{name}");
        assert!(kept < all);
    }
}
