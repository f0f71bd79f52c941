//! DP benchmarks: one backward stage at several grid sizes, and the full DP of
//! WLTC 3b at 0.1 %, each with 1 thread and with all; beside them the machine's
//! ceiling (independent one-thread solves on every core at once) and the thread
//! speed-up in interleaved rounds; the weighted objective against fuel alone on
//! UDDS, and trip2 (all threads). Throughput is evaluations (SoC points × engine
//! states × candidates per stage) per second.
//!
//! The kernel is the best this CPU has; `EMSBENCH_SIMD=portable|avx2|avx512|neon`
//! forces one (the kernel that ran is printed first), so each kernel is measured
//! on the same machine: `EMSBENCH_SIMD=avx2 cargo bench --bench dp`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use emsbench::{
    bench::scaling::thread_scaling,
    cycle,
    model::Model,
    solver::{solve_dp, DpSettings, Problem},
    vehicle::Vehicle,
};

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

fn thread_counts() -> Vec<usize> {
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    if all > 1 {
        vec![1, all]
    } else {
        vec![1]
    }
}

fn bench(c: &mut Criterion) {
    let model = Model::new(Vehicle::builtin());
    let wltc = cycle::builtin("wltc3b").expect("built in");
    match emsbench::solver::dp::Kernel::from_env() {
        Ok(k) => eprintln!(
            "DP kernel: {} (EMSBENCH_SIMD {})",
            k.unwrap_or_else(emsbench::solver::dp::Kernel::best),
            if k.is_some() {
                "forces it"
            } else {
                "unset: the best this CPU has"
            }
        ),
        Err(e) => panic!("{e}"),
    }

    // One backward stage: a one-step problem made of WLTC 3b's step with the most
    // candidates (an engine-on acceleration), at several grid sizes. The figure
    // includes the per-solve setup (grid tables, a one-step forward pass).
    let mut g = c.benchmark_group("dp_stage");
    for &step in &[0.004, 0.002, 0.001, 0.0005] {
        let mut p = Problem::build(&model, &wltc, step).expect("feasible");
        let busiest = (0..p.steps.len())
            .max_by_key(|&k| p.steps[k].len())
            .expect("steps");
        p.steps = vec![p.steps[busiest].clone()];
        p.soc.init = 0.5;
        let settings = DpSettings {
            soc_step: step,
            ..DpSettings::default()
        };
        let evals = solve_dp(&p, &settings, &|_| {}).unwrap().evaluations;
        g.throughput(Throughput::Elements(evals));
        for threads in thread_counts() {
            let pool = pool(threads);
            let id = BenchmarkId::new(
                format!("threads{threads}"),
                format!("{} points", ((0.85 / step).round() as usize) + 1),
            );
            g.bench_with_input(id, &p, |b, p| {
                b.iter(|| pool.install(|| solve_dp(p, &settings, &|_| {}).unwrap().cost_to_go_g))
            });
        }
    }
    g.finish();

    // The full DP of WLTC 3b at 0.1 %.
    let p = Problem::build(&model, &wltc, 0.001).expect("feasible");
    let settings = DpSettings::default();
    let sol = solve_dp(&p, &settings, &|_| {}).unwrap();
    eprintln!("wltc3b at 0.1 %: {} evaluations per solve", sol.evaluations);
    let mut g = c.benchmark_group("dp_full");
    g.sample_size(10);
    g.throughput(Throughput::Elements(sol.evaluations));
    for threads in thread_counts() {
        let pool = pool(threads);
        g.bench_with_input(
            BenchmarkId::new(format!("threads{threads}"), "wltc3b_0.1%"),
            &p,
            |b, p| b.iter(|| pool.install(|| solve_dp(p, &settings, &|_| {}).unwrap().fuel_g)),
        );
    }
    // The machine's ceiling under the same sustained load: as many independent
    // one-thread solves at once as there are cores (throughput counts them all).
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    if all > 1 {
        let singles: Vec<rayon::ThreadPool> = (0..all).map(|_| pool(1)).collect();
        g.throughput(Throughput::Elements(sol.evaluations * all as u64));
        g.bench_with_input(
            BenchmarkId::new(format!("independent{all}"), "wltc3b_0.1%"),
            &p,
            |b, p| {
                b.iter(|| {
                    std::thread::scope(|scope| {
                        for single in &singles {
                            scope.spawn(|| {
                                single.install(|| solve_dp(p, &settings, &|_| {}).unwrap().fuel_g)
                            });
                        }
                    })
                })
            },
        );
    }
    g.finish();

    // The weighted objective (battery loss and throughput priced, on the same
    // kernel; no pruning, which is exact for fuel alone) against fuel alone, on
    // UDDS at 0.1 %; and trip2 (the longest trip of the default run).
    let udds = cycle::builtin("udds").expect("built in");
    let p_udds = Problem::build(&model, &udds, 0.001).expect("feasible");
    let weighted = DpSettings {
        battery: emsbench::vehicle::BatteryWeights {
            loss_g_per_kj: 0.1,
            wear_g_per_ah: 0.5,
        },
        ..DpSettings::default()
    };
    let trip2 = cycle::resolve("trip2").expect("built in");
    let p_trip2 = Problem::build(&model, &trip2, 0.001).expect("feasible");
    let mut g = c.benchmark_group("dp_objective");
    g.sample_size(10);
    for (name, p, s) in [
        ("udds_0.1%", &p_udds, &settings),
        ("udds_weighted_0.1%", &p_udds, &weighted),
        ("trip2_0.1%", &p_trip2, &settings),
    ] {
        let evals = solve_dp(p, s, &|_| {}).unwrap().evaluations;
        g.throughput(Throughput::Elements(evals));
        g.bench_with_input(
            BenchmarkId::new(format!("threads{all}"), name),
            p,
            |b, p| b.iter(|| solve_dp(p, s, &|_| {}).unwrap().fuel_g),
        );
    }
    g.finish();

    // The thread speed-up, in interleaved rounds so that a slow spell of a shared
    // machine hits one thread and all alike (criterion measures the two one after
    // the other, each under seconds of sustained load), beside the machine's own
    // ceiling.
    if all > 1 {
        match thread_scaling(&p, &settings, all, THREAD_ROUNDS) {
            Ok(t) => eprintln!(
                "dp_threads wltc3b at 0.1 %, {} interleaved rounds: 1 thread {:.1} ms, {all} threads \
                 {:.1} ms: speed-up {:.2} (median of per-round ratios); {all} independent one-thread \
                 solves at once: {:.2} × one (the machine's ceiling); steal {}",
                t.rounds,
                t.time_s[0] * 1e3,
                t.time_s[1] * 1e3,
                t.speed_up(),
                t.ceiling(),
                t.steal_pct
                    .map(|v| v.map_or("n/a".into(), |v| format!("{v:.1} %")))
                    .join(" / ")
            ),
            Err(e) => eprintln!("dp_threads: {e}"),
        }
    }
}

/// Rounds of the interleaved thread measurement.
const THREAD_ROUNDS: usize = 10;

criterion_group!(benches, bench);
criterion_main!(benches);
