//! Fuzzing the parsers (issue 15): thousands of mutated valid inputs each, for the
//! cycle CSV loader, the composition syntax, the vehicle TOML, the settings TOML
//! and the problem JSON. Every input must give a value or a typed error — never a
//! panic — and a value must be usable: a parsed cycle steps, a parsed vehicle
//! builds its first candidate table, a parsed problem solves on a coarse grid.
//!
//! The mutations: a byte replaced, a span deleted, a hostile token inserted
//! (`NaN`, `-1e308`, `1e999`, quotes, brackets, separators, huge integers), a line
//! duplicated, the text truncated. The case count of each test is its `cases`.

use emsbench::cycle::{self, parse_csv};
use emsbench::model::Model;
use emsbench::solver::{solve_dp, DpSettings, Problem};
use emsbench::strategy::StrategySettings;
use emsbench::vehicle::{Vehicle, VehicleConfig};
use proptest::prelude::*;

/// Tokens that break parsers and naive arithmetic.
const HOSTILE: &[&str] = &[
    "NaN",
    "nan",
    "-inf",
    "inf",
    "1e999",
    "-1e308",
    "1e-320",
    "0",
    "-0",
    "-1",
    "\"",
    "'",
    "[",
    "]",
    "{",
    "}",
    "=",
    ",",
    ":",
    "\n",
    "\r\n",
    " ",
    "99999999999999999999",
    "18446744073709551616",
    "\u{feff}",
    "é",
    "true",
    "null",
    "[]",
    "[[",
    "#",
];

/// Numbers that keep the syntax but break the ranges.
const NUMBERS: &[&str] = &[
    "0", "-1", "-0.5", "1e300", "-1e300", "nan", "inf", "-inf", "0.0", "1e-300", "65535",
    "1000000", "2", "0.999",
];

#[derive(Debug, Clone)]
enum Mutation {
    /// The n-th number of the text replaced by one of [`NUMBERS`].
    Number(usize, usize),
    Replace(usize, u8),
    Delete(usize, usize),
    Insert(usize, usize),
    DuplicateLine(usize),
    Truncate(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        3 => (any::<usize>(), 0..NUMBERS.len()).prop_map(|(n, v)| Mutation::Number(n, v)),
        1 => (any::<usize>(), 0x20u8..0x7f).prop_map(|(p, b)| Mutation::Replace(p, b)),
        1 => (any::<usize>(), 1usize..16).prop_map(|(p, n)| Mutation::Delete(p, n)),
        1 => (any::<usize>(), 0..HOSTILE.len()).prop_map(|(p, t)| Mutation::Insert(p, t)),
        1 => any::<usize>().prop_map(Mutation::DuplicateLine),
        1 => any::<usize>().prop_map(Mutation::Truncate),
    ]
}

fn mutate(text: &str, mutations: &[Mutation]) -> String {
    let mut b = text.as_bytes().to_vec();
    for m in mutations {
        let len = b.len().max(1);
        match *m {
            Mutation::Number(n, v) => {
                let spans = number_spans(&b);
                if !spans.is_empty() {
                    let (start, end) = spans[n % spans.len()];
                    b.splice(start..end, NUMBERS[v].bytes());
                }
            }
            Mutation::Replace(p, c) => {
                if !b.is_empty() {
                    b[p % len] = c;
                }
            }
            Mutation::Delete(p, n) => {
                let p = p % len;
                let end = (p + n).min(b.len());
                if p < end {
                    b.drain(p..end);
                }
            }
            Mutation::Insert(p, t) => {
                let p = (p % len).min(b.len());
                b.splice(p..p, HOSTILE[t].bytes());
            }
            Mutation::DuplicateLine(p) => {
                let s = String::from_utf8_lossy(&b).into_owned();
                let lines: Vec<&str> = s.lines().collect();
                if !lines.is_empty() {
                    let i = p % lines.len();
                    let mut out: Vec<&str> = lines[..=i].to_vec();
                    out.extend(&lines[i..]);
                    b = out.join("\n").into_bytes();
                }
            }
            Mutation::Truncate(p) => b.truncate(p % len),
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

/// Byte spans of the numbers (digits, with `.`, `e`, `-` inside) in `b`.
fn number_spans(b: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_alphabetic() && b[i - 1] != b'_')
        {
            let start = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b".eE-+".contains(&b[j])) {
                j += 1;
            }
            spans.push((start, j));
            i = j;
        } else {
            i += 1;
        }
    }
    spans
}

/// A short valid cycle as CSV text, in km/h with a grade column.
fn cycle_csv() -> String {
    let mut s = String::from("time_s,speed_kmh,grade\n");
    for k in 0..12 {
        let v = [
            0.0, 8.0, 20.0, 33.5, 41.0, 45.0, 45.0, 38.0, 25.0, 12.0, 3.0, 0.0,
        ][k];
        s.push_str(&format!("{k},{v},{}\n", 0.01 * (k as f64 - 5.0)));
    }
    s
}

/// A small exported problem: 10 steps of NEDC at a coarse grid (built once).
fn problem_json() -> &'static str {
    static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TEXT.get_or_init(build_problem_json)
}

fn build_problem_json() -> String {
    let model = Model::new(Vehicle::builtin());
    let nedc = cycle::builtin("nedc").unwrap();
    let short = cycle::DriveCycle::new(
        "short",
        nedc.time_s()[20..31].to_vec(),
        nedc.speed_mps()[20..31].to_vec(),
        None,
    )
    .unwrap();
    let p = Problem::build(&model, &short, 0.02).unwrap();
    serde_json::to_string(&p.to_file()).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn cycle_csv_gives_a_cycle_or_an_error(ms in prop::collection::vec(mutation(), 1..6)) {
        let text = mutate(&cycle_csv(), &ms);
        if let Ok(c) = parse_csv(text.as_bytes(), "fuzz.csv") {
            prop_assert!(c.time_s().len() >= 2);
            prop_assert!(c.time_s().windows(2).all(|w| w[1] > w[0]));
            prop_assert!(c.speed_mps().iter().all(|v| v.is_finite() && *v >= 0.0));
            prop_assert!(c.distance_m().is_finite());
            for k in 0..c.steps() {
                let s = c.step(k);
                prop_assert!(s.dt_s > 0.0 && s.accel_mps2.is_finite());
            }
        }
    }

    #[test]
    fn composition_gives_a_cycle_or_an_error(
        parts in prop::collection::vec(
            (prop::sample::select(vec!["nedc", "udds", "hwfet", "trip7", "nedcx", "", " ", "*", "+", "us06 "]),
             prop::sample::select(vec!["", "*1", "*2", "*0", "*-1", "*x", "*99999999999999999999", "*100000", "**2", "*2*2"])),
            1..5)
    ) {
        let spec: Vec<String> = parts.iter().map(|(b, r)| format!("{b}{r}")).collect();
        let spec = spec.join("+");
        let started = std::time::Instant::now();
        if let Ok(c) = cycle::resolve(&spec) {
            prop_assert!(c.steps() >= 1 && c.steps() <= cycle::MAX_STEPS);
        }
        prop_assert!(started.elapsed().as_secs() < 10, "{spec} took {:?}", started.elapsed());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn vehicle_toml_gives_a_vehicle_or_an_error(ms in prop::collection::vec(mutation(), 1..4)) {
        let base = VehicleConfig::builtin().to_toml();
        let text = mutate(&base, &ms);
        if let Ok(cfg) = VehicleConfig::from_toml(&text, "fuzz.toml") {
            // A valid file builds and gives a step's candidates, or says the car
            // cannot follow: never a panic.
            let v = Vehicle::from_config(cfg);
            prop_assert!(v.is_ok());
            let model = Model::new(v.unwrap());
            let nedc = cycle::builtin("nedc").unwrap();
            for k in [0usize, 30, 60] {
                if let Ok(t) = model.step_table(&nedc, k) {
                    prop_assert!(t.fuel_g.iter().all(|f| f.is_finite() && *f >= 0.0));
                    prop_assert!(t.power_w.iter().all(|p| p.is_finite()));
                }
            }
        }
    }

    #[test]
    fn settings_toml_gives_settings_or_an_error(ms in prop::collection::vec(mutation(), 1..5)) {
        let base = toml::to_string(&StrategySettings::default()).unwrap();
        let text = mutate(&base, &ms);
        let _ = StrategySettings::from_toml(&text, "fuzz.toml");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2500, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn problem_json_gives_a_problem_or_an_error(ms in prop::collection::vec(mutation(), 1..4)) {
        let text = mutate(problem_json(), &ms);
        if let Ok(p) = Problem::from_json(&text, "fuzz.json") {
            // A valid problem solves (or is refused with a typed error).
            let settings = DpSettings { soc_step: p.soc.step, ..DpSettings::default() };
            if let Ok(sol) = solve_dp(&p, &settings, &|_| {}) {
                prop_assert!(!sol.fuel_g.is_nan());
            }
        }
    }
}
