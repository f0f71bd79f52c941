//! The model's inner loops: the candidate table of one step (the busiest of WLTC
//! 3b, an engine-on acceleration) and the battery step. Throughput: candidates
//! per second for the table, steps per second for the battery.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use emsbench::{cycle, model::Model, vehicle::Vehicle};

fn bench(c: &mut Criterion) {
    let model = Model::new(Vehicle::builtin());
    let wltc = cycle::builtin("wltc3b").expect("built in");
    let tables = model.tables(&wltc).expect("feasible");
    let busiest = (0..tables.len())
        .max_by_key(|&k| tables[k].len())
        .expect("steps");
    let n = tables[busiest].len();
    println!("candidate table: step {busiest} of wltc3b, {n} candidates");

    let mut g = c.benchmark_group("model");
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("candidate_table_one_step", |b| {
        b.iter(|| {
            model
                .step_table(std::hint::black_box(&wltc), busiest)
                .expect("feasible")
                .len()
        })
    });

    // The battery step over a spread of states and powers (discharging and
    // charging, both resistances), as the DP calls it.
    let battery = &model.vehicle.battery;
    let cases: Vec<(f64, f64)> = (0..64)
        .map(|i| {
            let soc = 0.2 + 0.7 * f64::from(i % 16) / 15.0;
            let p = -40e3 + 80e3 * f64::from(i / 16) / 3.0;
            (soc, p)
        })
        .collect();
    g.throughput(Throughput::Elements(cases.len() as u64));
    g.bench_function("battery_step_x64", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &(soc, p) in std::hint::black_box(&cases) {
                if let Ok(s) = battery.step(soc, p, 1.0) {
                    acc += s.soc_next;
                }
            }
            acc
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
