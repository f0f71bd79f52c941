//! Per layout (every vehicle of the library): the candidate table of WLTC 3b's
//! busiest step (candidates per second) and the full DP of WLTC 3b at 0.1 % on
//! all threads (evaluations per second). The vehicles' tables differ in size
//! (the P2's gears multiply its candidates), so the figures say what each
//! layout costs the solvers. The power-split cars (an engine speed × torque
//! grid per step) also on UDDS, their reference cycle against FASTSim.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use emsbench::{
    cycle,
    model::Model,
    solver::{solve_dp, DpSettings, Problem},
    vehicle::library,
};

fn bench(c: &mut Criterion) {
    let wltc = cycle::builtin("wltc3b").expect("built in");
    let mut table = c.benchmark_group("powertrain_table");
    let mut models = Vec::new();
    for e in &library::LIBRARY {
        let model = Model::new(e.vehicle().expect("library vehicles are valid"));
        let tables = model.tables(&wltc).expect("feasible");
        let busiest = (0..tables.len())
            .max_by_key(|&k| tables[k].len())
            .expect("steps");
        let n = tables[busiest].len();
        let mean = tables.iter().map(|t| t.len()).sum::<usize>() as f64 / tables.len() as f64;
        println!(
            "{} ({}): busiest step {busiest} of wltc3b, {n} candidates; {mean:.1} per step on average",
            e.name,
            model.powertrain.kind()
        );
        table.throughput(Throughput::Elements(n as u64));
        table.bench_with_input(BenchmarkId::new("one_step", e.name), &model, |b, m| {
            b.iter(|| {
                m.step_table(std::hint::black_box(&wltc), busiest)
                    .expect("feasible")
                    .len()
            })
        });
        models.push((e.name, model));
    }
    table.finish();

    let mut dp = c.benchmark_group("powertrain_dp");
    dp.sample_size(10);
    let settings = DpSettings::default();
    for (name, model) in &models {
        let p = Problem::build(model, &wltc, 0.001).expect("feasible");
        let sol = solve_dp(&p, &settings, &|_| {}).expect("solves");
        println!(
            "{name}: wltc3b at 0.1 %: {} evaluations, {} of {} stages pruned (dominated candidates skipped)",
            sol.evaluations,
            sol.pruned_stages,
            p.steps.len()
        );
        dp.throughput(Throughput::Elements(sol.evaluations));
        dp.bench_with_input(BenchmarkId::new("wltc3b_0.1%", name), &p, |b, p| {
            b.iter(|| solve_dp(p, &settings, &|_| {}).expect("solves").fuel_g)
        });
    }
    let udds = cycle::builtin("udds").expect("built in");
    for (name, model) in &models {
        if model.powertrain.kind() != emsbench::powertrain::Kind::PowerSplit {
            continue;
        }
        let p = Problem::build(model, &udds, 0.001).expect("feasible");
        let sol = solve_dp(&p, &settings, &|_| {}).expect("solves");
        println!(
            "{name}: udds at 0.1 %: {} evaluations, {:.3} g",
            sol.evaluations, sol.fuel_g
        );
        dp.throughput(Throughput::Elements(sol.evaluations));
        dp.bench_with_input(BenchmarkId::new("udds_0.1%", name), &p, |b, p| {
            b.iter(|| solve_dp(p, &settings, &|_| {}).expect("solves").fuel_g)
        });
    }
    dp.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
