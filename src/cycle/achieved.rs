//! The trace a car achieved where it could not follow its cycle (a trace miss,
//! as FASTSim 3 books it): the same sample times and grades, lower speeds where
//! the powertrain could not give the demand, and what was missed.
//!
//! The achieved cycle is computed once per vehicle and cycle by the model
//! (`Model::follow`) and every solver and strategy runs on it, so their gaps
//! stay comparable; the cycle carries its [`TraceMiss`] so that every metric
//! can say the trace was missed and by how much.

use super::DriveCycle;

/// What a car missed of its target trace.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceMiss {
    /// The target's sample speeds [m/s] (the cycle as given).
    pub target_speed_mps: Vec<f64>,
    /// The target's distance `Σ v·dt` \[m\].
    pub target_distance_m: f64,
    /// Steps whose target could not be met (their end speed is below the
    /// target's).
    pub steps_missed: usize,
    /// Start time of the first step missed \[s\].
    pub first_missed_time_s: f64,
    /// Largest shortfall of a sample's speed below its target [m/s].
    pub max_speed_shortfall_mps: f64,
}

impl DriveCycle {
    /// The trace a car achieved on this cycle: the given sample speeds (same
    /// length, each ≥ 0 and finite, none above its target), the same times,
    /// grades, name and estimate (a causal strategy was told the target's
    /// distance), and what it missed. `steps_missed` and `first_missed_time_s`
    /// are the caller's (which steps could not be met is the powertrain's).
    pub fn achieved(
        &self,
        speed_mps: Vec<f64>,
        steps_missed: usize,
        first_missed_time_s: f64,
    ) -> DriveCycle {
        debug_assert_eq!(speed_mps.len(), self.speed_mps.len());
        debug_assert!(speed_mps.iter().all(|v| v.is_finite() && *v >= 0.0));
        let max_speed_shortfall_mps = self
            .speed_mps
            .iter()
            .zip(&speed_mps)
            .map(|(t, a)| t - a)
            .fold(0.0, f64::max);
        let miss = TraceMiss {
            target_speed_mps: self.speed_mps.clone(),
            target_distance_m: self.distance_m(),
            steps_missed,
            first_missed_time_s,
            max_speed_shortfall_mps,
        };
        DriveCycle {
            name: self.name.clone(),
            time_s: self.time_s.clone(),
            speed_mps,
            grade: self.grade.clone(),
            estimated_distance_m: self.estimated_distance_m,
            trace_miss: Some(Box::new(miss)),
        }
    }

    /// What this cycle missed of its target, if it is an achieved trace that
    /// fell behind (`None`: the cycle as given, followed).
    pub fn trace_miss(&self) -> Option<&TraceMiss> {
        self.trace_miss.as_deref()
    }

    /// The target distance less the achieved one \[m\] (0 for a cycle that was
    /// followed).
    pub fn distance_deficit_m(&self) -> f64 {
        self.trace_miss()
            .map_or(0.0, |m| m.target_distance_m - self.distance_m())
    }

    /// One line on a trace miss (the deficit, the steps and the first time
    /// missed), as every command and the Python package say it; `None` for a
    /// cycle that was followed.
    pub fn trace_miss_line(&self) -> Option<String> {
        self.trace_miss().map(|m| {
            format!(
                "trace missed on `{}`: {} steps from t = {:.0} s, {:.3} km short of {:.3} km (speed up to {:.1} km/h below the trace)",
                self.name(),
                m.steps_missed,
                m.first_missed_time_s,
                self.distance_deficit_m() / 1e3,
                m.target_distance_m / 1e3,
                m.max_speed_shortfall_mps * 3.6
            )
        })
    }
}
