//! The one model every strategy and solver shares: wheel demand, the gear
//! schedule, and the per-step candidate table.
//!
//! For each step the model lists every allowed control — engine on/off, the rear
//! motor's share `u1` of the wheel torque (when braking: the share of the motor's
//! regeneration limit), the ISG level `u2` — with its fuel and battery terminal
//! power. None of it depends on SoC: the battery step
//! ([`crate::vehicle::Battery::step`]) is the only SoC-dependent part, so the table
//! is built once per step and reused by every solver.
//!
//! Power flow of the parallel-through-the-road powertrain:
//! ```text
//! fuel → engine ─┬─ clutch ─ gearbox ─ final drive → front wheels
//!        ISG ── belt                      rear motor ─ gear → rear wheels
//! battery ── ISG, rear motor, auxiliaries
//! ```
//! Definitions chosen here (where the thesis's is awkward; see the README):
//! `u2` is the ISG torque as a share of its limit at the current speed, not of the
//! crankshaft torque, so the ISG can charge when the front axle carries no torque
//! (at rest, in electric drive). Below idle speed in first gear the clutch slips
//! and the engine runs at idle speed; the slip loss is booked.

mod demand;

pub use demand::{Demand, Mode};

use rayon::prelude::*;

use crate::cycle::DriveCycle;
use crate::error::CannotFollow;
use crate::vehicle::table::Table1;
use crate::vehicle::Vehicle;

/// Engine torque below zero by at most this is rounding and is taken as zero [Nm].
const TORQUE_TOL_NM: f64 = 1e-9;

/// A control: which candidate of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Control {
    /// Engine running.
    pub engine_on: bool,
    /// Rear share of positive wheel torque; when braking, share of the motor's
    /// regeneration limit (1 = all it can, 0 = friction brakes only).
    pub u1: f64,
    /// ISG torque as a share of its limit (< 0 charges).
    pub u2: f64,
    /// Index of `u1` in its level list.
    pub i1: u16,
    /// Index of `u2` in the ISG level list.
    pub i2: u16,
}

/// Every power flow of one candidate over one step, for trajectories, plots and
/// the energy balance.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OperatingPoint {
    /// Engine running.
    pub engine_on: bool,
    /// Gear, 1-based.
    pub gear: usize,
    /// `u1` (see [`Control`]).
    pub u1: f64,
    /// `u2` (see [`Control`]).
    pub u2: f64,
    /// Engine speed [rad/s] (0 when off).
    pub engine_radps: f64,
    /// Engine brake torque \[Nm\].
    pub engine_torque_nm: f64,
    /// Fuel rate [g/s].
    pub fuel_gps: f64,
    /// Fuel power `ṁ·Q_lhv` \[W\].
    pub fuel_w: f64,
    /// Clutch slip loss \[W\].
    pub clutch_loss_w: f64,
    /// Gearbox and final-drive loss \[W\].
    pub driveline_loss_w: f64,
    /// Power at the front wheels \[W\].
    pub front_wheel_w: f64,
    /// ISG speed [rad/s].
    pub isg_radps: f64,
    /// ISG shaft torque \[Nm\] (> 0 assists).
    pub isg_torque_nm: f64,
    /// ISG electrical power \[W\].
    pub isg_el_w: f64,
    /// ISG loss \[W\].
    pub isg_loss_w: f64,
    /// Belt loss \[W\].
    pub belt_loss_w: f64,
    /// Motor speed [rad/s].
    pub em_radps: f64,
    /// Motor torque \[Nm\] (> 0 drives).
    pub em_torque_nm: f64,
    /// Motor electrical power \[W\].
    pub em_el_w: f64,
    /// Motor loss \[W\].
    pub em_loss_w: f64,
    /// Motor-gear loss \[W\].
    pub em_gear_loss_w: f64,
    /// Power at the rear wheels \[W\].
    pub rear_wheel_w: f64,
    /// Power dissipated by the friction brakes \[W\] (≥ 0).
    pub friction_brake_w: f64,
    /// Auxiliary load \[W\].
    pub aux_w: f64,
    /// Battery terminal power \[W\] (> 0 discharges).
    pub battery_w: f64,
}

/// The rear axle at one `u1` level.
#[derive(Debug, Clone, Copy)]
struct RearLevel {
    u1: f64,
    em_torque_nm: f64,
    em_el_w: f64,
    em_loss_w: f64,
    em_gear_loss_w: f64,
    rear_wheel_w: f64,
    friction_brake_w: f64,
    /// Torque the front axle must put on the gearbox input [Nm].
    crank_torque_nm: f64,
}

/// The ISG at one `u2` level (engine running).
#[derive(Debug, Clone, Copy)]
struct IsgLevel {
    u2: f64,
    torque_nm: f64,
    el_w: f64,
    loss_w: f64,
    belt_loss_w: f64,
    /// ISG torque as seen on the crankshaft [Nm].
    crank_torque_nm: f64,
}

/// Everything about a step that does not depend on the control.
#[derive(Debug, Clone, Default)]
pub struct PreparedStep {
    /// Wheel demand.
    pub demand: Demand,
    /// Standstill, traction or braking.
    pub mode: Mode,
    /// Gear, 0-based.
    pub gear: usize,
    /// Gearbox input speed in this gear [rad/s].
    pub crank_radps: f64,
    /// Engine speed when running: `max(crank, idle)` [rad/s].
    pub engine_radps: f64,
    engine_ok: bool,
    full_load_nm: f64,
    fuel_row: Table1,
    em_radps: f64,
    isg_radps: f64,
    rear: Vec<Option<RearLevel>>,
    isg: Vec<Option<IsgLevel>>,
    aux_w: f64,
    lhv_j_per_g: f64,
    driveline_eff: f64,
}

/// The candidates of one step: parallel arrays, one entry per allowed control.
#[derive(Debug, Clone, Default)]
pub struct CandidateTable {
    /// The step's control-independent data.
    pub step: PreparedStep,
    /// Fuel over the step \[g\] (without start fuel, which depends on the state).
    pub fuel_g: Vec<f64>,
    /// Battery terminal power \[W\].
    pub power_w: Vec<f64>,
    /// Engine running.
    pub engine_on: Vec<bool>,
    /// The controls.
    pub controls: Vec<Control>,
    /// Candidate index of `(engine_on, i1, i2)` at `(on·n1 + i1)·n2 + i2`, or
    /// `u16::MAX` when that control is not allowed.
    index: Vec<u16>,
}

impl CandidateTable {
    /// Bytes the table holds, its own and on the heap (capacities, not lengths).
    pub fn bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.fuel_g.capacity() * 8
            + self.power_w.capacity() * 8
            + self.engine_on.capacity()
            + self.controls.capacity() * std::mem::size_of::<Control>()
            + self.index.capacity() * 2
            + self.step.rear.capacity() * std::mem::size_of::<Option<RearLevel>>()
            + self.step.isg.capacity() * std::mem::size_of::<Option<IsgLevel>>()
    }

    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.controls.len()
    }

    /// Whether there are none (never for a table returned by the model).
    pub fn is_empty(&self) -> bool {
        self.controls.is_empty()
    }

    /// Step length \[s\].
    pub fn dt_s(&self) -> f64 {
        self.step.demand.dt_s
    }

    /// Full operating point of candidate `i`.
    pub fn operating_point(&self, i: usize) -> OperatingPoint {
        let c = self.controls[i];
        self.step
            .combine(c.engine_on, c.i1 as usize, c.i2 as usize)
            .expect("candidates in the table are feasible")
    }

    /// Index of the candidate with these level indices, if it is allowed.
    pub fn find(&self, engine_on: bool, i1: usize, i2: usize) -> Option<usize> {
        let (n1, n2) = (self.step.rear.len(), self.step.isg.len());
        if i1 >= n1 || i2 >= n2 {
            return None;
        }
        let i = self.index[(usize::from(engine_on) * n1 + i1) * n2 + i2];
        (i != u16::MAX).then_some(usize::from(i))
    }
}

impl PreparedStep {
    /// Rear motor speed in this step [rad/s].
    pub fn em_radps(&self) -> f64 {
        self.em_radps
    }

    /// ISG speed when the engine runs in this step [rad/s].
    pub fn isg_radps(&self) -> f64 {
        self.isg_radps
    }

    /// Combines the rear level `i1` and ISG level `i2` with the engine state, or
    /// `None` when a limit is violated.
    pub fn combine(&self, engine_on: bool, i1: usize, i2: usize) -> Option<OperatingPoint> {
        let (fuel_gps, battery_w, t_ice) = self.fuel_and_power(engine_on, i1, i2)?;
        let rear = self.rear[i1]?;
        let mut op = OperatingPoint {
            engine_on,
            gear: self.gear + 1,
            u1: rear.u1,
            em_radps: if rear.em_torque_nm == 0.0 {
                0.0
            } else {
                self.em_radps
            },
            em_torque_nm: rear.em_torque_nm,
            em_el_w: rear.em_el_w,
            em_loss_w: rear.em_loss_w,
            em_gear_loss_w: rear.em_gear_loss_w,
            rear_wheel_w: rear.rear_wheel_w,
            friction_brake_w: rear.friction_brake_w,
            aux_w: self.aux_w,
            battery_w,
            ..OperatingPoint::default()
        };
        if engine_on {
            let isg = self.isg[i2]?;
            op.u2 = isg.u2;
            op.engine_radps = self.engine_radps;
            op.engine_torque_nm = t_ice;
            op.fuel_gps = fuel_gps;
            op.fuel_w = fuel_gps * self.lhv_j_per_g;
            op.clutch_loss_w = rear.crank_torque_nm * (self.engine_radps - self.crank_radps);
            op.driveline_loss_w = self.driveline_loss(rear.crank_torque_nm);
            op.front_wheel_w = rear.crank_torque_nm * self.crank_radps - op.driveline_loss_w;
            op.isg_radps = self.isg_radps;
            op.isg_torque_nm = isg.torque_nm;
            op.isg_el_w = isg.el_w;
            op.isg_loss_w = isg.loss_w;
            op.belt_loss_w = isg.belt_loss_w;
        }
        Some(op)
    }

    /// The feasibility check and the two numbers every solver needs: fuel rate
    /// [g/s], battery terminal power [W] (and the engine torque [Nm]).
    #[inline]
    fn fuel_and_power(&self, engine_on: bool, i1: usize, i2: usize) -> Option<(f64, f64, f64)> {
        let rear = self.rear.get(i1).copied().flatten()?;
        if !engine_on {
            // Engine off: the front axle carries nothing and the ISG is idle.
            if rear.crank_torque_nm > 0.0 || i2 != self.isg.len() / 2 {
                return None;
            }
            return Some((0.0, rear.em_el_w + self.aux_w, 0.0));
        }
        if !self.engine_ok {
            return None;
        }
        let isg = self.isg.get(i2).copied().flatten()?;
        let mut t_ice = rear.crank_torque_nm - isg.crank_torque_nm;
        if t_ice < 0.0 {
            if t_ice < -TORQUE_TOL_NM {
                return None;
            }
            t_ice = 0.0;
        }
        if t_ice > self.full_load_nm {
            return None;
        }
        Some((
            self.fuel_row.eval(t_ice),
            rear.em_el_w + isg.el_w + self.aux_w,
            t_ice,
        ))
    }

    fn driveline_loss(&self, crank_torque_nm: f64) -> f64 {
        // Traction only: the front axle never brakes in this model.
        crank_torque_nm * self.crank_radps * (1.0 - self.driveline_eff)
    }
}

/// The model: a vehicle and its control discretisation.
#[derive(Debug, Clone)]
pub struct Model {
    /// The vehicle.
    pub vehicle: Vehicle,
    /// `u1` levels, 0 to 1.
    pub u1_levels: Vec<f64>,
    /// `u2` levels, −1 to 1 (odd count, 0 in the middle).
    pub u2_levels: Vec<f64>,
    /// Regeneration levels when braking, 1 (motor limit) down to 0 (friction only).
    pub regen_levels: Vec<f64>,
}

fn levels(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![0.5 * (lo + hi)];
    }
    (0..n)
        .map(|k| {
            if k + 1 == n {
                hi
            } else {
                lo + (hi - lo) * k as f64 / (n - 1) as f64
            }
        })
        .collect()
}

impl Model {
    /// The model of a vehicle with its own control grid.
    pub fn new(vehicle: Vehicle) -> Self {
        let c = &vehicle.control;
        let n1 = (1.0 / c.u1_step).round() as usize + 1;
        let u1_levels = levels(0.0, 1.0, n1);
        let u2_levels = levels(-1.0, 1.0, c.isg_levels);
        let regen_levels = levels(1.0, 0.0, c.regen_levels);
        Model {
            vehicle,
            u1_levels,
            u2_levels,
            regen_levels,
        }
    }

    /// The gear of the shared shift schedule (0-based) for wheel speed `w` [rad/s]
    /// and wheel power `p` \[W\]: the highest gear whose engine speed reaches the
    /// load-dependent shift speed, then down while the engine alone could not give
    /// the wheel torque and the lower gear does not over-speed it.
    pub fn gear(&self, wheel_radps: f64, wheel_torque_nm: f64) -> usize {
        let g = &self.vehicle.gearbox;
        let e = &self.vehicle.engine;
        if wheel_radps <= 0.0 {
            return 0;
        }
        let p = (wheel_torque_nm * wheel_radps).max(0.0);
        let share = (p / g.shift_power_ref_w).min(1.0);
        let n_min = g.shift_low_radps + (g.shift_high_radps - g.shift_low_radps) * share;
        let speed = |gear: usize| wheel_radps * g.ratios[gear] * g.final_drive;
        let mut gear = (0..g.ratios.len())
            .rev()
            .find(|&k| speed(k) >= n_min && speed(k) <= e.max_radps)
            .unwrap_or(0);
        while gear > 0 && speed(gear - 1) <= e.max_radps {
            let crank_t = wheel_torque_nm / (g.ratios[gear] * g.final_drive * g.efficiency);
            if crank_t <= e.full_load.eval(speed(gear).max(e.idle_radps)) {
                break;
            }
            gear -= 1;
        }
        gear
    }

    /// Prepares step `k` of a cycle.
    pub fn prepare(&self, cycle: &DriveCycle, k: usize) -> PreparedStep {
        self.prepare_demand(Demand::new(&self.vehicle.chassis, &cycle.step(k)))
    }

    /// Prepares a step from its demand.
    pub fn prepare_demand(&self, demand: Demand) -> PreparedStep {
        let mut step = PreparedStep::default();
        self.prepare_into(demand, &mut step);
        step
    }

    /// Prepares a step into `step`, reusing its buffers (no allocation once they
    /// have grown to size).
    pub fn prepare_into(&self, demand: Demand, step: &mut PreparedStep) {
        let v = &self.vehicle;
        let mode = demand.mode();
        let w = demand.wheel_radps;
        let t_whl = demand.wheel_torque_nm;
        let gear = self.gear(w, t_whl);
        let ratio = v.gearbox.ratios[gear] * v.gearbox.final_drive;
        let crank_radps = w * ratio;
        let engine_radps = crank_radps.max(v.engine.idle_radps);
        let engine_ok = engine_radps <= v.engine.max_radps;
        let full_load_nm = v.engine.full_load.eval(engine_radps);
        v.engine.fuel_gps.row_into(engine_radps, &mut step.fuel_row);
        let em = &v.motor;
        let em_radps = w * em.ratio;
        let em_ok = em_radps <= em.max_radps;
        let em_limit = em.torque_limit(em_radps);
        let eta_d = v.gearbox.efficiency;

        let rear_level = |u1: f64, t_rear: f64, t_front: f64| -> Option<RearLevel> {
            // t_rear: wheel torque on the rear axle; t_front: on the front axle.
            let crank_torque_nm = if t_front > 0.0 {
                t_front / (ratio * eta_d)
            } else {
                0.0
            };
            if t_rear == 0.0 {
                let friction = if t_front < 0.0 { -t_front * w } else { 0.0 };
                return Some(RearLevel {
                    u1,
                    em_torque_nm: 0.0,
                    em_el_w: 0.0,
                    em_loss_w: 0.0,
                    em_gear_loss_w: 0.0,
                    rear_wheel_w: 0.0,
                    friction_brake_w: friction,
                    crank_torque_nm,
                });
            }
            if !em_ok {
                return None;
            }
            let em_t = if t_rear > 0.0 {
                t_rear / (em.ratio * em.efficiency)
            } else {
                t_rear * em.efficiency / em.ratio
            };
            if em_t.abs() > em_limit * (1.0 + 1e-12) {
                return None;
            }
            let el = em.electrical_w(em_radps, em_t);
            let mech = em_t * em_radps;
            let wheel = t_rear * w;
            Some(RearLevel {
                u1,
                em_torque_nm: em_t,
                em_el_w: el,
                em_loss_w: el - mech,
                em_gear_loss_w: (mech - wheel).abs(),
                rear_wheel_w: wheel,
                friction_brake_w: if t_front < 0.0 { -t_front * w } else { 0.0 },
                crank_torque_nm,
            })
        };
        step.rear.clear();
        match mode {
            Mode::Standstill => step.rear.push(rear_level(1.0, 0.0, 0.0)),
            Mode::Traction => step.rear.extend(
                self.u1_levels
                    .iter()
                    .map(|&u1| rear_level(u1, u1 * t_whl, (1.0 - u1) * t_whl)),
            ),
            Mode::Braking => {
                // The motor's regeneration limit seen at the wheels (≤ 0), and the
                // rear axle's brake-balance share of the braking.
                let t_min = if em_ok {
                    -em_limit * em.ratio / em.efficiency
                } else {
                    0.0
                };
                let t_regen_max = (t_whl * v.chassis.rear_brake_share).max(t_min);
                step.rear
                    .extend(self.regen_levels.iter().enumerate().map(|(k, &r)| {
                        // Without regeneration every level is friction only: list it once.
                        if t_regen_max == 0.0 && k > 0 {
                            return None;
                        }
                        let t_rear = r * t_regen_max;
                        rear_level(r, t_rear, t_whl - t_rear)
                    }));
            }
        }
        let isg_m = &v.isg;
        let isg_radps = engine_radps * isg_m.ratio;
        let isg_ok = isg_radps <= isg_m.max_radps;
        let isg_limit = isg_m.torque_limit(isg_radps);
        step.isg.clear();
        step.isg.extend(self.u2_levels.iter().map(|&u2| {
            if u2 != 0.0 && !isg_ok {
                return None;
            }
            let t = u2 * isg_limit;
            let shaft_w = t * isg_radps;
            let (crank_torque_nm, belt_loss_w) = if t >= 0.0 {
                (
                    t * isg_m.ratio * isg_m.efficiency,
                    shaft_w * (1.0 - isg_m.efficiency),
                )
            } else {
                (
                    t * isg_m.ratio / isg_m.efficiency,
                    -shaft_w * (1.0 / isg_m.efficiency - 1.0),
                )
            };
            let el_w = isg_m.electrical_w(isg_radps, t);
            Some(IsgLevel {
                u2,
                torque_nm: t,
                el_w,
                loss_w: el_w - shaft_w,
                belt_loss_w,
                crank_torque_nm,
            })
        }));

        step.demand = demand;
        step.mode = mode;
        step.gear = gear;
        step.crank_radps = crank_radps;
        step.engine_radps = engine_radps;
        step.engine_ok = engine_ok;
        step.full_load_nm = full_load_nm;
        step.em_radps = em_radps;
        step.isg_radps = if isg_ok { isg_radps } else { 0.0 };
        step.aux_w = v.battery.aux_power_w;
        step.lhv_j_per_g = v.engine.lhv_j_per_g;
        step.driveline_eff = eta_d;
    }

    /// The candidate table of a prepared step: first the engine-off candidates,
    /// then the engine-on ones, each in level order. Fails when no control meets
    /// the demand, with the shortfall.
    pub fn candidates(
        &self,
        step: PreparedStep,
        k: usize,
        time_s: f64,
    ) -> Result<CandidateTable, CannotFollow> {
        let mut table = CandidateTable {
            step,
            ..CandidateTable::default()
        };
        self.fill_candidates(&mut table, k, time_s)?;
        Ok(table)
    }

    /// Lists the candidates of the step already prepared in `table.step`, reusing
    /// the table's buffers.
    pub fn fill_candidates(
        &self,
        table: &mut CandidateTable,
        k: usize,
        time_s: f64,
    ) -> Result<(), CannotFollow> {
        let n1 = table.step.rear.len();
        let n2 = table.step.isg.len();
        table.fuel_g.clear();
        table.power_w.clear();
        table.engine_on.clear();
        table.controls.clear();
        table.index.clear();
        table.index.resize(2 * n1 * n2, u16::MAX);
        let dt = table.step.demand.dt_s;
        for engine_on in [false, true] {
            for i1 in 0..n1 {
                let i2_range = if engine_on { 0..n2 } else { n2 / 2..n2 / 2 + 1 };
                for i2 in i2_range {
                    if let Some((fuel_gps, battery_w, _)) =
                        table.step.fuel_and_power(engine_on, i1, i2)
                    {
                        table.index[(usize::from(engine_on) * n1 + i1) * n2 + i2] =
                            table.controls.len() as u16;
                        table.fuel_g.push(fuel_gps * dt);
                        table.power_w.push(battery_w);
                        table.engine_on.push(engine_on);
                        let u2 = if engine_on { self.u2_levels[i2] } else { 0.0 };
                        let u1 = table.step.rear[i1].map_or(0.0, |r| r.u1);
                        table.controls.push(Control {
                            engine_on,
                            u1,
                            u2,
                            i1: i1 as u16,
                            i2: i2 as u16,
                        });
                    }
                }
            }
        }
        if table.is_empty() {
            let d = &table.step.demand;
            let available = self.available_wheel_w(&table.step);
            return Err(CannotFollow {
                step: k,
                time_s,
                speed_kmh: d.speed_mps * 3.6,
                demand_kw: d.wheel_power_w / 1e3,
                available_kw: available / 1e3,
                shortfall_kw: (d.wheel_power_w - available) / 1e3,
            });
        }
        Ok(())
    }

    /// Prepares step `k` of a cycle into `table` and lists its candidates, reusing
    /// the table's buffers: the allocation-free path of a forward simulation.
    pub fn fill_step_table(
        &self,
        cycle: &DriveCycle,
        k: usize,
        table: &mut CandidateTable,
    ) -> Result<(), CannotFollow> {
        self.prepare_into(
            Demand::new(&self.vehicle.chassis, &cycle.step(k)),
            &mut table.step,
        );
        self.fill_candidates(table, k, cycle.time_s()[k])
    }

    /// Largest wheel power the powertrain can give in a step \[W\]: engine at full
    /// load with full ISG assist plus the motor at its limit (for the shortfall of
    /// a step that cannot be followed).
    pub fn available_wheel_w(&self, step: &PreparedStep) -> f64 {
        let em = &self.vehicle.motor;
        let front = if step.engine_ok {
            let assist = step
                .isg
                .last()
                .copied()
                .flatten()
                .map_or(0.0, |l| l.crank_torque_nm.max(0.0));
            (step.full_load_nm + assist) * step.crank_radps * step.driveline_eff
        } else {
            0.0
        };
        let rear = if step.em_radps <= em.max_radps {
            em.torque_limit(step.em_radps) * em.ratio * em.efficiency * step.demand.wheel_radps
        } else {
            0.0
        };
        front + rear
    }

    /// Candidate table of step `k` of a cycle.
    pub fn step_table(&self, cycle: &DriveCycle, k: usize) -> Result<CandidateTable, CannotFollow> {
        self.candidates(self.prepare(cycle, k), k, cycle.time_s()[k])
    }

    /// Candidate tables of every step, built in parallel; the first step that
    /// cannot be followed is reported. Their memory is estimated first and held
    /// to [`crate::limits::DEFAULT_MAX_MEMORY_BYTES`] ([`Model::tables_within`]).
    pub fn tables(&self, cycle: &DriveCycle) -> Result<Vec<CandidateTable>, TablesError> {
        self.tables_within(cycle, crate::limits::DEFAULT_MAX_MEMORY_BYTES)
    }

    /// [`Model::tables`] with a memory limit \[bytes\]. The first
    /// [`TABLE_PROBE_STEPS`] steps are built and measured; the largest of them,
    /// times the cycle's steps, is the estimate, refused above the limit before
    /// the rest is built.
    pub fn tables_within(
        &self,
        cycle: &DriveCycle,
        limit_bytes: u64,
    ) -> Result<Vec<CandidateTable>, TablesError> {
        let n = cycle.steps();
        let build = |range: std::ops::Range<usize>| -> Result<Vec<CandidateTable>, CannotFollow> {
            let tables: Vec<Result<CandidateTable, CannotFollow>> = range
                .into_par_iter()
                .map(|k| self.step_table(cycle, k))
                .collect();
            // Sequentially, so that the reported step is the first one, whatever
            // the thread count (a parallel collect into `Result` returns any error).
            tables.into_iter().collect()
        };
        let probe = n.min(TABLE_PROBE_STEPS);
        let mut tables = build(0..probe)?;
        if probe < n {
            let largest = tables.iter().map(CandidateTable::bytes).max().unwrap_or(0);
            crate::limits::check_memory(
                format!("the candidate tables of `{}` ({n} steps)", cycle.name()),
                (largest as u64).saturating_mul(n as u64),
                limit_bytes,
                "use a shorter cycle, or a coarser control grid (control.u1_step, isg_levels)",
            )?;
            tables.extend(build(probe..n)?);
        }
        Ok(tables)
    }
}

/// Steps built and measured before the memory of a cycle's candidate tables is
/// estimated.
pub const TABLE_PROBE_STEPS: usize = 4096;

/// The candidate tables of a cycle could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TablesError {
    /// A step the vehicle cannot follow.
    #[error(transparent)]
    CannotFollow(#[from] CannotFollow),
    /// The tables would not fit.
    #[error(transparent)]
    Memory(#[from] crate::limits::MemoryError),
}
