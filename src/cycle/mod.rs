//! Drive cycles: speed (and grade) against time, the step convention of the model,
//! composition (repeat, concatenate), built-in cycles and thesis-like trips.
//!
//! A cycle is samples `(t_k, v_k, θ_k)`, k = 0..N. Step k covers `[t_k, t_{k+1}]`
//! with `dt = t_{k+1} − t_k`, mean speed `v = (v_k + v_{k+1})/2`, acceleration
//! `a = (v_{k+1} − v_k)/dt` and grade `(θ_k + θ_{k+1})/2`. Distance is `Σ v·dt`
//! (the trapezoid rule on the samples). Non-uniform `dt` is supported throughout.
//!
//! [`synth`] generates cycles like given ones (a Markov chain over speed ×
//! acceleration); [`stats`] holds the statistics they are validated on.

mod achieved;
mod builtin;
mod load;
pub mod stats;
pub mod synth;

pub use achieved::TraceMiss;
pub use builtin::{builtin, builtin_names, nedc, trip_names, TripSpec, TRIPS};
pub use load::{load_csv, parse_csv};

use crate::error::CycleError;

/// Shortest time step between two samples \[s\]: 1 ms.
pub const MIN_DT_S: f64 = 1e-3;

/// Largest |time| of a sample \[s\] (31 years).
pub const MAX_TIME_S: f64 = 1e9;

/// Largest speed \[m/s\] (540 km/h).
pub const MAX_SPEED_MPS: f64 = 150.0;

/// Largest |grade| (rise over run) accepted: 50 % is steeper than any public road.
pub const MAX_GRADE: f64 = 0.5;

/// A drive cycle with the distance a causal strategy is told to expect.
///
/// The fields are private so that every cycle satisfies the invariants that
/// [`DriveCycle::new`] checks (at least two samples, time strictly increasing,
/// finite speeds ≥ 0, |grade| ≤ [`MAX_GRADE`], at most [`MAX_STEPS`] steps); read
/// them through the accessors.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveCycle {
    name: String,
    time_s: Vec<f64>,
    speed_mps: Vec<f64>,
    grade: Vec<f64>,
    estimated_distance_m: f64,
    /// Set on an achieved trace that fell behind its target ([`TraceMiss`]).
    trace_miss: Option<Box<TraceMiss>>,
}

/// Kinematics of one step `[t_k, t_{k+1}]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepKinematics {
    /// Step length \[s\].
    pub dt_s: f64,
    /// Mean speed over the step [m/s].
    pub speed_mps: f64,
    /// Acceleration over the step [m/s²].
    pub accel_mps2: f64,
    /// Mean grade over the step, rise over run [-].
    pub grade: f64,
}

impl DriveCycle {
    /// Builds a cycle and checks it: at least two samples, finite values, time
    /// strictly increasing, speed ≥ 0, |grade| ≤ [`MAX_GRADE`]. The estimated distance
    /// is set to the true distance.
    pub fn new(
        name: impl Into<String>,
        time_s: Vec<f64>,
        speed_mps: Vec<f64>,
        grade: Option<Vec<f64>>,
    ) -> Result<Self, CycleError> {
        let name = name.into();
        let n = time_s.len();
        let grade = grade.unwrap_or_else(|| vec![0.0; n]);
        if speed_mps.len() != n || grade.len() != n {
            return Err(CycleError::Malformed {
                file: name,
                line: 0,
                message: format!(
                    "time, speed and grade have different lengths ({n}, {}, {})",
                    speed_mps.len(),
                    grade.len()
                ),
            });
        }
        if n < 2 {
            return Err(CycleError::TooShort {
                file: name,
                rows: n,
            });
        }
        // Sample k is reported as "line k + 2": header on line 1, as in a CSV file.
        for k in 0..n {
            let line = k as u64 + 2;
            for (column, value) in [
                ("time_s", time_s[k]),
                ("speed_mps", speed_mps[k]),
                ("grade", grade[k]),
            ] {
                if !value.is_finite() {
                    return Err(CycleError::NotFinite {
                        file: name,
                        line,
                        column: column.into(),
                        value: value.to_string(),
                    });
                }
            }
            for (what, value, limit) in [
                ("time", time_s[k].abs(), MAX_TIME_S),
                ("speed", speed_mps[k], MAX_SPEED_MPS),
            ] {
                if value > limit {
                    return Err(CycleError::OutOfRange {
                        file: name,
                        line,
                        what,
                        value,
                        limit,
                    });
                }
            }
            if speed_mps[k] < 0.0 {
                return Err(CycleError::NegativeSpeed {
                    file: name,
                    line,
                    column: "speed_mps".into(),
                    value: format!("{} m/s", speed_mps[k]),
                });
            }
            if grade[k].abs() > MAX_GRADE {
                return Err(CycleError::GradeOutOfRange {
                    file: name,
                    line,
                    value: grade[k],
                });
            }
            if k > 0 && time_s[k] <= time_s[k - 1] {
                return Err(CycleError::TimeNotIncreasing {
                    file: name,
                    line,
                    time_s: time_s[k],
                    previous_s: time_s[k - 1],
                });
            }
            // A step of a microsecond between finite speeds makes an
            // acceleration no powertrain has, or an infinite one.
            if k > 0 && time_s[k] - time_s[k - 1] < MIN_DT_S {
                return Err(CycleError::TimeStepTooShort {
                    file: name,
                    line,
                    time_s: time_s[k],
                    previous_s: time_s[k - 1],
                    min_dt_s: MIN_DT_S,
                });
            }
        }
        let mut cycle = DriveCycle {
            name,
            time_s,
            speed_mps,
            grade,
            estimated_distance_m: 0.0,
            trace_miss: None,
        };
        cycle.estimated_distance_m = cycle.distance_m();
        Ok(cycle)
    }

    /// Name used in reports (built-in name or file stem).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Sample times, strictly increasing \[s\].
    pub fn time_s(&self) -> &[f64] {
        &self.time_s
    }

    /// Sample speeds, ≥ 0 [m/s].
    pub fn speed_mps(&self) -> &[f64] {
        &self.speed_mps
    }

    /// Road grade per sample as rise over run [-].
    pub fn grade(&self) -> &[f64] {
        &self.grade
    }

    /// The trip's estimated distance given to causal strategies \[m\]. For a single
    /// cycle it is the true distance; the thesis-like trips carry the thesis's
    /// (under)estimate.
    pub fn estimated_distance_m(&self) -> f64 {
        self.estimated_distance_m
    }

    /// Number of steps N (one less than the number of samples).
    pub fn steps(&self) -> usize {
        self.time_s.len() - 1
    }

    /// Kinematics of step `k` (0 ≤ k < N).
    pub fn step(&self, k: usize) -> StepKinematics {
        let dt_s = self.time_s[k + 1] - self.time_s[k];
        let (v0, v1) = (self.speed_mps[k], self.speed_mps[k + 1]);
        StepKinematics {
            dt_s,
            speed_mps: 0.5 * (v0 + v1),
            accel_mps2: (v1 - v0) / dt_s,
            grade: 0.5 * (self.grade[k] + self.grade[k + 1]),
        }
    }

    /// Duration `t_N − t_0` \[s\].
    pub fn duration_s(&self) -> f64 {
        self.time_s[self.steps()] - self.time_s[0]
    }

    /// Distance `Σ v·dt` \[m\].
    pub fn distance_m(&self) -> f64 {
        (0..self.steps())
            .map(|k| self.step(k))
            .map(|s| s.speed_mps * s.dt_s)
            .sum()
    }

    /// Highest sample speed [m/s].
    pub fn max_speed_mps(&self) -> f64 {
        self.speed_mps.iter().copied().fold(0.0, f64::max)
    }

    /// Distance over duration [m/s].
    pub fn mean_speed_mps(&self) -> f64 {
        self.distance_m() / self.duration_s()
    }

    /// Sets the distance a causal strategy is told to expect: finite and ≥ 0.
    pub fn with_estimate_m(mut self, estimated_distance_m: f64) -> Result<Self, CycleError> {
        if !(estimated_distance_m.is_finite() && estimated_distance_m >= 0.0) {
            return Err(CycleError::InvalidEstimate {
                name: self.name,
                value: estimated_distance_m,
            });
        }
        self.estimated_distance_m = estimated_distance_m;
        Ok(self)
    }

    /// Sets the name.
    pub fn with_name(mut self, name: impl Into<String>) -> Self {
        self.name = name.into();
        self
    }

    /// The cycle driven `n` times in a row (n ≥ 1), named `name*n`; refused when
    /// the result would exceed [`MAX_STEPS`] (before anything is allocated).
    pub fn repeat(&self, n: usize) -> Result<Self, CycleError> {
        let parts = vec![self; n.max(1)];
        let name = format!("{}*{}", self.name, n.max(1));
        Self::concat(&parts, name)
    }

    /// Drives the parts one after another. Where a part starts at the speed the
    /// previous one ended (all standard cycles start and end at rest), its first
    /// sample merges with the previous last one; otherwise it follows after its own
    /// first time step. The estimate is the sum of the parts' estimates.
    /// No parts, or more than [`MAX_STEPS`] steps in all, is an error.
    pub fn concat(parts: &[&DriveCycle], name: impl Into<String>) -> Result<Self, CycleError> {
        let name = name.into();
        if parts.is_empty() {
            return Err(CycleError::Empty { file: name });
        }
        let steps = parts
            .iter()
            .fold(0usize, |n, p| n.saturating_add(p.steps()));
        if steps > MAX_STEPS {
            return Err(too_long(name, steps));
        }
        let mut time_s: Vec<f64> = Vec::new();
        let mut speed_mps: Vec<f64> = Vec::new();
        let mut grade: Vec<f64> = Vec::new();
        let mut estimate = 0.0;
        for part in parts {
            estimate += part.estimated_distance_m;
            let t0 = part.time_s[0];
            let (offset, skip) = match (time_s.last(), speed_mps.last()) {
                (None, _) | (_, None) => (-t0, 0),
                (Some(&t_end), Some(&v_end)) => {
                    let same_speed = (part.speed_mps[0] - v_end).abs() <= JOIN_SPEED_TOL_MPS;
                    if same_speed {
                        (t_end - t0, 1)
                    } else {
                        (t_end - t0 + (part.time_s[1] - t0), 0)
                    }
                }
            };
            for k in skip..part.time_s.len() {
                time_s.push(part.time_s[k] + offset);
                speed_mps.push(part.speed_mps[k]);
                grade.push(part.grade[k]);
            }
        }
        Ok(DriveCycle {
            name,
            time_s,
            speed_mps,
            grade,
            estimated_distance_m: estimate,
            trace_miss: None,
        })
    }
}

/// Two speeds closer than this join without an extra step [m/s].
const JOIN_SPEED_TOL_MPS: f64 = 1e-9;

/// Resolves a cycle argument: a built-in cycle or trip name, a CSV file path, or a
/// composition such as `udds+hwfet` or `nedc*8` (parts joined with `+`, each
/// optionally repeated with `*N`).
pub fn resolve(spec: &str) -> Result<DriveCycle, CycleError> {
    let c = resolve_unchecked(spec)?;
    check_length(&c)?;
    Ok(c)
}

/// Most steps a cycle may have: 10⁶, 11.6 days at 1 Hz. The candidate tables and
/// trajectories take about 9 KB per step in the PMP shooting (measured: 880 MB peak
/// for `nedc*85`, 100 300 steps), so this keeps them under 9 GB; a longer study is
/// several cycles.
pub const MAX_STEPS: usize = 1_000_000;

fn check_length(c: &DriveCycle) -> Result<(), CycleError> {
    if c.steps() > MAX_STEPS {
        return Err(too_long(c.name.clone(), c.steps()));
    }
    Ok(())
}

fn too_long(name: String, steps: usize) -> CycleError {
    CycleError::TooLong {
        name,
        steps,
        max: MAX_STEPS,
        days: MAX_STEPS as f64 / 86_400.0,
    }
}

fn resolve_unchecked(spec: &str) -> Result<DriveCycle, CycleError> {
    let path = std::path::Path::new(spec);
    if path.is_file() {
        if builtin(spec).is_some() {
            return Err(CycleError::Ambiguous {
                name: spec.to_string(),
            });
        }
        return load_csv(path);
    }
    if path.is_dir() {
        return Err(CycleError::NotAFile {
            path: spec.to_string(),
        });
    }
    if let Some(c) = builtin(spec) {
        return Ok(c);
    }
    if spec.contains('+') || spec.contains('*') {
        let mut parts = Vec::new();
        let mut steps = 0usize;
        for part in spec.split('+') {
            let (base, times) = match part.split_once('*') {
                Some((b, n)) => {
                    let n: usize = n.trim().parse().ok().filter(|&n| n >= 1).ok_or_else(|| {
                        CycleError::BadRepeat {
                            spec: spec.to_string(),
                            part: part.trim().to_string(),
                            count: n.trim().to_string(),
                        }
                    })?;
                    (b.trim(), n)
                }
                None => (part.trim(), 1),
            };
            let c = resolve(base)?;
            // Counted before the repeat allocates anything.
            steps = steps.saturating_add(c.steps().saturating_mul(times));
            if steps > MAX_STEPS {
                return Err(too_long(spec.to_string(), steps));
            }
            parts.push(if times > 1 { c.repeat(times)? } else { c });
        }
        let refs: Vec<&DriveCycle> = parts.iter().collect();
        return DriveCycle::concat(&refs, spec);
    }
    Err(unknown(spec))
}

fn unknown(spec: &str) -> CycleError {
    let mut known: Vec<&str> = builtin_names().to_vec();
    known.extend(trip_names());
    CycleError::Unknown {
        name: spec.to_string(),
        known: known.join(", "),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> DriveCycle {
        DriveCycle::new("tri", vec![0.0, 1.0, 3.0], vec![0.0, 2.0, 0.0], None).unwrap()
    }

    #[test]
    fn step_convention_with_non_uniform_dt() {
        let c = tri();
        let s = c.step(1);
        assert_eq!(s.dt_s.to_bits(), 2.0f64.to_bits());
        assert_eq!(s.speed_mps.to_bits(), 1.0f64.to_bits());
        assert_eq!(s.accel_mps2.to_bits(), (-1.0f64).to_bits());
        // 1 s at 1 m/s + 2 s at 1 m/s.
        assert!((c.distance_m() - 3.0).abs() < 1e-12);
    }

    #[test]
    fn concat_merges_rest_and_repeat_scales() {
        let c = tri();
        let r = c.repeat(3).unwrap();
        assert_eq!(r.time_s.len(), 3 * 3 - 2);
        assert!((r.duration_s() - 9.0).abs() < 1e-12);
        assert!((r.distance_m() - 9.0).abs() < 1e-12);
        assert!((r.estimated_distance_m - 9.0).abs() < 1e-12);
    }

    #[test]
    fn concat_keeps_a_step_between_different_speeds() {
        let a = DriveCycle::new("a", vec![0.0, 1.0], vec![0.0, 5.0], None).unwrap();
        let b = DriveCycle::new("b", vec![0.0, 1.0], vec![3.0, 0.0], None).unwrap();
        let c = DriveCycle::concat(&[&a, &b], "ab").unwrap();
        assert_eq!(c.time_s, vec![0.0, 1.0, 2.0, 3.0]);
        assert_eq!(c.speed_mps, vec![0.0, 5.0, 3.0, 0.0]);
    }

    #[test]
    fn composition_spec() {
        let c = resolve("nedc*2+udds").unwrap();
        let d = 2.0 * nedc().distance_m() + builtin("udds").unwrap().distance_m();
        assert!((c.distance_m() - d).abs() < 1e-6);
        assert!(matches!(
            resolve("nedc*0"),
            Err(CycleError::BadRepeat { .. })
        ));
        assert!(matches!(
            resolve("no-such-cycle"),
            Err(CycleError::Unknown { .. })
        ));
    }
}

/// One line of the catalogue of built-in cycles and trips ([`catalogue`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CycleInfo {
    /// The name commands take.
    pub name: String,
    /// Duration \[s\].
    pub duration_s: f64,
    /// Distance \[km\].
    pub distance_km: f64,
    /// The trip-length estimate given to causal strategies \[km\].
    pub estimated_km: f64,
    /// Highest speed \[km/h\].
    pub max_speed_kmh: f64,
    /// Mean speed \[km/h\].
    pub mean_speed_kmh: f64,
    /// Steps.
    pub steps: usize,
}

/// Every built-in cycle, then every trip, with its figures (`emsbench cycles`).
pub fn catalogue() -> Vec<CycleInfo> {
    builtin_names()
        .iter()
        .copied()
        .chain(trip_names())
        .map(|n| {
            let c = builtin(n).expect("listed names are built in");
            CycleInfo {
                name: n.to_string(),
                duration_s: c.duration_s(),
                distance_km: c.distance_m() / 1e3,
                estimated_km: c.estimated_distance_m() / 1e3,
                max_speed_kmh: c.max_speed_mps() * 3.6,
                mean_speed_kmh: c.mean_speed_mps() * 3.6,
                steps: c.steps(),
            }
        })
        .collect()
}
