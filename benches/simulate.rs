//! Forward simulations, candidate tables included: rule-cdcs over WLTC 3b and
//! ecms-blended over UDDS. Throughput: simulated steps per second.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use emsbench::{
    cycle,
    model::Model,
    sim,
    strategy::{self, RuleCdcs, StrategySettings},
    vehicle::Vehicle,
};

fn bench(c: &mut Criterion) {
    let model = Model::new(Vehicle::builtin());
    let mut g = c.benchmark_group("simulate");
    let wltc = cycle::builtin("wltc3b").expect("built in");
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
    let udds = cycle::builtin("udds").expect("built in");
    let settings = StrategySettings::default();
    g.throughput(Throughput::Elements(udds.steps() as u64));
    g.bench_function("udds_ecms_blended", |b| {
        b.iter(|| {
            let mut s = strategy::build("ecms-blended", &settings, None).expect("known");
            let r = sim::simulate(
                &model,
                std::hint::black_box(&udds),
                s.as_mut(),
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
