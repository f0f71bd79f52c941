//! The cycle generator (issue 34): deterministic for a seed, physically
//! plausible, and its cycles' statistics near their source's, within named
//! tolerances; the command line writes what the library generates.

mod common;

use emsbench::cycle::{self, stats, synth};
use sha2::{Digest, Sha256};

/// Seeds of the statistics test (the validation table's, docs/).
const SEEDS: std::ops::RangeInclusive<u64> = 1..=10;

/// Mean speed over the seeds within this share of the source's [-].
const MEAN_SPEED_REL_TOL: f64 = 0.20;
/// Idle share over the seeds within this of the source's [-] (5 points).
const IDLE_SHARE_ABS_TOL: f64 = 0.05;
/// RMS acceleration over the seeds within this share of the source's [-].
const RMS_ACCEL_REL_TOL: f64 = 0.30;
/// Relative positive acceleration over the seeds within this share [-].
const RPA_REL_TOL: f64 = 0.20;
/// The SAFD distance to the source, mean over the seeds, at most this.
const SAFD_MEAN_TOL: f64 = 0.35;
/// The SAFD distance of any one cycle at most this (1 = nothing shared).
const SAFD_ONE_TOL: f64 = 0.5;

fn cycle_bits(c: &cycle::DriveCycle) -> Vec<u64> {
    c.speed_mps().iter().map(|v| v.to_bits()).collect()
}

#[test]
fn the_same_seed_gives_the_same_bits_and_another_seed_another_cycle() {
    let like = ["udds".to_string(), "artemis-urban".to_string()];
    let a = synth::generate(&like, 42, 30.0).unwrap();
    let b = synth::generate(&like, 42, 30.0).unwrap();
    let c = synth::generate(&like, 43, 30.0).unwrap();
    assert_eq!(cycle_bits(&a), cycle_bits(&b));
    assert_ne!(cycle_bits(&a), cycle_bits(&c));
    assert_eq!(a.name(), "synth-udds+artemis-urban-s42");
    // Bit-identical across machines: the stream (ChaCha8) and the arithmetic
    // are fixed, so the digest of the speeds is a constant. It changes only
    // when the generator does (then the docs' table is regenerated too).
    let mut h = Sha256::new();
    for bits in cycle_bits(&a) {
        h.update(bits.to_le_bytes());
    }
    let digest: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!((a.steps(), &digest[..16]), (GOLDEN_STEPS, GOLDEN_DIGEST));
}

const GOLDEN_STEPS: usize = 1804;
const GOLDEN_DIGEST: &str = "db461a8030ff3f33";

/// Stops before the last sample: a moving sample followed by rest.
fn internal_stops(v: &[f64]) -> usize {
    v[..v.len() - 1]
        .windows(2)
        .filter(|w| w[0] > 0.0 && w[1] == 0.0)
        .count()
}

#[test]
fn generated_cycles_start_and_end_at_rest_within_the_sources_bounds() {
    for name in synth::VALIDATION_SOURCES {
        let src = cycle::resolve(name).unwrap();
        let v = src.speed_mps();
        let a: Vec<f64> = v.windows(2).map(|w| w[1] - w[0]).collect();
        let (a_min, a_max) = (
            a.iter().copied().fold(0.0, f64::min),
            a.iter().copied().fold(0.0, f64::max),
        );
        let jerk = a
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        for seed in SEEDS {
            let g = synth::generate(&[name.to_string()], seed, 20.0).unwrap();
            let gv = g.speed_mps();
            assert_eq!((gv[0], gv[gv.len() - 1]), (0.0, 0.0), "{name} {seed}");
            assert!(g.duration_s() >= 1200.0, "{name} {seed}");
            assert!(g
                .time_s()
                .windows(2)
                .all(|w| (w[1] - w[0]).to_bits() == 1f64.to_bits()));
            let ga: Vec<f64> = gv.windows(2).map(|w| w[1] - w[0]).collect();
            let eps = 1e-9;
            assert!(
                ga.iter().all(|&x| x >= a_min - eps && x <= a_max + eps),
                "{name} {seed}: acceleration outside [{a_min}, {a_max}]"
            );
            // The jerk bound holds but where a decelerating speed below the
            // stop threshold snaps to rest, and at the final stop's last
            // second (both change the acceleration by at most 1 m/s² more).
            let n = ga.len();
            for k in 1..n {
                let j = (ga[k] - ga[k - 1]).abs();
                let snapped = gv[k + 1] == 0.0;
                let bound = if snapped {
                    jerk + synth::END_DECEL_MPS2
                } else {
                    jerk
                };
                assert!(
                    j <= bound + eps,
                    "{name} {seed}: jerk {j} at {k} beyond {bound}"
                );
            }
            assert!(
                gv.iter().all(|&x| x <= src.max_speed_mps()),
                "{name} {seed}"
            );
            // Stops inside the cycle, not only at its end, like a source
            // that stops (all but hwfet).
            if internal_stops(v) >= 3 {
                assert!(
                    internal_stops(gv) >= 1,
                    "{name} {seed}: no stop before the end"
                );
            }
        }
    }
}

#[test]
fn generated_statistics_are_near_the_sources() {
    let seeds: Vec<u64> = SEEDS.collect();
    let rows = synth::validate(&synth::VALIDATION_SOURCES.map(String::from), &seeds).unwrap();
    assert_eq!(rows.len(), 4 * (1 + seeds.len()));
    for chunk in rows.chunks(1 + seeds.len()) {
        let (src, gen) = (&chunk[0], &chunk[1..]);
        assert_eq!(src.seed, None);
        let n = gen.len() as f64;
        let mean = |f: &dyn Fn(&stats::CycleStats) -> f64| {
            gen.iter().map(|r| f(&r.stats)).sum::<f64>() / n
        };
        let rel = |g: f64, s: f64| (g - s).abs() / s;
        let s = &src.stats;
        let name = &src.source;
        let v = mean(&|x| x.mean_speed_mps);
        assert!(
            rel(v, s.mean_speed_mps) <= MEAN_SPEED_REL_TOL,
            "{name}: mean speed {v} vs {}",
            s.mean_speed_mps
        );
        let idle = mean(&|x| x.idle_share);
        assert!(
            (idle - s.idle_share).abs() <= IDLE_SHARE_ABS_TOL,
            "{name}: idle {idle} vs {}",
            s.idle_share
        );
        let rms = mean(&|x| x.rms_accel_mps2);
        assert!(
            rel(rms, s.rms_accel_mps2) <= RMS_ACCEL_REL_TOL,
            "{name}: RMS {rms} vs {}",
            s.rms_accel_mps2
        );
        let rpa = mean(&|x| x.rpa_mps2);
        assert!(
            rel(rpa, s.rpa_mps2) <= RPA_REL_TOL,
            "{name}: RPA {rpa} vs {}",
            s.rpa_mps2
        );
        let safd = gen.iter().map(|r| r.safd_distance).sum::<f64>() / n;
        assert!(safd <= SAFD_MEAN_TOL, "{name}: SAFD distance {safd}");
        for r in gen {
            assert!(
                r.safd_distance <= SAFD_ONE_TOL,
                "{name} seed {:?}: {}",
                r.seed,
                r.safd_distance
            );
        }
    }
    // A cycle against itself is at distance 0; against another source far.
    let udds = cycle::resolve("udds").unwrap();
    let hwfet = cycle::resolve("hwfet").unwrap();
    assert!(stats::safd_distance(&udds, &hwfet) > 0.5);
}

#[test]
fn the_command_writes_the_librarys_cycle_and_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("g.csv");
    let out = common::emsbench(&[
        "cycles",
        "generate",
        "--seed",
        "7",
        "--like",
        "udds,artemis-urban",
        "--minutes",
        "5",
        "-o",
        f.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let read = cycle::load_csv(&f).unwrap();
    let lib = synth::generate(&["udds".into(), "artemis-urban".into()], 7, 5.0).unwrap();
    assert_eq!(cycle_bits(&read), cycle_bits(&lib));
    common::fails_with(
        &[
            "cycles",
            "generate",
            "--seed",
            "1",
            "--like",
            "nosuch",
            "-o",
            f.to_str().unwrap(),
        ],
        "nosuch",
    );
    common::fails_with(
        &[
            "cycles",
            "generate",
            "--seed",
            "1",
            "--like",
            "udds",
            "--minutes",
            "0",
            "-o",
            f.to_str().unwrap(),
        ],
        "--minutes 0",
    );
}
