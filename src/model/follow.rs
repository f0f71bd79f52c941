//! The trace miss, as FASTSim 3 does it: where no control of the powertrain
//! meets a step's demand, the car falls behind the trace instead of the trip
//! being refused.
//!
//! FASTSim 3.1.0 (`fastsim-core/src/simdrive/mod.rs`, `SimDrive::set_ach_speed`
//! and `StepInfo::solve_for_speed` in `simdrive/roadload.rs`, with
//! `trace_miss_opts = Allow`): when the tractive power of the cycle's speed
//! exceeds the propulsion's forward power limit, it solves (Newton) for the
//! speed at the end of the step whose tractive power equals that limit, from
//! the speed the car *achieved* at the step's start; the next step again aims
//! at the cycle's own next speed from there. The car does not make up the
//! distance (that would be `Correct`, FASTSim's rendezvous driver), so it ends
//! the trip short by a distance deficit.
//!
//! Here a step's limit is not one power but the candidate table: the step is
//! met when its table is not empty. So the end speed is found by bisection
//! between 0 (decelerating to rest is braking, which the friction brakes
//! always allow) and the target, keeping the highest speed found feasible; the
//! next step starts from it toward the target's next sample, as in FASTSim.
//! Unlike FASTSim, whose limit is the battery's power at the current SoC (so
//! its achieved trace is its controller's), the speed of a missed step must
//! leave a control that does not charge the battery and one that does not
//! discharge it, so that every strategy can drive it from any SoC. The tables are SoC-independent, so the achieved trace
//! is one per vehicle and cycle, the same for every strategy and the DP.

use super::{CandidateTable, Demand, Model};
use crate::cycle::{DriveCycle, StepKinematics};
use crate::error::CannotFollow;

/// The bisection on a missed step's end speed stops when its bracket is this
/// narrow [m/s] (a micrometre per second; FASTSim 3.1.0's own Newton solve is
/// looser: `ach_speed_tol` 1e-3 relative, at most `ach_speed_max_iter` 3
/// iterations).
pub const ACH_SPEED_TOL_MPS: f64 = 1e-6;

/// Speeds tried on a missed step, evenly from rest to the target, before the
/// bisection refines between the highest that leaves a control of each sign
/// of battery power and the next.
pub const ACH_SPEED_SCAN: usize = 64;

impl Model {
    /// The trace this vehicle achieves on `cycle`: the cycle itself (a clone,
    /// no [`crate::cycle::TraceMiss`]) when every step can be met, else the
    /// achieved trace of the module's scheme with what was missed. Fails with
    /// the first step that cannot be met when the car cannot move at all: no
    /// end speed of a step is feasible, or the achieved trace covers no
    /// distance of a target that does.
    pub fn follow(&self, cycle: &DriveCycle) -> Result<DriveCycle, CannotFollow> {
        let n = cycle.steps();
        let (time, target, grade) = (cycle.time_s(), cycle.speed_mps(), cycle.grade());
        let mut table = CandidateTable::default();
        let mut ach = Vec::with_capacity(n + 1);
        ach.push(target[0]);
        let mut first: Option<CannotFollow> = None;
        let mut missed = 0usize;
        for k in 0..n {
            let kin = |v1: f64| {
                let dt_s = time[k + 1] - time[k];
                StepKinematics {
                    dt_s,
                    speed_mps: 0.5 * (ach[k] + v1),
                    accel_mps2: (v1 - ach[k]) / dt_s,
                    grade: 0.5 * (grade[k] + grade[k + 1]),
                }
            };
            let meets = |v1: f64, table: &mut CandidateTable| {
                let d = Demand::new(&self.vehicle.chassis, &kin(v1));
                self.fill_demand(d, table, k, time[k])
            };
            let err = match meets(target[k + 1], &mut table) {
                Ok(()) => {
                    ach.push(target[k + 1]);
                    continue;
                }
                Err(e) => e,
            };
            if meets(0.0, &mut table).is_err() {
                return Err(first.unwrap_or(err));
            }
            // The end speed of a missed step is one every strategy can drive
            // from any SoC of the window, where the powertrain allows it: its
            // table holds a control that does not charge the battery (usable at
            // the window's top) and one that does not discharge it (at its
            // bottom). The table's edge alone can leave one control that only
            // charges (a power-split at its limit), which a strategy near the
            // top of the window cannot take. That pair need not exist at low
            // speeds (braking to rest may only regenerate), so the highest
            // speed with it is found on a grid from the target down, then
            // refined by bisection; where no speed has it, the table's
            // emptiness alone decides, from rest up.
            let both_ways = |t: &CandidateTable| {
                t.power_w.iter().any(|p| *p >= 0.0) && t.power_w.iter().any(|p| *p <= 0.0)
            };
            let v_max = target[k + 1];
            let grid = |i: usize| v_max * i as f64 / ACH_SPEED_SCAN as f64;
            let found = (0..ACH_SPEED_SCAN)
                .rev()
                .find(|&i| meets(grid(i), &mut table).is_ok() && both_ways(&table));
            let (strict, mut lo, mut hi) = match found {
                Some(i) => (true, grid(i), grid(i + 1)),
                None => (false, 0.0, v_max),
            };
            while hi - lo > ACH_SPEED_TOL_MPS {
                let mid = 0.5 * (lo + hi);
                if meets(mid, &mut table).is_ok() && (!strict || both_ways(&table)) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            ach.push(lo);
            missed += 1;
            first.get_or_insert(err);
        }
        let Some(first) = first else {
            return Ok(cycle.clone());
        };
        let out = cycle.achieved(ach, missed, first.time_s);
        if out.distance_m() <= 0.0 && cycle.distance_m() > 0.0 {
            return Err(first);
        }
        Ok(out)
    }

    /// The cycle this vehicle drives and its candidate tables, within a memory
    /// limit \[bytes\]: the cycle itself when it can follow it (the tables
    /// built once, as [`Model::tables_within`]), else its achieved trace
    /// ([`Model::follow`]) and the tables of that.
    pub fn follow_tables(
        &self,
        cycle: &DriveCycle,
        limit_bytes: u64,
    ) -> Result<(DriveCycle, Vec<CandidateTable>), super::TablesError> {
        match self.tables_within(cycle, limit_bytes) {
            Ok(t) => Ok((cycle.clone(), t)),
            Err(super::TablesError::CannotFollow(_)) => {
                let achieved = self.follow(cycle)?;
                let tables = self.tables_within(&achieved, limit_bytes)?;
                Ok((achieved, tables))
            }
            Err(e) => Err(e),
        }
    }
}
