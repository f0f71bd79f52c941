//! The statistics a synthetic cycle is validated on against its source: the
//! characteristic parameters of the driving-cycle literature (mean speed, share
//! of idle, RMS acceleration, relative positive acceleration; André 2004, Lee &
//! Filipi 2011) and the speed–acceleration frequency distribution (SAFD), whose
//! distance between two cycles is the total-variation distance of the two
//! normalised histograms.

use std::collections::BTreeMap;

use serde::Serialize;

use super::DriveCycle;

/// A step whose mean speed is below this is idle [m/s] (0.36 km/h: creeping
/// in a queue counts as driving).
pub const IDLE_SPEED_MPS: f64 = 0.1;

/// Speed bin of the SAFD [m/s] (9 km/h).
pub const SAFD_SPEED_BIN_MPS: f64 = 2.5;

/// Acceleration bin of the SAFD [m/s²].
pub const SAFD_ACCEL_BIN_MPS2: f64 = 0.5;

/// The statistics of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CycleStats {
    /// Distance over duration [m/s].
    pub mean_speed_mps: f64,
    /// Share of the time spent idle (steps with a mean speed below
    /// [`IDLE_SPEED_MPS`]) [-].
    pub idle_share: f64,
    /// `sqrt(Σ a²·dt / T)` over every step [m/s²].
    pub rms_accel_mps2: f64,
    /// Relative positive acceleration `Σ v·max(a, 0)·dt / distance` [m/s²].
    pub rpa_mps2: f64,
}

/// The statistics of `c`.
pub fn stats(c: &DriveCycle) -> CycleStats {
    let (mut idle_s, mut a2, mut va) = (0.0, 0.0, 0.0);
    for k in 0..c.steps() {
        let s = c.step(k);
        if s.speed_mps < IDLE_SPEED_MPS {
            idle_s += s.dt_s;
        }
        a2 += s.accel_mps2 * s.accel_mps2 * s.dt_s;
        va += s.speed_mps * s.accel_mps2.max(0.0) * s.dt_s;
    }
    let t = c.duration_s();
    let d = c.distance_m();
    CycleStats {
        mean_speed_mps: d / t,
        idle_share: idle_s / t,
        rms_accel_mps2: (a2 / t).sqrt(),
        rpa_mps2: if d > 0.0 { va / d } else { 0.0 },
    }
}

/// The speed–acceleration frequency distribution of `c`: the share of time
/// in each (speed bin, acceleration bin) cell, keyed by the bins' indices.
pub fn safd(c: &DriveCycle) -> BTreeMap<(i64, i64), f64> {
    let mut h = BTreeMap::new();
    let t = c.duration_s();
    for k in 0..c.steps() {
        let s = c.step(k);
        let key = (
            (s.speed_mps / SAFD_SPEED_BIN_MPS).floor() as i64,
            (s.accel_mps2 / SAFD_ACCEL_BIN_MPS2).floor() as i64,
        );
        *h.entry(key).or_insert(0.0) += s.dt_s / t;
    }
    h
}

/// The total-variation distance `½ Σ |p − q|` of two cycles' SAFDs: 0 for the
/// same distribution, 1 for two that share no cell.
pub fn safd_distance(a: &DriveCycle, b: &DriveCycle) -> f64 {
    let (p, q) = (safd(a), safd(b));
    let mut keys: Vec<&(i64, i64)> = p.keys().chain(q.keys()).collect();
    keys.sort();
    keys.dedup();
    0.5 * keys
        .into_iter()
        .map(|k| (p.get(k).unwrap_or(&0.0) - q.get(k).unwrap_or(&0.0)).abs())
        .sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trapezoid_has_the_figures_by_hand() {
        // 10 s idle, 10 s at +1 m/s², 10 s at 10 m/s, 10 s at −1 m/s².
        let mut v = vec![0.0; 11];
        v.extend((1..=10).map(f64::from));
        v.extend(std::iter::repeat_n(10.0, 10));
        v.extend((0..10).rev().map(f64::from));
        let t: Vec<f64> = (0..v.len()).map(|k| k as f64).collect();
        let c = DriveCycle::new("trapezoid", t, v, None).unwrap();
        let s = stats(&c);
        assert!((c.duration_s() - 40.0).abs() < 1e-12);
        assert!((s.idle_share - 0.25).abs() < 1e-12, "{s:?}");
        assert!((s.rms_accel_mps2 - 0.5f64.sqrt()).abs() < 1e-12);
        // Σ v·a·dt over the ramp up = 0.5 + 1.5 + … + 9.5 = 50; distance 200 m.
        assert!((s.rpa_mps2 - 50.0 / 200.0).abs() < 1e-12, "{s:?}");
        assert!(safd_distance(&c, &c).abs() < 1e-15);
    }
}
