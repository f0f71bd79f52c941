//! Synthetic drive cycles: a Markov chain over speed × acceleration states
//! fitted on source cycles, sampled with a seeded ChaCha8 stream.
//!
//! The method is the one of the driving-cycle synthesis literature: Lee &
//! Filipi (2011, Int. J. Vehicle Design 57(1), "Synthesis of real-world driving
//! cycles using stochastic process and statistical methodology") and Gong et
//! al. (2011, SAE 2011-01-0800, "Markov chain based driving cycle synthesis")
//! model the speed profile as a first-order Markov chain whose state is the
//! pair (speed, acceleration), with the transition probabilities counted on
//! recorded trips; Nyberg, Frisk & Nielsen (2016, IEEE Trans. Veh. Technol.
//! 65(6)) validate such cycles by their statistics and speed–acceleration
//! distribution, as [`validate`] does here.
//!
//! Here the state at second k is (the speed bin of `v_k`, the acceleration bin
//! of `a_k = v_k − v_{k−1}`); the speed bin 0 is standstill. From the sources,
//! every state keeps the accelerations that followed it (`a_{k+1}`); sampling
//! one of them uniformly is sampling the chain's transition with the
//! within-bin detail of the data (no bin centres, so the acceleration values
//! are ones drivers made). The speed is integrated, `v_{k+1} = v_k + a_{k+1}`,
//! so speed and acceleration always agree. A state the sources never visit
//! takes the nearest visited state's transitions.
//!
//! Physically plausible by construction: accelerations stay within the
//! sources' extremes, the jerk `|a_{k+1} − a_k|` within the sources' largest,
//! the speed within `[0, v_max]` of the sources; a cycle starts at rest, and
//! once the asked duration is reached it brakes (at most
//! [`END_DECEL_MPS2`], jerk-limited) to a stop, so it ends at rest.
//!
//! Deterministic: the seed fixes the ChaCha8 stream (RFC 7539's cipher, 8
//! rounds, from the `chacha20` crate), the stream fixes every draw (an index
//! by the 128-bit multiply of a 64-bit word), and the arithmetic is `+ − ×`
//! and comparisons of f64: the same seed gives the same cycle bit for bit on
//! every machine.

use chacha20::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use serde::Serialize;

use super::stats::{safd_distance, stats, CycleStats};
use super::DriveCycle;
use crate::error::CycleError;

/// Speed bin of the chain's state [m/s] (9 km/h).
pub const SPEED_BIN_MPS: f64 = 2.5;

/// Acceleration bin of the chain's state [m/s²].
pub const ACCEL_BIN_MPS2: f64 = 0.25;

/// Below this a sample is standstill [m/s]: the chain's speed bin 0, and a
/// decelerating sample below it stops.
pub const STOP_SPEED_MPS: f64 = 0.1;

/// The deceleration of the final stop [m/s²] (a calm stop, the order of the
/// standard cycles' mean deceleration).
pub const END_DECEL_MPS2: f64 = 1.0;

/// Accelerations of the chain's bins span ±this [m/s²] (beyond: the edge bin).
const ACCEL_SPAN_MPS2: f64 = 5.0;

/// Longest cycle the generator makes \[min\] (a week at 1 Hz is beyond any use).
pub const MAX_MINUTES: f64 = 10_080.0;

/// A Markov chain over speed × acceleration, fitted on source cycles.
#[derive(Debug, Clone)]
pub struct MarkovCycleModel {
    sources: Vec<String>,
    speed_bins: usize,
    accel_bins: usize,
    /// Per state: the accelerations that followed it in the sources.
    next: Vec<Vec<f64>>,
    /// Per state: the state whose transitions it uses (itself when visited).
    use_state: Vec<usize>,
    a_min: f64,
    a_max: f64,
    jerk_max: f64,
    v_max: f64,
}

/// Samples of `c` at 1 Hz (linear interpolation; the bundled cycles are 1 Hz
/// already and pass unchanged).
fn one_hertz(c: &DriveCycle) -> Vec<f64> {
    let (t, v) = (c.time_s(), c.speed_mps());
    let n = c.duration_s().floor() as usize;
    let mut out = Vec::with_capacity(n + 1);
    let mut j = 0;
    for k in 0..=n {
        let tk = t[0] + k as f64;
        while j + 1 < t.len() - 1 && t[j + 1] <= tk {
            j += 1;
        }
        let w = ((tk - t[j]) / (t[j + 1] - t[j])).clamp(0.0, 1.0);
        out.push(v[j] + w * (v[j + 1] - v[j]));
    }
    out
}

impl MarkovCycleModel {
    /// Fits the chain on `sources` (each resampled to 1 Hz).
    pub fn fit(sources: &[DriveCycle]) -> Result<Self, CycleError> {
        let bad = |m: String| CycleError::Generator(m);
        if sources.is_empty() {
            return Err(bad("no source cycle to fit the chain on".into()));
        }
        let series: Vec<Vec<f64>> = sources.iter().map(one_hertz).collect();
        let v_max = series.iter().flatten().copied().fold(0.0, f64::max);
        if v_max < 1.0 {
            return Err(bad(format!(
                "the source cycles ({}) never move faster than 1 m/s: nothing to learn a drive from",
                names(sources)
            )));
        }
        let speed_bins = 2 + (v_max / SPEED_BIN_MPS).floor() as usize;
        let accel_bins = (2.0 * ACCEL_SPAN_MPS2 / ACCEL_BIN_MPS2).round() as usize;
        let mut m = MarkovCycleModel {
            sources: sources.iter().map(|c| c.name().to_string()).collect(),
            speed_bins,
            accel_bins,
            next: vec![Vec::new(); speed_bins * accel_bins],
            use_state: Vec::new(),
            a_min: 0.0,
            a_max: 0.0,
            jerk_max: 0.0,
            v_max,
        };
        for v in &series {
            // State k (k ≥ 1) is (v_k, a_k); it is followed by a_{k+1}. The
            // first sample is state (v_0, 0): a cycle starts from rest.
            let mut a_prev = 0.0;
            for k in 0..v.len().saturating_sub(1) {
                let a = v[k + 1] - v[k];
                let s = m.state(v[k], a_prev);
                m.next[s].push(a);
                m.a_min = m.a_min.min(a);
                m.a_max = m.a_max.max(a);
                if k > 0 {
                    m.jerk_max = m.jerk_max.max((a - a_prev).abs());
                }
                a_prev = a;
            }
        }
        let visited: Vec<usize> = (0..m.next.len())
            .filter(|&s| !m.next[s].is_empty())
            .collect();
        // The nearest visited state, one speed bin weighing as two
        // acceleration bins (5 km/h ~ 0.5 m/s² of difference in behaviour);
        // ties to the lower index, so the choice is fixed.
        m.use_state = (0..m.next.len())
            .map(|s| {
                let (iv, ia) = (s / accel_bins, s % accel_bins);
                *visited
                    .iter()
                    .min_by_key(|&&t| {
                        let (jv, ja) = (t / accel_bins, t % accel_bins);
                        2 * iv.abs_diff(jv) + ia.abs_diff(ja)
                    })
                    .expect("a source that moves visits states")
            })
            .collect();
        // A chain that can accelerate must be able to stop in a bounded time.
        m.jerk_max = m.jerk_max.max(ACCEL_BIN_MPS2);
        Ok(m)
    }

    /// The names of the source cycles.
    pub fn sources(&self) -> &[String] {
        &self.sources
    }

    fn state(&self, v: f64, a: f64) -> usize {
        let iv = if v < STOP_SPEED_MPS {
            0
        } else {
            (1 + (v / SPEED_BIN_MPS).floor() as usize).min(self.speed_bins - 1)
        };
        let ia = ((a + ACCEL_SPAN_MPS2) / ACCEL_BIN_MPS2)
            .floor()
            .clamp(0.0, (self.accel_bins - 1) as f64) as usize;
        iv * self.accel_bins + ia
    }

    /// A cycle of about `minutes` minutes at 1 Hz from `seed`: the chain until
    /// then, and the stop after it. Named `name`.
    pub fn generate(&self, seed: u64, minutes: f64, name: &str) -> Result<DriveCycle, CycleError> {
        if !(minutes.is_finite() && minutes > 0.0 && minutes <= MAX_MINUTES) {
            return Err(CycleError::Generator(format!(
                "--minutes {minutes}: give a duration above 0 and at most {MAX_MINUTES} (a week)"
            )));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let drive_s = (minutes * 60.0).round().max(1.0) as usize;
        let mut speed = vec![0.0];
        let (mut v, mut a) = (0.0f64, 0.0f64);
        let mut k = 0usize;
        while k < drive_s || v > 0.0 {
            let options = &self.next[self.use_state[self.state(v, a)]];
            // The index of one option: the high word of a 64 × n product
            // (Lemire's multiply), fixed for a given stream.
            let pick = ((u128::from(rng.next_u64()) * options.len() as u128) >> 64) as usize;
            let mut a_next = options[pick];
            if k >= drive_s {
                a_next = a_next.min(-END_DECEL_MPS2.min(v));
            }
            let lo = (a - self.jerk_max).max(self.a_min);
            let hi = (a + self.jerk_max).min(self.a_max);
            a_next = a_next.clamp(lo, hi);
            if k >= drive_s && v <= END_DECEL_MPS2 && v + a_next > 0.0 {
                // The last second of the stop: to rest, whatever the jerk
                // (at most 1 m/s² of it).
                a_next = -v;
            }
            let mut v_next = (v + a_next).min(self.v_max);
            // A decelerating car below the stop threshold stops (where that
            // keeps within the deceleration bound).
            if v_next < STOP_SPEED_MPS && a_next < 0.0 && -v >= self.a_min || v_next < 0.0 {
                v_next = 0.0;
            }
            a = v_next - v;
            v = v_next;
            speed.push(v);
            k += 1;
            if speed.len() > super::MAX_STEPS {
                return Err(CycleError::Generator(
                    "the final stop did not come within the longest cycle".into(),
                ));
            }
        }
        let time: Vec<f64> = (0..speed.len()).map(|k| k as f64).collect();
        DriveCycle::new(name, time, speed, None)
    }
}

fn names(c: &[DriveCycle]) -> String {
    c.iter().map(|c| c.name()).collect::<Vec<_>>().join(", ")
}

/// The name of a generated cycle: `synth-SOURCES-sSEED`.
pub fn synth_name(sources: &[String], seed: u64) -> String {
    format!("synth-{}-s{seed}", sources.join("+"))
}

/// Fits on the cycles named by `like` (names, files, compositions:
/// [`super::resolve`]) and generates the cycle of `seed`.
pub fn generate(like: &[String], seed: u64, minutes: f64) -> Result<DriveCycle, CycleError> {
    let sources = like
        .iter()
        .map(|s| super::resolve(s))
        .collect::<Result<Vec<_>, _>>()?;
    let m = MarkovCycleModel::fit(&sources)?;
    m.generate(seed, minutes, &synth_name(like, seed))
}

/// One row of the validation: a generated cycle's statistics beside its
/// source's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ValidationRow {
    /// The source cycle.
    pub source: String,
    /// The seed (`None`: the source's own row).
    pub seed: Option<u64>,
    /// Duration \[s\].
    pub duration_s: f64,
    /// The statistics.
    pub stats: CycleStats,
    /// The SAFD's total-variation distance to the source's (0 on its row).
    pub safd_distance: f64,
}

/// The validation table: per source, its own row and one per seed of a cycle
/// generated from it alone, as long as it.
pub fn validate(sources: &[String], seeds: &[u64]) -> Result<Vec<ValidationRow>, CycleError> {
    let mut rows = Vec::new();
    for name in sources {
        let src = super::resolve(name)?;
        let m = MarkovCycleModel::fit(std::slice::from_ref(&src))?;
        rows.push(ValidationRow {
            source: name.clone(),
            seed: None,
            duration_s: src.duration_s(),
            stats: stats(&src),
            safd_distance: 0.0,
        });
        for &seed in seeds {
            let g = m.generate(
                seed,
                src.duration_s() / 60.0,
                &synth_name(std::slice::from_ref(name), seed),
            )?;
            rows.push(ValidationRow {
                source: name.clone(),
                seed: Some(seed),
                duration_s: g.duration_s(),
                stats: stats(&g),
                safd_distance: safd_distance(&g, &src),
            });
        }
    }
    Ok(rows)
}

/// The source cycles of the validation table: city, a European city, highway
/// and the WLTC's mix.
pub const VALIDATION_SOURCES: [&str; 4] = ["udds", "artemis-urban", "hwfet", "wltc3b"];
