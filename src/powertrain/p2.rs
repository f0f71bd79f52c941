//! The P2 parallel hybrid: engine – disconnect clutch (K0) – motor on the
//! gearbox input – automatic gearbox – final drive – driven axle.
//!
//! ```text
//! fuel → engine ─ K0 ─┬─ launch element ─ gearbox ─ final drive → driven wheels
//!          battery ── motor
//! ```
//! Controls per step: the gear (chosen by the optimiser among every gear the
//! machines' speed limits allow, or the shift schedule's: `control.gear_choice`),
//! the engine on or off (off: K0 open, the motor drives alone and the open
//! clutch drags), and with the engine on the motor torque as a share `u` of its
//! limit at the step's speed (`u < 0` charges); the engine gives the rest of the
//! gearbox input torque. Braking: the regeneration level on the driven axle (its
//! brake-balance share), the friction brakes the rest. Below
//! `clutch.launch_speed_rpm` at the gearbox input the launch element slips with
//! the engine on: engine and motor turn at that speed and the slip loss is
//! booked; braking there opens it (friction braking, the engine may charge
//! through the motor as at rest).

use super::through_the_road::levels;
use super::{machine_point, CandidateTable, Control, Mode, OperatingPoint, StepData};
use crate::vehicle::table::Table1;
use crate::vehicle::{Gearbox, Machine, Vehicle, VehicleConfig, RPM};
// Defined with the vehicle file's `control.gear_choice`, so that the vehicle
// never uses this module.
pub use crate::vehicle::GearChoice;

/// Engine torque below zero by at most this is rounding and is taken as zero [Nm].
const TORQUE_TOL_NM: f64 = 1e-9;

/// The layout's components and control grid.
#[derive(Debug, Clone, PartialEq)]
pub struct P2 {
    /// Gearbox, final drive and shift schedule.
    pub gearbox: Gearbox,
    /// Motor on the gearbox input (`ratio`: motor over input speed).
    pub motor: Machine,
    /// Drag of the open disconnect clutch on the input shaft \[Nm\].
    pub disconnect_drag_nm: f64,
    /// Gearbox input speed below which the launch element slips with the engine
    /// on [rad/s] (≥ engine idle).
    pub launch_radps: f64,
    /// Share of the braking force on the driven axle (the rest is friction on
    /// the other axle).
    pub brake_share: f64,
    /// Motor levels with the engine on, −1 to 1 of its limit (odd, 0 included).
    pub motor_levels: Vec<f64>,
    /// Regeneration levels when braking, 1 (the limit) to 0 (friction only).
    pub regen_levels: Vec<f64>,
    /// Free or scheduled gear.
    pub gear_choice: GearChoice,
}

/// One gear of a step.
#[derive(Debug, Clone, Default)]
struct GearState {
    /// Overall ratio, gearbox times final drive.
    ratio: f64,
    /// Gearbox input speed [rad/s].
    input_radps: f64,
    /// Engine (and motor input) speed with the engine on [rad/s].
    engine_radps: f64,
    /// The engine may run in this gear.
    engine_ok: bool,
    /// The motor may turn in this gear with the engine off.
    electric_ok: bool,
    full_load_nm: f64,
    fuel_row: Table1,
}

/// Everything about a step that does not depend on the control.
#[derive(Debug, Clone, Default)]
pub struct Step {
    gears: Vec<GearState>,
    wheel_torque_nm: f64,
    wheel_radps: f64,
    mode: Mode,
    aux_w: f64,
    lhv_j_per_g: f64,
    /// Candidate index of `(engine_on, gear, i1, i2)`, or `u16::MAX`.
    index: Vec<u16>,
    n1: usize,
    n2: usize,
}

impl Step {
    pub(super) fn heap_bytes(&self) -> usize {
        self.index.capacity() * 2
            + self
                .gears
                .iter()
                .map(|g| std::mem::size_of::<GearState>() + g.fuel_row.x().len() * 16)
                .sum::<usize>()
    }

    /// Index of the candidate with these levels in this (0-based) gear.
    pub fn find(&self, engine_on: bool, gear: usize, i1: usize, i2: usize) -> Option<usize> {
        if gear >= self.gears.len() || i1 >= self.n1 || i2 >= self.n2 {
            return None;
        }
        let i = self.index
            [((usize::from(engine_on) * self.gears.len() + gear) * self.n1 + i1) * self.n2 + i2];
        (i != u16::MAX).then_some(usize::from(i))
    }
}

impl P2 {
    /// The layout of a (validated) vehicle file of this kind.
    pub fn from_config(c: &VehicleConfig) -> Self {
        let k = &c.control;
        let clutch = c
            .clutch
            .as_ref()
            .expect("validated: a p2 file has [clutch]");
        P2 {
            gearbox: Gearbox::from_config(c.gearbox.as_ref().expect("validated: has [gearbox]")),
            motor: Machine::from_config(&c.motor),
            disconnect_drag_nm: clutch.disconnect_drag_nm,
            launch_radps: clutch.launch_speed_rpm * RPM,
            brake_share: c
                .chassis
                .driven_axle_brake_share
                .expect("validated: has chassis.driven_axle_brake_share"),
            motor_levels: levels(
                -1.0,
                1.0,
                k.motor_levels.expect("validated: has control.motor_levels"),
            ),
            regen_levels: levels(1.0, 0.0, k.regen_levels),
            gear_choice: k.gear_choice.unwrap_or_default(),
        }
    }

    /// The gears (0-based) allowed in a step: the schedule's, or every gear.
    fn gear_range(&self, v: &Vehicle, mode: Mode, w: f64, t: f64) -> std::ops::Range<usize> {
        match (self.gear_choice, mode) {
            // At rest the gear changes nothing: list first gear only.
            (_, Mode::Standstill) => 0..1,
            (GearChoice::Schedule, _) => {
                let g = self.gearbox.scheduled_gear(&v.engine, w, t);
                g..g + 1
            }
            (GearChoice::Free, _) => 0..self.gearbox.ratios.len(),
        }
    }

    /// The scheduled gear (0-based) of a step, as the rule-based baseline
    /// shifts.
    pub fn scheduled_gear(&self, v: &Vehicle, table: &CandidateTable) -> usize {
        let d = &table.demand;
        self.gearbox
            .scheduled_gear(&v.engine, d.wheel_radps, d.wheel_torque_nm)
    }

    /// Lists the step's candidates into `table` (whose demand is set); returns
    /// the largest wheel power available when there is none.
    pub(super) fn fill(&self, v: &Vehicle, table: &mut CandidateTable) -> Option<f64> {
        #[allow(unreachable_patterns)]
        let mut step = match std::mem::take(&mut table.step) {
            StepData::P2(s) => s,
            _ => Step::default(),
        };
        let d = table.demand;
        let mode = table.mode;
        let (w, t_whl) = (d.wheel_radps, d.wheel_torque_nm);
        let n_gears = self.gearbox.ratios.len();
        step.gears.resize_with(n_gears, GearState::default);
        let e = &v.engine;
        let gears = self.gear_range(v, mode, w, t_whl);
        for (g, gs) in step.gears.iter_mut().enumerate() {
            let ratio = self.gearbox.ratios[g] * self.gearbox.final_drive;
            let input = w * ratio;
            gs.ratio = ratio;
            gs.input_radps = input;
            gs.engine_radps = input.max(self.launch_radps);
            gs.engine_ok = gs.engine_radps <= e.max_radps
                && gs.engine_radps * self.motor.ratio <= self.motor.max_radps;
            gs.electric_ok = input * self.motor.ratio <= self.motor.max_radps;
            gs.full_load_nm = e.full_load.eval(gs.engine_radps);
            // The fuel row only where a candidate may use it (one gear at rest
            // or on the shift schedule).
            if gears.contains(&g) {
                e.fuel_gps.row_into(gs.engine_radps, &mut gs.fuel_row);
            }
        }
        step.wheel_torque_nm = t_whl;
        step.wheel_radps = w;
        step.mode = mode;
        step.aux_w = v.battery.aux_power_w;
        step.lhv_j_per_g = e.lhv_j_per_g;
        step.n1 = match mode {
            Mode::Braking => self.regen_levels.len(),
            _ => 1,
        };
        step.n2 = self.motor_levels.len();
        step.index.clear();
        step.index.resize(2 * n_gears * step.n1 * step.n2, u16::MAX);
        let dt = d.dt_s;
        for engine_on in [false, true] {
            for g in gears.clone() {
                for i1 in 0..step.n1 {
                    let i2s = if engine_on { 0..step.n2 } else { 0..1 };
                    for i2 in i2s {
                        if let Some(op) = self.evaluate(&step, engine_on, g, i1, i2) {
                            let at = ((usize::from(engine_on) * n_gears + g) * step.n1 + i1)
                                * step.n2
                                + i2;
                            step.index[at] = table.controls.len() as u16;
                            let control = Control {
                                engine_on,
                                gear: g as u8,
                                i1: i1 as u16,
                                i2: i2 as u16,
                            };
                            table.push(control, op.fuel_gps * dt, op.battery_w);
                        }
                    }
                }
            }
        }
        let available = table
            .controls
            .is_empty()
            .then(|| self.available_wheel_w(&step));
        table.step = StepData::P2(step);
        available
    }

    /// Largest wheel power in any gear: engine at full load plus the motor at
    /// its limit \[W\].
    fn available_wheel_w(&self, step: &Step) -> f64 {
        let eta = self.gearbox.efficiency;
        step.gears
            .iter()
            .map(|g| {
                let m = &self.motor;
                let (engine, w_m) = if g.engine_ok {
                    (g.full_load_nm, g.engine_radps * m.ratio)
                } else {
                    (0.0, g.input_radps * m.ratio)
                };
                let motor = if w_m <= m.max_radps {
                    m.torque_limit(w_m) * m.ratio * m.efficiency
                } else {
                    0.0
                };
                (engine + motor) * g.input_radps * eta
            })
            .fold(0.0, f64::max)
    }

    /// The operating point of a control, or `None` when a limit is violated.
    /// The one computation behind both the table and its operating points.
    pub(super) fn evaluate(
        &self,
        step: &Step,
        engine_on: bool,
        gear: usize,
        i1: usize,
        i2: usize,
    ) -> Option<OperatingPoint> {
        let g = step.gears.get(gear)?;
        let m = &self.motor;
        let eta = self.gearbox.efficiency;
        let w = step.wheel_radps;
        let t_whl = step.wheel_torque_nm;
        // The gearbox input: its torque, the driveline loss, the wheel power it
        // gives and the friction brakes' share.
        let slipping = engine_on && g.input_radps < self.launch_radps;
        let mut regen = 0.0;
        let (t_in, driveline_loss_w, wheel_w, friction_w) = match step.mode {
            Mode::Standstill => (0.0, 0.0, 0.0, 0.0),
            Mode::Traction => {
                let t_in = t_whl / (g.ratio * eta);
                (t_in, t_in * g.input_radps * (1.0 - eta), t_whl * w, 0.0)
            }
            Mode::Braking => {
                // An open launch element (engine on below the launch speed)
                // leaves all braking to friction: one level.
                if slipping && i1 > 0 {
                    return None;
                }
                let r = if slipping {
                    0.0
                } else {
                    *self.regen_levels.get(i1)?
                };
                regen = r;
                // The motor's generating limit seen at the wheels, with the
                // engine off (with it on the motor also absorbs its torque: the
                // engine-torque check below bounds that).
                let w_m = g.input_radps * m.ratio;
                let limit_w = if w_m <= m.max_radps {
                    -m.torque_limit(w_m) * m.ratio / m.efficiency * g.ratio / eta
                } else {
                    0.0
                };
                let t_regen_max = (t_whl * self.brake_share).max(limit_w);
                if t_regen_max == 0.0 && i1 > 0 {
                    // Without regeneration every level is friction only: once.
                    return None;
                }
                let t_regen = r * t_regen_max;
                let p_wheel = t_regen * w;
                (
                    t_regen * eta / g.ratio,
                    -p_wheel * (1.0 - eta),
                    p_wheel,
                    -(t_whl - t_regen) * w,
                )
            }
        };
        let mut op = OperatingPoint {
            engine_on,
            gear: gear + 1,
            wheel_w: [wheel_w, 0.0],
            friction_brake_w: friction_w,
            driveline_loss_w,
            aux_w: step.aux_w,
            ..OperatingPoint::default()
        };
        // Motor torque on its shaft from its contribution at the input shaft.
        let motor_torque = |t_shaft: f64| {
            if t_shaft >= 0.0 {
                t_shaft / (m.ratio * m.efficiency)
            } else {
                t_shaft * m.efficiency / m.ratio
            }
        };
        if !engine_on {
            if !g.electric_ok && t_in != 0.0 {
                return None;
            }
            // The open K0 drags while the input turns.
            let drag_w = self.disconnect_drag_nm * g.input_radps;
            let t_shaft = t_in
                + if g.input_radps > 0.0 {
                    self.disconnect_drag_nm
                } else {
                    0.0
                };
            let w_m = g.input_radps * m.ratio;
            let t_m = motor_torque(t_shaft);
            if t_m.abs() > m.torque_limit(w_m) * (1.0 + 1e-12) || (t_m != 0.0 && w_m > m.max_radps)
            {
                return None;
            }
            op.clutch_loss_w = drag_w;
            let limit = m.torque_limit(w_m);
            op.u = [if limit > 0.0 { t_m / limit } else { 0.0 }, regen];
            op.machines[0] = machine_point(m, w_m, t_m, t_shaft * g.input_radps);
            op.battery_w = op.machines[0].el_w + step.aux_w;
            return Some(op);
        }
        if !g.engine_ok {
            return None;
        }
        let u = *self.motor_levels.get(i2)?;
        let w_e = g.engine_radps;
        let w_m = w_e * m.ratio;
        let t_m = u * m.torque_limit(w_m);
        // The motor's torque at the input shaft.
        let t_shaft = if t_m >= 0.0 {
            t_m * m.ratio * m.efficiency
        } else {
            t_m * m.ratio / m.efficiency
        };
        // Braking with a slipping (open) launch element: nothing passes it.
        let t_through = if slipping && step.mode == Mode::Braking {
            0.0
        } else {
            t_in
        };
        let mut t_e = t_through - t_shaft;
        if t_e < 0.0 {
            if t_e < -TORQUE_TOL_NM {
                return None;
            }
            t_e = 0.0;
        }
        if t_e > g.full_load_nm {
            return None;
        }
        let fuel_gps = g.fuel_row.eval(t_e);
        op.u = [u, regen];
        op.engine_radps = w_e;
        op.engine_torque_nm = t_e;
        op.fuel_gps = fuel_gps;
        op.fuel_w = fuel_gps * step.lhv_j_per_g;
        op.clutch_loss_w = t_through * (w_e - g.input_radps);
        op.machines[0] = machine_point(m, w_m, t_m, t_shaft * w_e);
        op.battery_w = op.machines[0].el_w + step.aux_w;
        Some(op)
    }
}
