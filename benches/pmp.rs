//! PMP shooting on WLTC 3b (constraint inactive: one simulation), on trip1
//! (bracketing, Illinois refinement, the splice of the two ends' paths) and on
//! hwfet×4 (a jump of SoC_N(s0) that only the splice and the trim resolve),
//! candidate tables built beforehand. Throughput: simulated steps per second over
//! all shooting runs.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use emsbench::{
    cycle,
    model::Model,
    sim::SimOptions,
    solver::{shoot_pmp, PmpSettings},
    vehicle::Vehicle,
};

fn bench(c: &mut Criterion) {
    let builtin = Model::new(Vehicle::builtin());
    // A state-constrained case: the Prius's small battery meets the top of
    // its window on trip7 (arcs).
    let prius = Model::new(
        emsbench::vehicle::library::entry("toyota-prius-like")
            .expect("in the library")
            .vehicle()
            .expect("valid"),
    );
    let mut g = c.benchmark_group("pmp_shooting");
    g.sample_size(10);
    for (model, name, label) in [
        (&builtin, "wltc3b", "wltc3b"),
        (&builtin, "trip1", "trip1"),
        (&builtin, "hwfet*4", "hwfet*4"),
        (&prius, "trip7", "prius-trip7"),
    ] {
        let cyc = cycle::resolve(name).expect("built in");
        let tables = model.tables(&cyc).expect("feasible");
        let settings = PmpSettings::default();
        let opts = SimOptions::default();
        let sol = shoot_pmp(model, &cyc, &tables, &settings, &opts).expect("runs");
        println!(
            "pmp {label}: status {}, {} arcs, s0 {:.5}, {} iterations, {:.3} s, fuel {:.2} g",
            sol.status.as_str(),
            sol.arcs.len(),
            sol.s0,
            sol.iterations,
            sol.solve_s,
            sol.run.metrics.fuel_g
        );
        g.throughput(Throughput::Elements((sol.iterations * cyc.steps()) as u64));
        g.bench_function(label, |b| {
            b.iter(|| {
                shoot_pmp(model, &cyc, &tables, &settings, &opts)
                    .expect("runs")
                    .s0
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
