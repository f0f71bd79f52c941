//! A reduced `emsbench run`: two trips (trip7, trip2) × every default strategy at
//! the default 0.1 % grid certified to the run's tolerance, without the report's experiments, with 1 thread and
//! with all. Throughput: cases per second.

use std::sync::atomic::AtomicBool;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use emsbench::{model::Model, run, strategy::StrategySettings, vehicle::Vehicle};

fn bench(c: &mut Criterion) {
    let model = Model::new(Vehicle::builtin());
    let spec = run::RunSpec {
        cycles: vec!["trip7".into(), "trip2".into()],
        strategies: run::DEFAULT_STRATEGIES
            .iter()
            .map(|s| s.to_string())
            .collect(),
        soc_step: 0.001,
        temperature_step_k: Some(emsbench::solver::dp::TEMP_STEP_K),
        tolerance: Some(emsbench::solver::Tolerance::RUN),
        settings: StrategySettings::default(),
        estimate_errors_pct: Vec::new(),
        convex: false,
        max_memory_bytes: emsbench::limits::DEFAULT_MAX_MEMORY_BYTES,
        registry: run::Registry::builtin(),
        sweep: None,
        pareto: Vec::new(),
    };
    let cases = spec.cycles.len() * spec.strategies.len();
    let mut g = c.benchmark_group("run");
    g.sample_size(10);
    g.throughput(Throughput::Elements(cases as u64));
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut threads = vec![1];
    if all > 1 {
        threads.push(all);
    }
    for t in threads {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .expect("thread pool");
        g.bench_with_input(
            BenchmarkId::new(format!("threads{t}"), "trip7+trip2"),
            &spec,
            |b, spec| {
                b.iter(|| {
                    let stop = AtomicBool::new(false);
                    let out = pool.install(|| run::run(&model, spec, &stop, &|_| {}, &|_| {}));
                    assert!(out.cases.iter().all(|c| c.row.status.is_ok()));
                    out.cases.len()
                })
            },
        );
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
