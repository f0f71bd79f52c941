//! The vehicle: parameters from the vehicle file turned into SI-unit components
//! with their maps.
//!
//! - Engine: full-load torque `T_max(ω)` and fuel rate `ṁ(ω, T)` [g/s]; by default
//!   the fuel map is sampled from the Willans line `P_fuel = (T·ω + P_0(ω)) / e(ω)`.
//! - Electric machines (motor, ISG, generator): torque limit `min(T_max, P_max/ω)`
//!   and loss map `P_loss(ω, T)`, by default from `k0 + kc·T² + ki·ω + kw·ω³`;
//!   electrical power `T·ω + P_loss`.
//! - Gearbox: ratios, efficiencies and the shift schedule.
//! - Battery: see [`battery`].
//!
//! The layout that joins them, with its control grid, is built from a vehicle
//! by [`crate::powertrain`] (held by [`crate::model::Model`]); the vehicle never
//! uses it.

pub mod battery;
mod config;
pub mod fastsim;
pub mod library;
pub mod table;
pub mod thermal;

pub use battery::{current_a, Battery, BatteryLimit, BatteryStep, BatteryWeights};
pub use config::{
    fingerprint, BatteryConfig, ChassisConfig, ClutchConfig, ControlConfig, EfficiencyCurveConfig,
    EngineConfig, EngineThermalConfig, FactorsConfig, FastsimConfig, Fingerprint, GearChoice,
    GearboxConfig, GensetConfig, Kind, MachineConfig, MapConfig, PlanetaryConfig, PowertrainConfig,
    RgwdbConfig, ThermalEfficiencyConfig, VehicleConfig, DEFAULT_VEHICLE_TOML,
};

/// A vehicle's equivalence factors (see [`FactorsConfig`]).
pub type Factors = FactorsConfig;
use table::{grid, Map2, Table1};

use crate::error::VehicleError;

/// rpm → rad/s.
pub const RPM: f64 = std::f64::consts::PI / 30.0;

/// Combustion engine.
#[derive(Debug, Clone, PartialEq)]
pub struct Engine {
    /// Idle speed [rad/s]; the engine never runs slower.
    pub idle_radps: f64,
    /// Maximum speed [rad/s].
    pub max_radps: f64,
    /// Full-load torque over speed [rad/s → Nm].
    pub full_load: Table1,
    /// Fuel rate over speed × torque [rad/s, Nm → g/s].
    pub fuel_gps: Map2,
    /// Fuel per start \[g\].
    pub start_fuel_g: f64,
    /// Lower heating value [J/g].
    pub lhv_j_per_g: f64,
    /// Fuel density [g/L].
    pub density_g_per_l: f64,
    /// The lumped thermal model (`[engine.thermal]`); `None`: warm throughout.
    pub thermal: Option<thermal::EngineThermal>,
}

impl Engine {
    /// The least-fuel speed (on a 25 rpm grid from idle) and torque that give
    /// shaft power `p_w` \[W\], with their fuel rate (rad/s, Nm, g/s); `None`
    /// beyond the full-load curve.
    pub fn best_point(&self, p_w: f64) -> Option<(f64, f64, f64)> {
        let step = 25.0 * RPM;
        (0..)
            .map(|k| self.idle_radps + step * f64::from(k))
            .take_while(|&w| w <= self.max_radps)
            .filter_map(|w| {
                let t = p_w / w;
                (t <= self.full_load.eval(w)).then(|| (w, t, self.fuel_gps.eval(w, t)))
            })
            .min_by(|a, b| a.2.total_cmp(&b.2))
    }

    /// The best-efficiency line: at each of `n` shaft powers up to the peak,
    /// the speed (on a 25 rpm grid) and torque that give it with the least fuel
    /// (rad/s, Nm). Shaft powers the full-load curve cannot give are left out.
    pub fn best_efficiency_line(&self, n: usize) -> Vec<(f64, f64)> {
        let step = 25.0 * RPM;
        let peak = (0..)
            .map(|k| self.idle_radps + step * f64::from(k))
            .take_while(|&w| w <= self.max_radps)
            .map(|w| w * self.full_load.eval(w))
            .fold(0.0, f64::max);
        (1..=n)
            .filter_map(|k| self.best_point(peak * k as f64 / n as f64))
            .map(|(w, t, _)| (w, t))
            .collect()
    }

    /// How far engine operating points `(rad/s, Nm)` lie from the
    /// best-efficiency line at equal shaft power: the mean speed distance
    /// [rad/s] and the fuel they burn above the line's points, as a share
    /// (`Σ fuel / Σ fuel on the line − 1`). Points without shaft power are
    /// left out; `None` when none has.
    pub fn distance_to_best_line(&self, points: &[(f64, f64)]) -> Option<(f64, f64)> {
        let (mut dw, mut fuel, mut best, mut n) = (0.0, 0.0, 0.0, 0usize);
        for &(w, t) in points {
            let p = w * t;
            if p <= 0.0 {
                continue;
            }
            if let Some((wb, _, fb)) = self.best_point(p) {
                dw += (w - wb).abs();
                fuel += self.fuel_gps.eval(w, t);
                best += fb;
                n += 1;
            }
        }
        (n > 0 && best > 0.0).then(|| (dw / n as f64, fuel / best - 1.0))
    }
}

/// An electric machine with its transmission (rear motor or ISG).
#[derive(Debug, Clone, PartialEq)]
pub struct Machine {
    /// Machine speed over the speed it is geared to (wheel or crankshaft).
    pub ratio: f64,
    /// Transmission efficiency (gear or belt).
    pub efficiency: f64,
    /// Torque limit \[Nm\].
    pub max_torque_nm: f64,
    /// Power limit \[W\].
    pub max_power_w: f64,
    /// Speed limit [rad/s].
    pub max_radps: f64,
    /// Loss over speed × torque [rad/s, Nm → W].
    pub loss_w: Map2,
}

impl Machine {
    /// Torque limit at speed `w` (magnitude, both directions) \[Nm\].
    #[inline]
    pub fn torque_limit(&self, w_radps: f64) -> f64 {
        if w_radps <= 0.0 {
            self.max_torque_nm
        } else {
            self.max_torque_nm.min(self.max_power_w / w_radps)
        }
    }

    /// Electrical power `T·ω + P_loss(ω, T)` \[W\]; zero torque means the machine is
    /// declutched or unpowered and draws nothing.
    #[inline]
    pub fn electrical_w(&self, w_radps: f64, t_nm: f64) -> f64 {
        if t_nm == 0.0 {
            0.0
        } else {
            t_nm * w_radps + self.loss_w.eval(w_radps, t_nm)
        }
    }
}

/// Gearbox, final drive and shift schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct Gearbox {
    /// Gear ratios, first gear first.
    pub ratios: Vec<f64>,
    /// Final drive ratio.
    pub final_drive: f64,
    /// Gearbox times final-drive efficiency.
    pub efficiency: f64,
    /// Shift speed at light load [rad/s].
    pub shift_low_radps: f64,
    /// Shift speed at `shift_power_ref_w` [rad/s].
    pub shift_high_radps: f64,
    /// Wheel power at which the shift speed reaches its high value \[W\].
    pub shift_power_ref_w: f64,
}

impl Gearbox {
    /// The gearbox of a (validated) file section.
    pub fn from_config(g: &GearboxConfig) -> Gearbox {
        Gearbox {
            ratios: g.ratios.clone(),
            final_drive: g.final_drive_ratio,
            efficiency: g.gearbox_efficiency * g.final_drive_efficiency,
            shift_low_radps: g.shift_low_rpm * RPM,
            shift_high_radps: g.shift_high_rpm * RPM,
            shift_power_ref_w: g.shift_power_ref_kw * 1e3,
        }
    }

    /// The gear of the shift schedule (0-based) for wheel speed `w` [rad/s] and
    /// wheel torque `t` \[Nm\]: the highest gear whose engine speed reaches the
    /// load-dependent shift speed, then down while the engine alone could not give
    /// the wheel torque and the lower gear does not over-speed it.
    pub fn scheduled_gear(&self, e: &Engine, wheel_radps: f64, wheel_torque_nm: f64) -> usize {
        let g = self;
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
}

/// Body and road-load parameters (SI).
pub type Chassis = ChassisConfig;

/// A vehicle ready to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    /// The file it was built from.
    pub config: VehicleConfig,
    /// Body and road load.
    pub chassis: Chassis,
    /// Engine.
    pub engine: Engine,
    /// Battery.
    pub battery: Battery,
    /// Its equivalence factors, from the file's `[factors]` or derived by a
    /// sweep (`analysis::vehicle_factors`); `None` until then.
    pub factors: Option<Factors>,
}

fn map_from_config(m: &MapConfig) -> Map2 {
    let x = m.speed_rpm.iter().map(|n| n * RPM).collect();
    let z = m.values.iter().flatten().copied().collect();
    Map2::new(x, m.torque_nm.clone(), z)
}

fn map_to_config(m: &Map2) -> MapConfig {
    let ny = m.y().len();
    MapConfig {
        speed_rpm: m.x().iter().map(|w| w / RPM).collect(),
        torque_nm: m.y().to_vec(),
        values: m.z().chunks(ny).map(<[f64]>::to_vec).collect(),
    }
}

impl Machine {
    /// The machine of a (validated) file section, its loss map generated from the
    /// loss model unless the section gives one.
    pub fn from_config(c: &MachineConfig) -> Machine {
        let max_radps = c.max_speed_rpm * RPM;
        let speeds = || grid(0.0, max_radps, c.map_speed_step_rpm * RPM);
        let torques = || grid(-c.max_torque_nm, c.max_torque_nm, c.map_torque_step_nm);
        let loss_w = match (&c.loss_map, &c.efficiency_curve) {
            (Some(m), _) => map_from_config(m),
            (None, Some(curve)) => {
                Map2::from_fn(speeds(), torques(), |w, t| curve.machine_loss_w(w * t))
            }
            (None, None) => {
                let k = |x: Option<f64>| x.expect("validated: the loss model is complete");
                let (k0, kc, ki, kw) = (
                    k(c.loss_k0_w),
                    k(c.loss_kc_w_per_nm2),
                    k(c.loss_ki_w_s_per_rad),
                    k(c.loss_kw_w_s3_per_rad3),
                );
                Map2::from_fn(speeds(), torques(), |w, t| {
                    k0 + kc * t * t + ki * w + kw * w * w * w
                })
            }
        };
        Machine {
            ratio: c.gear_ratio,
            efficiency: c.transmission_efficiency,
            max_torque_nm: c.max_torque_nm,
            max_power_w: c.max_power_kw * 1e3,
            max_radps,
            loss_w,
        }
    }
}

/// Fuel power of the Willans model \[W\] at speed `w` [rad/s] and torque `t`
/// \[Nm\]; `None` when the file gives no Willans model (it has a fuel map).
pub fn willans_fuel_power_w(e: &EngineConfig, w_radps: f64, t_nm: f64) -> Option<f64> {
    let krpm = w_radps / RPM / 1000.0;
    let eff = e.willans_e0? - e.willans_e1? * krpm;
    let pme0_pa = 1e5
        * (e.friction_mep0_bar? + e.friction_mep1_bar? * krpm + e.friction_mep2_bar? * krpm * krpm);
    let p0_w = pme0_pa * e.displacement_l? * 1e-3 * w_radps / (4.0 * std::f64::consts::PI);
    Some((t_nm * w_radps + p0_w) / eff)
}

impl Vehicle {
    /// The built-in V60-PHEV-like vehicle.
    pub fn builtin() -> Self {
        Self::from_config(VehicleConfig::builtin())
            .expect("the built-in vehicle file is valid (tested)")
    }

    /// Loads and builds a vehicle file.
    pub fn load(path: &std::path::Path) -> Result<Self, VehicleError> {
        Self::from_config(VehicleConfig::load(path)?)
    }

    /// Builds the components from a configuration, validated first (every range,
    /// map and candidate count, as for a file): a configuration edited in code
    /// gets the same checks as one read from disk.
    pub fn from_config(config: VehicleConfig) -> Result<Self, VehicleError> {
        config.validate("vehicle configuration")?;
        Ok(Self::build(config))
    }

    fn build(config: VehicleConfig) -> Self {
        let e = &config.engine;
        let idle_radps = e.idle_speed_rpm * RPM;
        let max_radps = e.max_speed_rpm * RPM;
        let full_load = Table1::new(
            e.full_load_speed_rpm.iter().map(|n| n * RPM).collect(),
            e.full_load_torque_nm.clone(),
        );
        let lhv_j_per_g = e.fuel_lhv_mj_per_kg * 1e3;
        let fuel_gps = match (&e.fuel_map, e.map_speed_step_rpm, e.map_torque_step_nm) {
            (Some(m), _, _) => map_from_config(m),
            (None, Some(ds), Some(dt)) => {
                let t_peak = e.full_load_torque_nm.iter().copied().fold(0.0, f64::max);
                let speeds = grid(idle_radps, max_radps, ds * RPM);
                let torques = grid(0.0, t_peak, dt);
                match &e.efficiency_curve {
                    Some(curve) => Map2::from_fn(speeds, torques, |w, t| {
                        curve.fuel_power_w(w * t) / lhv_j_per_g
                    }),
                    None => Map2::from_fn(speeds, torques, |w, t| {
                        willans_fuel_power_w(e, w, t).expect(
                            "validated: without a fuel map the Willans fields are all there",
                        ) / lhv_j_per_g
                    }),
                }
            }
            _ => unreachable!("validated: a file without a fuel map has the map steps"),
        };
        let engine = Engine {
            idle_radps,
            max_radps,
            full_load,
            fuel_gps,
            start_fuel_g: e.start_fuel_g,
            lhv_j_per_g,
            density_g_per_l: e.fuel_density_kg_per_l * 1e3,
            thermal: e.thermal.as_ref().map(thermal::EngineThermal::from_config),
        };
        let b = &config.battery;
        let battery = Battery {
            capacity_ah: b.capacity_ah,
            voc: Table1::new(b.soc_breakpoints.clone(), b.voc_v.clone()),
            r_discharge: Table1::new(b.soc_breakpoints.clone(), b.r_discharge_ohm.clone()),
            r_charge: Table1::new(b.soc_breakpoints.clone(), b.r_charge_ohm.clone()),
            current_max_discharge_a: b.current_max_discharge_a,
            current_max_charge_a: b.current_max_charge_a,
            soc_min: b.soc_min,
            soc_max: b.soc_max,
            aux_power_w: b.aux_power_w,
        };
        Vehicle {
            chassis: config.chassis.clone(),
            engine,
            battery,
            factors: config.factors,
            config,
        }
    }

    /// The configuration with the maps in use written out as tables (the format of
    /// `fuel_map` and `loss_map`), for a user who wants to edit them.
    pub fn config_with_maps(&self) -> VehicleConfig {
        let mut c = self.config.clone();
        c.engine.fuel_map = Some(map_to_config(&self.engine.fuel_gps));
        c.engine.efficiency_curve = None;
        // The machine sections a file has are its layout's (validated), each
        // built as the layout builds it.
        for m in [Some(&mut c.motor), c.isg.as_mut(), c.generator.as_mut()]
            .into_iter()
            .flatten()
        {
            m.loss_map = Some(map_to_config(&Machine::from_config(m).loss_w));
            m.efficiency_curve = None;
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Best efficiency of a machine map over its operating range (motoring).
    fn peak_efficiency(m: &Machine) -> f64 {
        let mut best: f64 = 0.0;
        for i in 1..=100 {
            let w = m.max_radps * f64::from(i) / 100.0;
            for j in 1..=100 {
                let t = m.torque_limit(w) * f64::from(j) / 100.0;
                best = best.max(t * w / m.electrical_w(w, t));
            }
        }
        best
    }

    #[test]
    fn default_components_match_their_documented_figures() {
        let v = Vehicle::builtin();
        let em = peak_efficiency(&Machine::from_config(&v.config.motor));
        assert!((0.93..=0.955).contains(&em), "EM peak efficiency {em}");
        let isg = peak_efficiency(&Machine::from_config(v.config.isg.as_ref().unwrap()));
        assert!((0.88..=0.95).contains(&isg), "ISG peak efficiency {isg}");
        // Rated power 158 kW within 1 %.
        let p_max = (0..=370)
            .map(|n| f64::from(n) * 10.0 + 800.0)
            .map(|n| n * RPM * v.engine.full_load.eval(n * RPM))
            .fold(0.0, f64::max);
        assert!((p_max / 158e3 - 1.0).abs() < 0.01, "{p_max}");
        // Best BSFC near 208 g/kWh; idle fuel about 0.35 L/h (default.toml comments).
        let w = 2000.0 * RPM;
        let bsfc = v.engine.fuel_gps.eval(w, 440.0) / (440.0 * w) * 3.6e6;
        assert!((bsfc - 208.0).abs() < 2.0, "{bsfc}");
        let idle_lph =
            v.engine.fuel_gps.eval(v.engine.idle_radps, 0.0) * 3600.0 / v.engine.density_g_per_l;
        assert!((idle_lph - 0.35).abs() < 0.02, "{idle_lph}");
    }

    #[test]
    fn map_override_round_trips() {
        let v = Vehicle::builtin();
        let again = Vehicle::from_config(v.config_with_maps()).unwrap();
        // Axes pass through rpm and back, so compare values, not bits.
        for &(w, t) in &[(100.0, 50.0), (300.0, 420.0), (471.0, 0.0)] {
            let (a, b) = (
                v.engine.fuel_gps.eval(w, t),
                again.engine.fuel_gps.eval(w, t),
            );
            assert!((a - b).abs() <= 1e-12 * a.abs(), "{a} {b}");
        }
        let (a, b) = (
            Machine::from_config(&v.config.motor),
            Machine::from_config(&again.config.motor),
        );
        assert_eq!(a.loss_w.z(), b.loss_w.z());
        let text = v.config_with_maps().to_toml();
        VehicleConfig::from_toml(&text, "maps").unwrap();
        // With a fuel map the Willans fields are not needed …
        let mut c = v.config_with_maps();
        c.engine.willans_e0 = None;
        c.engine.friction_mep1_bar = None;
        c.engine.map_speed_step_rpm = None;
        let bare = Vehicle::from_config(c).unwrap();
        assert_eq!(bare.engine.fuel_gps.z(), again.engine.fuel_gps.z());
        // … without one they are, and the error names the first missing.
        let mut c = v.config.clone();
        c.engine.friction_mep1_bar = None;
        let err = Vehicle::from_config(c).unwrap_err().to_string();
        assert!(
            err.contains("engine.friction_mep1_bar") && err.contains("fuel_map"),
            "{err}"
        );
    }
}
