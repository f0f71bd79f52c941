//! The library's cars against their published figures: the README's table
//! under "Against published figures", computed.
//!
//! Each figure is measured on the model the way its test procedure measures the
//! car (`emsbench::analysis::label`):
//!
//! - **NEDC electric range**: the distance on repeated NEDC until SoC reaches
//!   the target under least-fuel control (`analysis::electric_range`).
//! - **NEDC weighted fuel (R101)**: `(De·C1 + 25 km·C2)/(De + 25 km)`, with `C1`
//!   one NEDC from full charge, `C2` one NEDC charge-sustaining (started at the
//!   target SoC) and `De` the model's NEDC electric range.
//! - **EPA electric range**: 0.7 × the range on repeated UDDS.
//! - **EPA (gasoline-only) combined**: the derived 5-cycle equations (2008
//!   coefficients) on charge-sustaining UDDS and HWFET, 55 % city, 45 % highway.
//!
//! "baseline" is the layout's rule-based controller (`rule-cdcs`), standing in
//! for the maker's; "DP" the optimum on the same model. Fuel is the corrected
//! fuel (a final SoC below the target is charged at the vehicle's `s_dis`).
//!
//! ```sh
//! cargo run --release --example library_figures             # the README's table (0.1 % DP grid)
//! cargo run --release --example library_figures -- --quick  # a 1 % DP grid: the same table, coarser (CI)
//! ```

use std::sync::atomic::AtomicBool;

use emsbench::analysis::{electric_range, label, library::RANGE_REPEATS};
use emsbench::model::Model;
use emsbench::run::{self, Registry, RunOutput, RunSpec};
use emsbench::strategy::StrategySettings;
use emsbench::vehicle::{library, Vehicle};

/// A figure as a test procedure defines it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Figure {
    NedcRange,
    NedcWeighted,
    EpaRange,
    EpaGasolineOnly,
    EpaCombined,
}

impl Figure {
    fn label(self) -> &'static str {
        match self {
            Figure::NedcRange => "NEDC electric range",
            Figure::NedcWeighted => "NEDC weighted fuel (R101)",
            Figure::EpaRange => "EPA electric range",
            Figure::EpaGasolineOnly => "EPA gasoline-only combined",
            Figure::EpaCombined => "EPA combined",
        }
    }
}

/// A published value in the unit it was published in.
#[derive(Debug, Clone, Copy)]
enum Value {
    Km(f64),
    Miles(f64),
    LPer100Km(f64),
    Mpg(f64),
}

impl Value {
    fn text(self) -> String {
        match self {
            Value::Km(km) => format!("{km} km"),
            Value::Miles(mi) => format!("{:.1} km ({mi} mi)", mi * label::KM_PER_MILE),
            Value::LPer100Km(l) => format!("{l} L/100 km"),
            Value::Mpg(mpg) => format!("{mpg} mpg"),
        }
    }
}

/// The published figures of the cars the library's are modelled on.
const PUBLISHED: [(&str, Figure, Value); 8] = [
    // Volvo V60 Plug-in Hybrid (2012), Volvo Car Corporation press material:
    // "up to 50 km" electric range, 1.9 L/100 km (49 g CO2/km) on the NEDC.
    ("v60-phev-like", Figure::NedcRange, Value::Km(50.0)),
    ("v60-phev-like", Figure::NedcWeighted, Value::LPer100Km(1.9)),
    // BMW 330e iPerformance (2016): BMW's NEDC figure; fueleconomy.gov's label.
    ("bmw-330e-like", Figure::NedcRange, Value::Km(40.0)),
    ("bmw-330e-like", Figure::EpaRange, Value::Miles(14.0)),
    ("bmw-330e-like", Figure::EpaGasolineOnly, Value::Mpg(30.0)),
    // BMW i3 REx (2014), fueleconomy.gov's label.
    ("bmw-i3-rex-like", Figure::EpaRange, Value::Miles(72.0)),
    ("bmw-i3-rex-like", Figure::EpaGasolineOnly, Value::Mpg(39.0)),
    // Hyundai Sonata Hybrid Blue (2021), fueleconomy.gov's label.
    (
        "hyundai-sonata-hybrid-like",
        Figure::EpaCombined,
        Value::Mpg(52.0),
    ),
];

/// The methods every test runs: the baseline, then the optimum.
const METHODS: [&str; 2] = ["rule-cdcs", "dp"];

/// One car's measurements.
struct Measured {
    /// Electric range on repeated NEDC and UDDS \[km\] (`None`: not needed, or
    /// not reached within the repeats).
    nedc_range_km: Option<f64>,
    udds_range_km: Option<f64>,
    /// Per method of [`METHODS`] and cycle: corrected fuel [L/100 km] from full
    /// charge and charge-sustaining.
    full: Vec<(String, String, Result<f64, String>)>,
    sustaining: Vec<(String, String, Result<f64, String>)>,
}

impl Measured {
    fn fuel(
        list: &[(String, String, Result<f64, String>)],
        cycle: &str,
        method: &str,
    ) -> Result<f64, String> {
        list.iter()
            .find(|(c, m, _)| c == cycle && m == method)
            .map_or_else(
                || Err(format!("{method} on {cycle} did not run")),
                |(_, _, f)| f.clone(),
            )
    }
}

/// Corrected fuel [L/100 km] of every case of a run.
fn fuels(model: &Model, out: &RunOutput) -> Vec<(String, String, Result<f64, String>)> {
    let density = model.vehicle.engine.density_g_per_l;
    out.cases
        .iter()
        .map(|c| {
            let r = &c.row;
            let fuel = match (r.status.is_ok(), r.fuel_corrected_g, r.distance_km) {
                (true, Some(g), Some(km)) => Ok(g / density / km * 100.0),
                _ => Err(format!(
                    "{}: {}",
                    r.status,
                    r.message.as_deref().unwrap_or("")
                )),
            };
            (r.cycle.clone(), r.strategy.clone(), fuel)
        })
        .collect()
}

/// Every method of [`METHODS`] on `cycles` on the vehicle `v`.
fn run_tests(
    v: Vehicle,
    cycles: &[&str],
    soc_step: f64,
) -> Vec<(String, String, Result<f64, String>)> {
    if cycles.is_empty() {
        return Vec::new();
    }
    let model = Model::new(v);
    let spec = RunSpec {
        cycles: cycles.iter().map(|c| c.to_string()).collect(),
        strategies: METHODS.map(String::from).to_vec(),
        soc_step,
        temperature_step_k: Some(emsbench::solver::dp::TEMP_STEP_K),
        tolerance: None,
        settings: StrategySettings::default(),
        estimate_errors_pct: Vec::new(),
        convex: false,
        max_memory_bytes: emsbench::limits::DEFAULT_MAX_MEMORY_BYTES,
        registry: Registry::builtin(),
        sweep: None,
        pareto: Vec::new(),
    };
    let out = run::run(&model, &spec, &AtomicBool::new(false), &|_| {}, &|_| {});
    fuels(&model, &out)
}

/// What the published figures of `name` need, measured.
fn measure(name: &str, soc_step: f64) -> Result<Measured, String> {
    let figures: Vec<Figure> = PUBLISHED
        .iter()
        .filter(|(n, ..)| *n == name)
        .map(|&(_, f, _)| f)
        .collect();
    let needs = |f: &[Figure]| figures.iter().any(|x| f.contains(x));
    let v = library::entry(name)
        .ok_or_else(|| format!("{name}: not in the library"))?
        .vehicle()
        .map_err(|e| e.to_string())?;
    let range = |base: &str| -> Result<Option<f64>, String> {
        electric_range(&v, base)
            .map(|(km, _)| km)
            .map_err(|e| format!("{name}: the electric range on {base}: {e}"))
    };
    let nedc_range_km = if needs(&[Figure::NedcRange, Figure::NedcWeighted]) {
        range("nedc")?
    } else {
        None
    };
    let udds_range_km = if needs(&[Figure::EpaRange]) {
        range("udds")?
    } else {
        None
    };
    let weighted = needs(&[Figure::NedcWeighted]);
    let full_cycles: &[&str] = if weighted { &["nedc"] } else { &[] };
    let mut cs_cycles: Vec<&str> = Vec::new();
    if weighted {
        cs_cycles.push("nedc");
    }
    if needs(&[Figure::EpaGasolineOnly, Figure::EpaCombined]) {
        cs_cycles.extend(["udds", "hwfet"]);
    }
    let cs = label::charge_sustaining(&v).map_err(|e| format!("{name}: {e}"))?;
    Ok(Measured {
        nedc_range_km,
        udds_range_km,
        full: run_tests(v, full_cycles, soc_step),
        sustaining: run_tests(cs, &cs_cycles, soc_step),
    })
}

/// The model's figure for `method` (a number, or why there is none).
fn model_figure(m: &Measured, figure: Figure, method: &str) -> Result<f64, String> {
    let beyond = || format!("beyond {RANGE_REPEATS} cycles");
    match figure {
        Figure::NedcRange => m.nedc_range_km.ok_or_else(beyond),
        Figure::EpaRange => m
            .udds_range_km
            .map(|km| label::EPA_RANGE_FACTOR * km)
            .ok_or_else(beyond),
        Figure::NedcWeighted => {
            let de = m.nedc_range_km.ok_or_else(beyond)?;
            let c1 = Measured::fuel(&m.full, "nedc", method)?;
            let c2 = Measured::fuel(&m.sustaining, "nedc", method)?;
            Ok(label::r101_weighted(c1, c2, de))
        }
        Figure::EpaGasolineOnly | Figure::EpaCombined => {
            let mpg =
                |c: &str| Measured::fuel(&m.sustaining, c, method).map(label::mpg_of_l_per_100km);
            Ok(label::epa_combined_mpg(mpg("udds")?, mpg("hwfet")?))
        }
    }
}

fn main() -> std::process::ExitCode {
    match run_example() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run_example() -> Result<(), String> {
    let quick = std::env::args().skip(1).any(|a| a == "--quick");
    let soc_step = if quick { 0.01 } else { 0.001 };
    let mut names: Vec<&str> = Vec::new();
    for (n, ..) in PUBLISHED {
        if !names.contains(&n) {
            names.push(n);
        }
    }
    let measured = names
        .iter()
        .map(|n| measure(n, soc_step).map(|m| (*n, m)))
        .collect::<Result<Vec<_>, _>>()?;
    let of = |name: &str| {
        &measured
            .iter()
            .find(|(n, _)| *n == name)
            .expect("measured")
            .1
    };

    if quick {
        println!(
            "(--quick: the DP on a {:.1} % SoC grid; the README's table is on 0.1 %)\n",
            100.0 * soc_step
        );
    }
    println!("| vehicle | figure | published | model: baseline | model: DP |");
    println!("|---|---|---|---|---|");
    for (name, figure, value) in PUBLISHED {
        let m = of(name);
        let cell = |method: &str| match model_figure(m, figure, method) {
            Ok(x) if matches!(figure, Figure::NedcRange | Figure::EpaRange) => format!("{x:.1} km"),
            Ok(x) => format!("{x:.1}"),
            Err(e) => e,
        };
        let (baseline, dp) = match figure {
            // A range is the car's, not a controller's.
            Figure::NedcRange | Figure::EpaRange => (cell("rule-cdcs"), "—".to_string()),
            _ => (cell("rule-cdcs"), cell("dp")),
        };
        println!(
            "| {name} | {} | {} | {baseline} | {dp} |",
            figure.label(),
            value.text()
        );
    }

    // The tests behind the fuel figures, before any weighting or adjustment.
    println!("\nThe tests, unadjusted (corrected fuel, L/100 km and mpg):\n");
    println!("| vehicle | test | baseline L/100 km | DP L/100 km | baseline mpg | DP mpg |");
    println!("|---|---|---|---|---|---|");
    for (name, m) in &measured {
        let tests = [
            ("from full charge", &m.full),
            ("charge-sustaining", &m.sustaining),
        ];
        for (how, list) in tests {
            let mut cycles: Vec<&str> = list.iter().map(|(c, ..)| c.as_str()).collect();
            cycles.dedup();
            for c in cycles {
                let [b, d] = METHODS.map(|s| Measured::fuel(list, c, s));
                let l = |f: &Result<f64, String>| {
                    f.as_ref().map_or_else(|e| e.clone(), |x| format!("{x:.2}"))
                };
                let mpg = |f: &Result<f64, String>| {
                    f.as_ref().map_or_else(
                        |e| e.clone(),
                        |&x| {
                            if x > 0.0 {
                                format!("{:.1}", label::mpg_of_l_per_100km(x))
                            } else {
                                "—".into()
                            }
                        },
                    )
                };
                println!(
                    "| {name} | {c}, {how} | {} | {} | {} | {} |",
                    l(&b),
                    l(&d),
                    mpg(&b),
                    mpg(&d)
                );
            }
        }
    }
    Ok(())
}
