//! The certified DP's refinement against a uniform grid (issue 28): the V60
//! with a 45 Ah battery on WLTC 3b × 3 (three laps, so that the trip is beyond
//! its electric range and the target binds; one lap it drives on electricity
//! but for the power peaks, where every grid gives the same path). The
//! refinement to 0.3 % — a 0.1 % grid over the window, then bands 4× and 16×
//! finer around its path — against the uniform grid at the band's finest
//! spacing, 6.25 × 10⁻⁵, which still ends above the refined path. Each
//! variant's fuel, lower bound and bracket are printed once before it is
//! timed.

use criterion::{criterion_group, criterion_main, Criterion};
use emsbench::cycle;
use emsbench::model::Model;
use emsbench::solver::{solve_certified, solve_dp, DpSettings, Problem, Tolerance};
use emsbench::vehicle::{library, Vehicle};

/// The uniform grid compared against.
const UNIFORM_STEP: f64 = 6.25e-5;

fn bench(c: &mut Criterion) {
    let mut cfg = library::entry("v60-phev-like").unwrap().config().unwrap();
    cfg.battery.capacity_ah = 45.0;
    let model = Model::new(Vehicle::from_config(cfg).unwrap());
    let cy = cycle::resolve("wltc3b*3").unwrap();
    let coarse = Problem::build(&model, &cy, 0.001).unwrap();
    let fine = Problem::build(&model, &cy, UNIFORM_STEP).unwrap();
    let settings = |step: f64| DpSettings {
        soc_step: step,
        ..DpSettings::default()
    };
    let refined =
        || solve_certified(&coarse, &settings(0.001), Some(Tolerance::RUN), &|_| {}).unwrap();
    let uniform = || solve_dp(&fine, &settings(UNIFORM_STEP), &|_| {}).unwrap();
    let r = refined();
    let l = r
        .certificate
        .as_ref()
        .and_then(|c| c.lower_bound_g())
        .unwrap();
    eprintln!(
        "refined to 0.3 %: {:.2} g, lower bound {l:.2} g, bracket {:.2} g ({:.3} %), {} passes, bound {:.2} s",
        r.fuel_g,
        r.fuel_g - l,
        100.0 * (r.fuel_g - l) / l,
        r.certificate.as_ref().map_or(0, |c| c.refinements),
        r.certificate
            .as_ref()
            .and_then(|c| c.lower_bound.as_ref().ok())
            .map_or(0.0, |b| b.seconds)
    );
    let u = uniform();
    eprintln!(
        "uniform {UNIFORM_STEP}: {:.2} g, bracket against the same bound {:.2} g ({:.3} %)",
        u.fuel_g,
        u.fuel_g - l,
        100.0 * (u.fuel_g - l) / l
    );
    let mut g = c.benchmark_group("certify_wltc3b3_v60_45ah");
    g.sample_size(10);
    g.bench_function("refined_to_0.3pct", |b| b.iter(refined));
    g.bench_function("uniform_6.25e-5", |b| b.iter(uniform));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
