//! Every vector kernel of the DP against the portable loop (issues 15 and 32),
//! over every kernel this CPU has (`Kernel::available_kernels`): random cycles
//! (hard accelerations give +∞ cells: candidates the battery cannot take),
//! random start SoC (low: the final target binds and the boundary node is used;
//! near the lower limit: edge cells), random grid steps, with and without the
//! engine state, with and without battery weights (the weighted objective runs
//! on the same kernels), on 1 and 2 threads. All must give the same bits: the
//! whole cost-to-go history, fuel, path and the co-state along it.

use emsbench::cycle::DriveCycle;
use emsbench::model::Model;
use emsbench::solver::dp::Kernel;
use emsbench::solver::{solve_dp, DpError, DpSettings, DpSolution, DpStatus, Problem};
use emsbench::vehicle::{BatteryWeights, Vehicle, VehicleConfig};
use proptest::prelude::*;

/// A cycle from accelerations [m/s²] per second, clamped to 0..45 m/s.
fn cycle_from(accel: &[f64], grade: &[f64]) -> DriveCycle {
    let mut v = vec![0.0];
    for a in accel {
        let next: f64 = (v[v.len() - 1] + a).clamp(0.0, 45.0);
        v.push(next);
    }
    v.push(0.0);
    let n = v.len();
    let t = (0..n).map(|k| k as f64).collect();
    let g = (0..n).map(|k| grade[k % grade.len()]).collect();
    DriveCycle::new("random", t, v, Some(g)).unwrap()
}

fn solve_on(p: &Problem, s: &DpSettings, kernel: Kernel, threads: usize) -> DpSolution {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let s = DpSettings {
        kernel: Some(kernel),
        keep_cost_to_go: true,
        ..s.clone()
    };
    pool.install(|| solve_dp(p, &s, &|_| {}).unwrap())
}

/// The same bits in everything the solve returns, or what differs.
fn same_bits(a: &DpSolution, b: &DpSolution) -> Result<(), String> {
    let f64s = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let opts = |v: &[Option<f64>]| v.iter().map(|x| x.map(f64::to_bits)).collect::<Vec<_>>();
    let history = |s: &DpSolution| {
        s.cost_to_go
            .as_ref()
            .map(|c| c.values.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
    };
    let checks = [
        ("status", a.status == b.status),
        (
            "cost_to_go_g",
            a.cost_to_go_g.to_bits() == b.cost_to_go_g.to_bits(),
        ),
        ("fuel_g", a.fuel_g.to_bits() == b.fuel_g.to_bits()),
        ("path", a.path == b.path),
        ("soc", f64s(&a.soc) == f64s(&b.soc)),
        ("lambda", opts(&a.lambda) == opts(&b.lambda)),
        ("pruned_stages", a.pruned_stages == b.pruned_stages),
        ("cost-to-go history", history(a) == history(b)),
    ];
    match checks.iter().find(|(_, ok)| !ok) {
        Some((what, _)) => Err(format!(
            "{} (1 thread…) and {} differ in {what}",
            a.kernel, b.kernel
        )),
        None => Ok(()),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn every_kernel_gives_the_portable_bits(
        accel in prop::collection::vec(-4.0f64..4.0, 40..160),
        grade in prop::collection::vec(-0.08f64..0.08, 1..8),
        soc_init in 0.105f64..0.45,
        soc_final in 0.10f64..0.40,
        step in prop::sample::select(vec![0.002, 0.0035, 0.005, 0.013, 0.05]),
        engine_state in any::<bool>(),
        weights in prop::sample::select(vec![(0.0, 0.0), (0.0, 0.0), (0.05, 0.0), (0.0, 0.4), (0.11, 0.9)]),
    ) {
        let mut cfg = VehicleConfig::builtin();
        cfg.battery.soc_init = soc_init;
        cfg.battery.soc_final = soc_final;
        let model = Model::new(Vehicle::from_config(cfg).unwrap());
        let c = cycle_from(&accel, &grade);
        let Ok(p) = Problem::build(&model, &c, step) else {
            // The car cannot follow this profile: nothing to compare.
            return Ok(());
        };
        let settings = DpSettings {
            soc_step: step,
            engine_state,
            battery: BatteryWeights { loss_g_per_kj: weights.0, wear_g_per_ah: weights.1 },
            ..DpSettings::default()
        };
        let portable = solve_on(&p, &settings, Kernel::Portable, 1);
        prop_assert_eq!(portable.kernel, Kernel::Portable);
        for kernel in Kernel::available_kernels() {
            for threads in [1, 2] {
                let fast = solve_on(&p, &settings, kernel, threads);
                prop_assert_eq!(fast.kernel, kernel, "the kernel asked for is the one that ran");
                if let Err(e) = same_bits(&portable, &fast) {
                    return Err(TestCaseError::fail(format!("{e} ({threads} threads)")));
                }
            }
        }
    }
}

#[test]
fn the_kernels_agree_where_the_target_binds() {
    // US06 twice from 30 %: the trip ends on the target, the boundary line binds.
    let mut cfg = VehicleConfig::builtin();
    cfg.battery.soc_init = 0.30;
    let model = Model::new(Vehicle::from_config(cfg).unwrap());
    let c = emsbench::cycle::resolve("us06*2").unwrap();
    let p = Problem::build(&model, &c, 0.002).unwrap();
    let s = DpSettings {
        soc_step: 0.002,
        ..DpSettings::default()
    };
    let portable = solve_on(&p, &s, Kernel::Portable, 1);
    assert_eq!(portable.status, DpStatus::Optimal);
    let end = *portable.soc.last().unwrap();
    assert!((end - 0.2).abs() < 2e-3, "the target binds: SoC_N {end}");
    let kernels = Kernel::available_kernels();
    if kernels.len() == 1 {
        eprintln!("note: no vector kernel on this CPU; only the portable loop ran");
    }
    for k in kernels {
        same_bits(&portable, &solve_on(&p, &s, k, 2)).unwrap();
    }
}

#[test]
fn the_best_kernel_is_the_default_and_a_missing_one_is_refused() {
    let model = Model::new(Vehicle::builtin());
    let c = emsbench::cycle::builtin("us06").unwrap();
    let p = Problem::build(&model, &c, 0.01).unwrap();
    let s = DpSettings {
        soc_step: 0.01,
        ..DpSettings::default()
    };
    // (EMSBENCH_SIMD may force one when the suite runs: then that one.)
    let expected = Kernel::from_env().unwrap().unwrap_or_else(Kernel::best);
    assert_eq!(solve_dp(&p, &s, &|_| {}).unwrap().kernel, expected);
    #[cfg(target_arch = "x86_64")]
    {
        assert!(Kernel::available_kernels().contains(&Kernel::Portable));
        let err = solve_dp(
            &p,
            &DpSettings {
                kernel: Some(Kernel::Neon),
                ..s.clone()
            },
            &|_| {},
        )
        .unwrap_err();
        assert!(matches!(err, DpError::Kernel(_)), "{err}");
        let msg = err.to_string();
        assert!(msg.contains("neon") && msg.contains("AArch64"), "{msg}");
    }
    for k in Kernel::ALL {
        assert_eq!(Kernel::parse(k.name()).unwrap(), k);
    }
    assert!(Kernel::parse("sse9")
        .unwrap_err()
        .to_string()
        .contains("portable, avx2"));
}
