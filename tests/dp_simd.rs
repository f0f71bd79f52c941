//! The AVX-512 kernel of the DP against the portable loop (issue 15): random
//! cycles (hard accelerations give +∞ cells: candidates the battery cannot take),
//! random start SoC (low: the final target binds and the boundary node is used;
//! near the lower limit: edge cells), random grid steps. Both must give the same
//! bits: cost-to-go, fuel, path and the co-state along it. On a CPU without
//! AVX-512 the test says so and checks only that the portable path ran.

use emsbench::cycle::DriveCycle;
use emsbench::model::Model;
use emsbench::solver::{solve_dp, DpSettings, DpStatus, Problem};
use emsbench::vehicle::{Vehicle, VehicleConfig};
use proptest::prelude::*;

fn avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512bw")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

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

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn avx512_kernel_gives_the_portable_bits(
        accel in prop::collection::vec(-4.0f64..4.0, 40..160),
        grade in prop::collection::vec(-0.08f64..0.08, 1..8),
        soc_init in 0.105f64..0.45,
        soc_final in 0.10f64..0.40,
        step in prop::sample::select(vec![0.002, 0.0035, 0.005, 0.013, 0.05]),
        engine_state in any::<bool>(),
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
        let settings = DpSettings { soc_step: step, engine_state, ..DpSettings::default() };
        let fast = solve_dp(&p, &settings, &|_| {}).unwrap();
        let portable = solve_dp(&p, &DpSettings { simd: false, ..settings.clone() }, &|_| {}).unwrap();
        prop_assert!(!portable.simd);
        prop_assert_eq!(fast.simd, avx512(), "the kernel runs exactly where the CPU has it");
        prop_assert_eq!(&fast.status, &portable.status);
        prop_assert_eq!(fast.cost_to_go_g.to_bits(), portable.cost_to_go_g.to_bits());
        if fast.status == DpStatus::Optimal {
            prop_assert_eq!(fast.fuel_g.to_bits(), portable.fuel_g.to_bits());
            prop_assert_eq!(&fast.path, &portable.path);
            let bits = |v: &[Option<f64>]| v.iter().map(|x| x.map(f64::to_bits)).collect::<Vec<_>>();
            prop_assert_eq!(bits(&fast.lambda), bits(&portable.lambda));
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
    let a = solve_dp(&p, &s, &|_| {}).unwrap();
    let b = solve_dp(&p, &DpSettings { simd: false, ..s }, &|_| {}).unwrap();
    assert_eq!(a.status, DpStatus::Optimal);
    let end = *a.soc.last().unwrap();
    assert!((end - 0.2).abs() < 2e-3, "the target binds: SoC_N {end}");
    assert_eq!(a.simd, avx512());
    if !avx512() {
        eprintln!("note: no AVX-512 on this CPU; only the portable loop ran");
    }
    assert_eq!(a.cost_to_go_g.to_bits(), b.cost_to_go_g.to_bits());
    assert_eq!(a.fuel_g.to_bits(), b.fuel_g.to_bits());
    assert_eq!(a.path, b.path);
}
