//! FASTSim 3's own HEV abstraction (`powertrain.kind = "fastsim"`): power-based
//! and speed-free, as fastsim-core 3.1.0 computes it (`src/vehicle/hev.rs`,
//! `src/vehicle/powertrain/*.rs`; docs/fastsim-import.md names each equation).
//!
//! ```text
//! fuel → engine (P_fc) ─┐
//!                       ├─ Σ ─ transmission η_t ─ wheels
//! battery ── motor (P_em)┘
//! ```
//! - Transmission (`Transmission::solve`): `P_in = P_wheel/η_t` driving,
//!   `P_wheel·η_t` braking, at any speed.
//! - Engine (`FuelConverter::solve`): fuel power `max(P_fc/η(P_fc/P_max), P_idle)`
//!   with the engine on (the thermal coefficient divides it in the simulator).
//! - Motor (`ElectricMachine::solve`): electrical power `P_em/η(P_em/P_max)`
//!   motoring; generating FASTSim clamps the look-up to 0 (its grid starts at
//!   0), so `P_em·η(0)`.
//! - Battery (`ReversibleEnergyStorage::solve`): `P_el = P_em,el + P_aux`,
//!   C-rate `P_el/E[Wh]`, chemical power `P_el/η(C)` discharging, `P_el·η(C)`
//!   charging; the candidate's battery power is the chemical power, and the
//!   vehicle's battery is a flat voltage without resistance, so the shared
//!   battery step gives FASTSim's `SoC⁺ = SoC − P_chem·dt/E` exactly.
//!
//! Controls: engine off — the motor takes `P_in` (braking: a regeneration
//! level of it, friction the rest); engine on — its output power on a grid
//! (`fastsim.engine_power_step_kw`, plus the controller's own operating point),
//! the motor the difference (braking: full regeneration less the engine's).

use super::{CandidateTable, Control, MachinePoint, Mode, OperatingPoint, StepData};
use crate::vehicle::{EfficiencyCurveConfig, RgwdbConfig, Vehicle, VehicleConfig};

/// Powers within this of a limit are on it \[W\] (rounding of sums of levels).
const POWER_TOL_W: f64 = 1e-6;

/// The layout's components and control grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Fastsim {
    /// Transmission efficiency.
    pub transmission_efficiency: f64,
    /// Engine efficiency against output power (`fc.eff_interp_from_pwr_out`).
    pub engine_curve: EfficiencyCurveConfig,
    /// Engine peak output \[W\].
    pub engine_max_w: f64,
    /// Fuel power with the engine on at no output \[W\].
    pub idle_fuel_w: f64,
    /// FASTSim's `pwr_for_peak_eff`: the first grid power of the highest
    /// efficiency \[W\].
    pub engine_peak_eff_w: f64,
    /// Motor efficiency against output power (`em.eff_interp_achieved`).
    pub motor_curve: EfficiencyCurveConfig,
    /// Motor rating \[W\].
    pub motor_max_w: f64,
    /// Battery rating \[W\].
    pub battery_max_w: f64,
    /// Battery energy \[J\].
    pub battery_energy_j: f64,
    /// Battery SoC window.
    pub soc_min: f64,
    /// Battery SoC window.
    pub soc_max: f64,
    /// C-rate grid and efficiency of the battery.
    pub battery_c_rate: Vec<f64>,
    /// The battery's efficiency at each C-rate.
    pub battery_efficiency: Vec<f64>,
    /// Engine ramp \[s\] and its floor \[W\].
    pub engine_ramp_lag_s: f64,
    /// The ramp's floor \[W\].
    pub engine_power_init_w: f64,
    /// Engine output levels with the engine on \[W\], increasing from 0.
    pub engine_levels: Vec<f64>,
    /// Regeneration levels when braking with the engine off, 1 to 0.
    pub regen_levels: Vec<f64>,
    /// FASTSim's controller, if the file had one.
    pub controller: Option<RgwdbConfig>,
    /// Vehicle mass \[kg\] (the controller's buffers).
    pub mass_kg: f64,
    /// The speed at which an engine point is shown [rad/s]: FASTSim's engine
    /// has none, so the trajectories show it at idle with torque `P/ω`.
    pub display_radps: f64,
}

/// Everything about a step that does not depend on the control.
#[derive(Debug, Clone, Default)]
pub struct Step {
    /// Transmission input power \[W\] (> 0 driving).
    pub p_in_w: f64,
    /// Wheel power \[W\].
    pub wheel_w: f64,
    mode: Mode,
    aux_w: f64,
    lhv_j_per_g: f64,
    /// Candidate of (engine off, regen level) and (engine on, engine level).
    off: Vec<u16>,
    on: Vec<u16>,
}

impl Step {
    pub(super) fn heap_bytes(&self) -> usize {
        (self.off.capacity() + self.on.capacity()) * 2
    }

    /// The candidate with the engine off at regeneration level `i1`.
    pub fn find_off(&self, i1: usize) -> Option<usize> {
        self.off
            .get(i1)
            .filter(|&&i| i != u16::MAX)
            .map(|&i| usize::from(i))
    }

    /// The candidate with the engine on at engine level `i2`.
    pub fn find_on(&self, i2: usize) -> Option<usize> {
        self.on
            .get(i2)
            .filter(|&&i| i != u16::MAX)
            .map(|&i| usize::from(i))
    }
}

/// Linear interpolation on `grid`, clamped at its ends (one point: constant).
fn interp(grid: &[f64], values: &[f64], x: f64) -> f64 {
    if grid.len() == 1 {
        return values[0];
    }
    let (i, w) = crate::vehicle::table::locate(grid, x);
    values[i] + w * (values[i + 1] - values[i])
}

impl Fastsim {
    /// The layout of a (validated) vehicle file of this kind.
    pub fn from_config(c: &VehicleConfig) -> Self {
        let f = c
            .fastsim
            .as_ref()
            .expect("validated: a fastsim file has [fastsim]");
        let curve = c
            .engine
            .efficiency_curve
            .clone()
            .expect("validated: has [engine.efficiency_curve]");
        let motor_curve = c
            .motor
            .efficiency_curve
            .clone()
            .expect("validated: has [motor.efficiency_curve]");
        let engine_max_w = curve.output_power_kw[curve.output_power_kw.len() - 1] * 1e3;
        // FASTSim: the grid point of the first maximum of the efficiency.
        let best = curve.efficiency.iter().enumerate().fold(0, |b, (i, &e)| {
            if e > curve.efficiency[b] {
                i
            } else {
                b
            }
        });
        let engine_peak_eff_w = curve.output_power_kw[best] * 1e3;
        let step_w = f.engine_power_step_kw * 1e3;
        let n = (engine_max_w / step_w).floor() as usize;
        let mut engine_levels: Vec<f64> = (0..=n).map(|i| i as f64 * step_w).collect();
        if engine_levels[n] < engine_max_w - POWER_TOL_W {
            engine_levels.push(engine_max_w);
        }
        if let Some(k) = &f.controller {
            let p = k.frac_of_most_eff_pwr_to_run_fc * engine_peak_eff_w;
            if p > 0.0 && p < engine_max_w {
                engine_levels.push(p);
            }
        }
        engine_levels.sort_by(f64::total_cmp);
        engine_levels.dedup_by(|a, b| (*a - *b).abs() <= POWER_TOL_W);
        Fastsim {
            transmission_efficiency: f.transmission_efficiency,
            idle_fuel_w: curve.idle_fuel_kw.unwrap_or(0.0) * 1e3,
            engine_curve: curve,
            engine_max_w,
            engine_peak_eff_w,
            motor_max_w: c.motor.max_power_kw * 1e3,
            motor_curve,
            battery_max_w: f.battery_power_max_kw * 1e3,
            battery_energy_j: f.battery_energy_j,
            soc_min: c.battery.soc_min,
            soc_max: c.battery.soc_max,
            battery_c_rate: f.battery_c_rate.clone(),
            battery_efficiency: f.battery_efficiency.clone(),
            engine_ramp_lag_s: f.engine_ramp_lag_s,
            engine_power_init_w: f.engine_power_init_kw * 1e3,
            engine_levels,
            regen_levels: super::through_the_road::levels(1.0, 0.0, c.control.regen_levels),
            controller: f.controller.clone(),
            mass_kg: c.chassis.mass_kg,
            display_radps: c.engine.idle_speed_rpm * crate::vehicle::RPM,
        }
    }

    /// FASTSim's transmission: input power for wheel power `p_wheel_w`.
    pub fn transmission_in_w(&self, p_wheel_w: f64) -> f64 {
        if p_wheel_w > 0.0 {
            p_wheel_w / self.transmission_efficiency
        } else {
            p_wheel_w * self.transmission_efficiency
        }
    }

    /// The engine's fuel power at output `p_w` with the engine on \[W\], before
    /// the thermal coefficient.
    pub fn engine_fuel_w(&self, p_w: f64) -> f64 {
        let fuel = if p_w > 0.0 {
            p_w / self.engine_curve.efficiency_at(p_w)
        } else {
            0.0
        };
        fuel.max(self.idle_fuel_w)
    }

    /// The motor's electrical power at mechanical output `p_w` \[W\].
    pub fn motor_electrical_w(&self, p_w: f64) -> f64 {
        if p_w > 0.0 {
            p_w / self.motor_curve.efficiency_at(p_w)
        } else {
            // FASTSim clamps a negative look-up to its grid's start (0).
            p_w * self.motor_curve.efficiency[0]
        }
    }

    /// The battery's efficiency at electrical power `p_el_w`.
    pub fn battery_efficiency_at(&self, p_el_w: f64) -> f64 {
        let c_rate = p_el_w / (self.battery_energy_j / 3600.0);
        interp(&self.battery_c_rate, &self.battery_efficiency, c_rate)
    }

    /// The battery's chemical power for electrical power `p_el_w` \[W\].
    pub fn battery_chemical_w(&self, p_el_w: f64) -> f64 {
        let eta = self.battery_efficiency_at(p_el_w);
        if p_el_w > 0.0 {
            p_el_w / eta
        } else {
            p_el_w * eta
        }
    }

    /// FASTSim's motor efficiency at its maximum for input power ratio
    /// `x_in = P_in/P_max` (`eff_interp_at_max_input`: the curve remapped to
    /// input power, `1/η` linear in it, clamped).
    pub fn motor_efficiency_at_max_input(&self, x_in: f64) -> f64 {
        let c = &self.motor_curve;
        let p_max = self.motor_max_w / 1e3;
        let grid: Vec<f64> = c
            .output_power_kw
            .iter()
            .zip(&c.efficiency)
            .map(|(p, e)| p / p_max / e)
            .collect();
        let inv: Vec<f64> = c.efficiency.iter().map(|e| 1.0 / e).collect();
        1.0 / interp(&grid, &inv, x_in.abs())
    }

    /// Lists the step's candidates into `table` (whose demand is set); returns
    /// the largest wheel power available when there is none.
    pub(super) fn fill(&self, v: &Vehicle, table: &mut CandidateTable) -> Option<f64> {
        #[allow(unreachable_patterns)]
        let mut step = match std::mem::take(&mut table.step) {
            StepData::Fastsim(s) => s,
            _ => Step::default(),
        };
        let d = table.demand;
        step.mode = table.mode;
        step.wheel_w = if step.mode == Mode::Standstill {
            0.0
        } else {
            d.wheel_power_w
        };
        step.p_in_w = self.transmission_in_w(step.wheel_w);
        step.aux_w = v.battery.aux_power_w;
        step.lhv_j_per_g = v.engine.lhv_j_per_g;
        let n_off = if step.mode == Mode::Braking {
            self.regen_levels.len()
        } else {
            1
        };
        step.off.clear();
        step.off.resize(n_off, u16::MAX);
        step.on.clear();
        step.on.resize(self.engine_levels.len(), u16::MAX);
        let dt = d.dt_s;
        for i1 in 0..n_off {
            if let Some(op) = self.evaluate(&step, false, i1, 0) {
                step.off[i1] = table.controls.len() as u16;
                let control = Control {
                    engine_on: false,
                    gear: 0,
                    i1: i1 as u16,
                    i2: 0,
                };
                table.push(control, op.fuel_gps * dt, op.battery_w);
            }
        }
        for i2 in 0..self.engine_levels.len() {
            if let Some(op) = self.evaluate(&step, true, 0, i2) {
                step.on[i2] = table.controls.len() as u16;
                let control = Control {
                    engine_on: true,
                    gear: 0,
                    i1: 0,
                    i2: i2 as u16,
                };
                table.push(control, op.fuel_gps * dt, op.battery_w);
            }
        }
        let available = table.controls.is_empty().then(|| {
            (self.engine_max_w
                + self
                    .motor_max_w
                    .min(self.battery_max_w - step.aux_w)
                    .max(0.0))
                * self.transmission_efficiency
        });
        table.step = StepData::Fastsim(step);
        available
    }

    /// The operating point of a control, or `None` when a limit is violated.
    pub(super) fn evaluate(
        &self,
        step: &Step,
        engine_on: bool,
        i1: usize,
        i2: usize,
    ) -> Option<OperatingPoint> {
        let p_in = step.p_in_w;
        let (p_fc, regen) = if engine_on {
            (*self.engine_levels.get(i2)?, 1.0)
        } else {
            (0.0, *self.regen_levels.get(i1)?)
        };
        // What the motor takes of the transmission's input: all of it driving;
        // braking, a share of what it can absorb (friction the rest).
        let p_em_wheel_side = match step.mode {
            Mode::Standstill => 0.0,
            Mode::Traction => p_in,
            Mode::Braking => regen * p_in.max(-self.motor_max_w),
        };
        let p_em = p_em_wheel_side - p_fc;
        if p_em > self.motor_max_w + POWER_TOL_W || p_em < -self.motor_max_w - POWER_TOL_W {
            return None;
        }
        let em_el = if p_em == 0.0 {
            0.0
        } else {
            self.motor_electrical_w(p_em)
        };
        let p_el = em_el + step.aux_w;
        if p_el.abs() > self.battery_max_w + POWER_TOL_W {
            return None;
        }
        let p_chem = self.battery_chemical_w(p_el);
        let fuel_w = if engine_on {
            self.engine_fuel_w(p_fc)
        } else {
            0.0
        };
        let eta_t = self.transmission_efficiency;
        // The wheels' side: driving, the demand; braking, what the motor takes
        // seen at the wheels, the friction brakes the rest.
        let (wheel_w, friction_w, driveline_loss_w) = match step.mode {
            Mode::Braking => {
                let absorbed_wheel = p_em_wheel_side / eta_t;
                (
                    absorbed_wheel,
                    absorbed_wheel - step.wheel_w,
                    -absorbed_wheel * (1.0 - eta_t),
                )
            }
            _ => (step.wheel_w, 0.0, p_in - step.wheel_w),
        };
        let mut op = OperatingPoint {
            engine_on,
            gear: 0,
            u: [
                if engine_on { p_fc } else { p_em },
                if step.mode == Mode::Braking {
                    regen
                } else {
                    0.0
                },
            ],
            fuel_gps: fuel_w / step.lhv_j_per_g,
            fuel_w,
            driveline_loss_w,
            wheel_w: [wheel_w, 0.0],
            friction_brake_w: friction_w,
            aux_w: step.aux_w,
            battery_w: p_chem,
            ..OperatingPoint::default()
        };
        if engine_on && p_fc > 0.0 {
            op.engine_radps = self.display_radps;
            op.engine_torque_nm = p_fc / self.display_radps;
        }
        op.machines[0] = MachinePoint {
            radps: 0.0,
            torque_nm: 0.0,
            el_w: em_el,
            loss_w: em_el - p_em,
            transmission_loss_w: 0.0,
        };
        // The battery's efficiency loss, booked as the second "machine" so
        // that terminal power = machines + auxiliaries still balances.
        op.machines[1] = MachinePoint {
            el_w: p_chem - p_el,
            loss_w: p_chem - p_el,
            ..MachinePoint::default()
        };
        Some(op)
    }
}
