//! The engine's lumped thermal model: FASTSim 3's `FuelConverterThermal`
//! (fastsim-core 3.1.0, `src/vehicle/powertrain/fuel_converter.rs`), written
//! from its equations. One temperature `T` stands for block and coolant.
//!
//! Per step of length `dt`, from the previous step's fuel power `P_fuel`,
//! shaft power `P_shaft` (propulsion and auxiliaries) and achieved speed `v`
//! (FASTSim solves the thermal model first in a step, on the values the last
//! step left):
//!
//! - heat from combustion to the block, bounded by conduction from the gas at
//!   the adiabatic flame temperature and by a share of the fuel heat:
//!   `Q_comb = min(G·(T_ad − T), f_max·(P_fuel − P_shaft))`;
//! - thermostat opening `s = clamp((T − T_open)/ΔT, 0, 1)`;
//! - heat transfer coefficient to ambient: stopped (`v < 1 m/s`)
//!   `h = (1 + s·ε_rad)·h_stop`; moving, the sphere correlation (Incropera,
//!   eq. 7.44, as FASTSim uses it) on the air film at `(T + T_amb)/2`:
//!   `h = s · C·Re^m·Pr^(1/3)·k/L`, `Re = ρ·v·L/μ`;
//! - heat to ambient `Q_amb = h·π·L²/4·(T − T_amb)`;
//! - `T' = T + (Q_comb − Q_amb)·dt/C_th`;
//! - the efficiency coefficient at `T'` ([`EngineThermal::coefficient_at`]),
//!   which multiplies the engine's efficiency in the step.
//!
//! One simplification, stated: FASTSim recomputes `T_ad` each step from the
//! block temperature (air and octane internal energies); here it is a constant
//! of the file (FASTSim's value at 22 °C). It enters only through the bound
//! `G·(T_ad − T)`, which for the bundled Sonata (G = 2179 W/K) is above 6 MW,
//! while `f_max·P_heat` stays below 0.2 MW: the bound never binds and `T_ad`
//! changes no result. No cabin draws heat (FASTSim's `pwr_thrml_fc_to_cab`
//! is zero without an HVAC model).

use super::config::{EngineThermalConfig, ThermalEfficiencyConfig};

/// Air at FASTSim's standard elevation (180 m): pressure \[Pa\] of the standard
/// atmosphere there, `101 290·((288.19 − 0.00649·180)/288.08)^5.256`.
fn standard_pressure_pa() -> f64 {
    let t: f64 = 15.04 - 0.00649 * 180.0 + 273.15;
    101.29e3 * (t / 288.08).powf(5.256)
}

/// Gas constant of air [J/(kg·K)].
const R_AIR: f64 = 287.0;

/// Speed below which the car counts as stopped for the heat transfer \[m/s\].
const STOPPED_MPS: f64 = 1.0;

/// Air properties at 1 atm against temperature [°C], as tabulated by
/// fastsim-core 3.1.0 (`gas_properties.rs`): dynamic viscosity [Pa·s],
/// specific heat cp [J/(kg·K)], thermal conductivity [W/(m·K)]. Published
/// data, interpolated linearly (clamped at the ends).
const AIR_T_C: [f64; 25] = [
    -60.,
    -57.03690616,
    -53.1958198,
    -48.21658352,
    -41.7619528,
    -33.39475442,
    -22.54827664,
    -8.48788571,
    9.73873099,
    33.36606527,
    63.99440042,
    103.69819869,
    155.16660498,
    221.88558305,
    308.37402042,
    420.48979341,
    565.82652205,
    754.22788725,
    998.45434496,
    1315.04739396,
    1725.44993435,
    2257.45859876,
    2947.10642291,
    3841.10336915,
    5000.,
];
const AIR_MU: [f64; 25] = [
    1.4067e-05, 1.4230e-05, 1.4440e-05, 1.4711e-05, 1.5058e-05, 1.5502e-05, 1.6069e-05, 1.6791e-05,
    1.7703e-05, 1.8850e-05, 2.0283e-05, 2.2058e-05, 2.4240e-05, 2.6899e-05, 3.0112e-05, 3.3966e-05,
    3.8567e-05, 4.4049e-05, 5.0595e-05, 5.8464e-05, 6.8036e-05, 7.9878e-05, 9.4840e-05, 1.1423e-04,
    1.4006e-04,
];
const AIR_CP: [f64; 25] = [
    1006.2, 1006.1, 1006., 1005.9, 1005.7, 1005.6, 1005.5, 1005.6, 1005.9, 1006.6, 1008.3, 1011.6,
    1017.9, 1028.9, 1047., 1073.4, 1107.6, 1146.1, 1184.5, 1219.5, 1250.1, 1277.1, 1301.7, 1324.5,
    1347.,
];
const AIR_K: [f64; 25] = [
    0.019597, 0.019841, 0.020156, 0.020561, 0.021083, 0.021753, 0.022612, 0.023708, 0.025102,
    0.026867, 0.02909, 0.031875, 0.035342, 0.039633, 0.044917, 0.051398, 0.059334, 0.069059,
    0.081025, 0.095855, 0.11442, 0.13797, 0.16828, 0.20795, 0.26081,
];

/// Linear interpolation in the air table at `t_c` [°C] of `f(i)`, clamped.
fn air(t_c: f64, f: impl Fn(usize) -> f64) -> f64 {
    let n = AIR_T_C.len();
    if t_c <= AIR_T_C[0] {
        return f(0);
    }
    if t_c >= AIR_T_C[n - 1] {
        return f(n - 1);
    }
    let i = AIR_T_C.partition_point(|&x| x <= t_c) - 1;
    let w = (t_c - AIR_T_C[i]) / (AIR_T_C[i + 1] - AIR_T_C[i]);
    f(i) + w * (f(i + 1) - f(i))
}

/// The sphere correlation's `(C, m)` by Reynolds number (Incropera, Table 7.2
/// as FASTSim applies it to the engine).
fn sphere_correlation(re: f64) -> (f64, f64) {
    if re < 4.0 {
        (0.989, 0.330)
    } else if re < 40.0 {
        (0.911, 0.385)
    } else if re < 4e3 {
        (0.683, 0.466)
    } else if re < 40e3 {
        (0.193, 0.618)
    } else {
        (0.027, 0.805)
    }
}

/// The efficiency coefficient's law (FASTSim's `fc_eff_model`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EfficiencyModel {
    /// `max(minimum, 1 − exp(−(T − offset_k)/lag_k))`.
    Exponential {
        /// \[K\]
        offset_k: f64,
        /// \[K\]
        lag_k: f64,
        /// Floor.
        minimum: f64,
    },
    /// `max(minimum, min(1, offset + slope_per_k·T))`.
    Linear {
        /// At 0 K.
        offset: f64,
        /// [1/K]
        slope_per_k: f64,
        /// Floor.
        minimum: f64,
    },
}

/// The engine's thermal parameters (see the module documentation), SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineThermal {
    /// Heat capacitance `C_th` [J/K].
    pub heat_capacitance_j_per_k: f64,
    /// Characteristic length `L` \[m\].
    pub length_m: f64,
    /// Heat transfer coefficient stopped `h_stop` [W/(m²·K)].
    pub htc_stop_w_per_m2k: f64,
    /// Conductance from combustion `G` [W/K].
    pub conductance_from_comb_w_per_k: f64,
    /// `f_max`.
    pub max_frac_from_comb: f64,
    /// `T_open` \[K\].
    pub tstat_start_open_k: f64,
    /// `ΔT` \[K\].
    pub tstat_delta_k: f64,
    /// `ε_rad`.
    pub radiator_effectiveness: f64,
    /// `T_ad` \[K\].
    pub adiabatic_flame_temp_k: f64,
    /// `T_amb` \[K\].
    pub ambient_k: f64,
    /// The start temperature the file gives \[K\].
    pub temp_start_k: f64,
    /// The efficiency coefficient's law.
    pub efficiency: EfficiencyModel,
}

/// One thermal step's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalStep {
    /// Temperature at the step's end \[K\].
    pub temp_k: f64,
    /// Efficiency coefficient at that temperature.
    pub coefficient: f64,
    /// Heat from combustion into the block \[W\].
    pub heat_from_comb_w: f64,
    /// Heat from the block to ambient \[W\].
    pub heat_to_ambient_w: f64,
}

impl EngineThermal {
    /// From the (validated) `[engine.thermal]` section.
    pub fn from_config(c: &EngineThermalConfig) -> Self {
        EngineThermal {
            heat_capacitance_j_per_k: c.heat_capacitance_j_per_k,
            length_m: c.length_for_convection_m,
            htc_stop_w_per_m2k: c.htc_to_amb_stop_w_per_m2k,
            conductance_from_comb_w_per_k: c.conductance_from_comb_w_per_k,
            max_frac_from_comb: c.max_frac_from_comb,
            tstat_start_open_k: c.tstat_start_open_k,
            tstat_delta_k: c.tstat_delta_k,
            radiator_effectiveness: c.radiator_effectiveness,
            adiabatic_flame_temp_k: c.adiabatic_flame_temp_k,
            ambient_k: c.ambient_k,
            temp_start_k: c.temp_start_k,
            efficiency: match c.efficiency {
                ThermalEfficiencyConfig::Exponential {
                    offset_k,
                    lag_k,
                    minimum,
                } => EfficiencyModel::Exponential {
                    offset_k,
                    lag_k,
                    minimum,
                },
                ThermalEfficiencyConfig::Linear {
                    offset,
                    slope_per_k,
                    minimum,
                } => EfficiencyModel::Linear {
                    offset,
                    slope_per_k,
                    minimum,
                },
            },
        }
    }

    /// The section it comes from (an exported problem carries it, with the
    /// start and ambient a run has set).
    pub fn to_config(&self) -> EngineThermalConfig {
        EngineThermalConfig {
            heat_capacitance_j_per_k: self.heat_capacitance_j_per_k,
            length_for_convection_m: self.length_m,
            htc_to_amb_stop_w_per_m2k: self.htc_stop_w_per_m2k,
            conductance_from_comb_w_per_k: self.conductance_from_comb_w_per_k,
            max_frac_from_comb: self.max_frac_from_comb,
            tstat_start_open_k: self.tstat_start_open_k,
            tstat_delta_k: self.tstat_delta_k,
            radiator_effectiveness: self.radiator_effectiveness,
            adiabatic_flame_temp_k: self.adiabatic_flame_temp_k,
            ambient_k: self.ambient_k,
            temp_start_k: self.temp_start_k,
            efficiency: match self.efficiency {
                EfficiencyModel::Exponential {
                    offset_k,
                    lag_k,
                    minimum,
                } => ThermalEfficiencyConfig::Exponential {
                    offset_k,
                    lag_k,
                    minimum,
                },
                EfficiencyModel::Linear {
                    offset,
                    slope_per_k,
                    minimum,
                } => ThermalEfficiencyConfig::Linear {
                    offset,
                    slope_per_k,
                    minimum,
                },
            },
        }
    }

    /// The coefficient `c(T)` that multiplies the engine's efficiency at
    /// temperature `t_k` (in `[minimum, 1]`).
    pub fn coefficient_at(&self, t_k: f64) -> f64 {
        match self.efficiency {
            EfficiencyModel::Exponential {
                offset_k,
                lag_k,
                minimum,
            } => (1.0 - (-(t_k - offset_k) / lag_k).exp()).max(minimum),
            EfficiencyModel::Linear {
                offset,
                slope_per_k,
                minimum,
            } => (offset + slope_per_k * t_k).min(1.0).max(minimum),
        }
    }

    /// Thermostat opening at `t_k`, in \[0, 1\].
    pub fn thermostat_open(&self, t_k: f64) -> f64 {
        ((t_k - self.tstat_start_open_k) / self.tstat_delta_k).clamp(0.0, 1.0)
    }

    /// Heat from the block at `t_k` to ambient with the car at `speed_mps` \[W\].
    pub fn heat_to_ambient_w(&self, t_k: f64, speed_mps: f64) -> f64 {
        let open = self.thermostat_open(t_k);
        let h = if speed_mps < STOPPED_MPS {
            (1.0 + open * self.radiator_effectiveness) * self.htc_stop_w_per_m2k
        } else {
            let film_k = 0.5 * (t_k + self.ambient_k);
            let film_c = film_k - 273.15;
            let rho = standard_pressure_pa() / (R_AIR * film_k);
            let mu = air(film_c, |i| AIR_MU[i]);
            let re = rho * speed_mps * self.length_m / mu;
            let pr = air(film_c, |i| AIR_MU[i] * AIR_CP[i] / AIR_K[i]);
            let k = air(film_c, |i| AIR_K[i]);
            let (c, m) = sphere_correlation(re);
            open * c * re.powf(m) * pr.cbrt() * k / self.length_m
        };
        let area = std::f64::consts::PI * self.length_m * self.length_m / 4.0;
        h * area * (t_k - self.ambient_k)
    }

    /// One step of `dt_s` from temperature `t_k`, with the previous step's
    /// fuel power `fuel_w`, shaft power `shaft_w` (propulsion and auxiliaries,
    /// both 0 with the engine off) and achieved speed `speed_mps`.
    pub fn step(
        &self,
        t_k: f64,
        fuel_w: f64,
        shaft_w: f64,
        speed_mps: f64,
        dt_s: f64,
    ) -> ThermalStep {
        let heat_from_comb_w = (self.conductance_from_comb_w_per_k
            * (self.adiabatic_flame_temp_k - t_k))
            .min(self.max_frac_from_comb * (fuel_w - shaft_w));
        let heat_to_ambient_w = self.heat_to_ambient_w(t_k, speed_mps);
        let temp_k =
            t_k + (heat_from_comb_w - heat_to_ambient_w) * dt_s / self.heat_capacitance_j_per_k;
        ThermalStep {
            temp_k,
            coefficient: self.coefficient_at(temp_k),
            heat_from_comb_w,
            heat_to_ambient_w,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bundled Sonata's `fc.thrml` (FASTSim 3.1.0).
    fn sonata() -> EngineThermal {
        EngineThermal {
            heat_capacitance_j_per_k: 72132.17831078888,
            length_m: 0.5427107485587468,
            htc_stop_w_per_m2k: 60.7820169953251,
            conductance_from_comb_w_per_k: 2178.965385428629,
            max_frac_from_comb: 0.5,
            tstat_start_open_k: 358.15,
            tstat_delta_k: 5.0,
            radiator_effectiveness: 168.06311964877182,
            adiabatic_flame_temp_k: 3153.8328742654194,
            ambient_k: 295.15,
            temp_start_k: 295.15,
            efficiency: EfficiencyModel::Exponential {
                offset_k: 320.1873803210462,
                lag_k: 24.998774179607892,
                minimum: 0.1927168135089094,
            },
        }
    }

    #[test]
    fn coefficient_matches_the_issue_figures() {
        let th = sonata();
        // The floor at 22 °C, 0.79 … 0.98 warm (issue 30's figures).
        assert!((th.coefficient_at(295.15) - 0.1927).abs() < 1e-4);
        assert!((th.coefficient_at(359.0) - 0.789).abs() < 0.01);
        assert!(th.coefficient_at(420.0) <= 1.0);
    }

    #[test]
    fn at_ambient_with_no_fuel_nothing_moves() {
        let th = sonata();
        let s = th.step(295.15, 0.0, 0.0, 10.0, 1.0);
        assert!((s.temp_k - 295.15).abs() < 1e-12);
        assert!(s.heat_to_ambient_w.abs() < 1e-12);
    }

    #[test]
    fn warms_with_fuel_and_cools_at_rest() {
        let th = sonata();
        // 30 kW of fuel, 10 kW shaft: half of the 20 kW heat to the block.
        let s = th.step(300.0, 30e3, 10e3, 0.0, 1.0);
        assert!((s.heat_from_comb_w - 10e3).abs() < 1e-9);
        assert!(s.temp_k > 300.0);
        // Thermostat open, stopped: the radiator cools a hot engine.
        let s = th.step(370.0, 0.0, 0.0, 0.0, 1.0);
        assert!(s.temp_k < 370.0);
        let closed = th.heat_to_ambient_w(340.0, 0.0);
        let open = th.heat_to_ambient_w(370.0, 0.0);
        assert!(open > 50.0 * closed);
        // Moving with the thermostat closed: no convection (FASTSim scales the
        // moving coefficient by the opening).
        assert!(th.heat_to_ambient_w(340.0, 20.0).abs() < 1e-12);
        assert!(th.heat_to_ambient_w(370.0, 20.0) > 0.0);
    }

    #[test]
    fn linear_model_is_bounded() {
        let mut th = sonata();
        th.efficiency = EfficiencyModel::Linear {
            offset: -2.0,
            slope_per_k: 0.008,
            minimum: 0.2,
        };
        assert!((th.coefficient_at(250.0) - 0.2).abs() < 1e-12);
        assert!((th.coefficient_at(350.0) - 0.8).abs() < 1e-12);
        assert!((th.coefficient_at(400.0) - 1.0).abs() < 1e-12);
    }
}
