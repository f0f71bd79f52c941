//! The n-state DP (issue 31): the thermal Sonata (`hyundai-sonata-fastsim`,
//! FASTSim's engine thermal model) on WLTC 3b from a cold engine at SoC step
//! 0.1 % and the default temperature spacing (2 K: 40 temperature nodes on
//! this cycle), SoC × temperature × engine on/off. Goal: ≤ 10 s and ≤ 4 GB on
//! a 2-core machine. The solve's fuel, grid, candidate evaluations per
//! second and bytes per state are printed once before it is timed; the peak
//! resident memory of the process after the timing.

use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use emsbench::cycle;
use emsbench::model::Model;
use emsbench::solver::{self, peak_memory_mb, DpSettings, Problem};
use emsbench::vehicle::library;

fn bench(c: &mut Criterion) {
    let model = Model::new(
        library::entry("hyundai-sonata-fastsim")
            .unwrap()
            .vehicle()
            .unwrap(),
    );
    let cy = cycle::builtin("wltc3b").unwrap();
    let settings = DpSettings {
        soc_step: 0.001,
        temperature_step_k: Some(solver::dp::TEMP_STEP_K),
        ..DpSettings::default()
    };
    let problem = Problem::build(&model, &cy, settings.soc_step).unwrap();
    let solve = || solver::solve_problem(&problem, &settings, &|_| {}).unwrap();
    let started = Instant::now();
    let s = solve();
    let secs = started.elapsed().as_secs_f64();
    let nodes: usize = s.slow_axes.iter().map(|a| a.nodes.len()).product();
    eprintln!(
        "wltc3b cold: {:.2} g; {} temperature nodes × {} SoC points × {} engine states; \
         {:.3e} evaluations in {secs:.2} s ({:.3e}/s); {} bytes per state and stage; kernel {:?}",
        s.fuel_g,
        nodes,
        s.soc_points,
        s.engine_states,
        s.evaluations as f64,
        s.evaluations as f64 / secs,
        s.state_bytes,
        s.kernel,
    );
    let mut g = c.benchmark_group("multistate_wltc3b_sonata_cold");
    g.sample_size(10);
    g.bench_function("soc_0.001_temp_2K", |b| b.iter(solve));
    g.finish();
    if let Some(mb) = peak_memory_mb() {
        eprintln!("peak resident memory of the process: {mb:.0} MB");
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
