//! One WLTC 3b simulation with rule-cdcs, candidate tables included.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use emsbench::{cycle, model::Model, sim, strategy::RuleCdcs, vehicle::Vehicle};

fn bench(c: &mut Criterion) {
    let model = Model::new(Vehicle::builtin());
    let wltc = cycle::builtin("wltc3b").expect("built in");
    let mut g = c.benchmark_group("simulate");
    g.throughput(Throughput::Elements(wltc.steps() as u64));
    g.bench_function("wltc3b_rule_cdcs", |b| {
        b.iter(|| {
            let mut s = RuleCdcs::default();
            let r = sim::simulate(
                &model,
                std::hint::black_box(&wltc),
                &mut s,
                &sim::SimOptions::default(),
            )
            .expect("feasible");
            std::hint::black_box(r.metrics.fuel_g)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
