//! Importing FASTSim 3 vehicle files (NREL's simulator, YAML) of hybrids as
//! emsbench vehicle files. Every value is read by its path in the file
//! (`pt_type.HEV.fc.eff_interp_from_pwr_out`), and an error names that path.
//! `docs/fastsim-import.md` documents every mapping and assumption; the
//! written TOML names them field by field.
//!
//! Chassis mappings (FASTSim → emsbench):
//! - `mass_kilograms` (the test mass FASTSim simulates with) → `chassis.mass_kg`;
//! - `chassis.drag_coef`, `chassis.frontal_area_square_meters`,
//!   `chassis.wheel_rr_coef`, `chassis.wheel_radius_meters` → drag coefficient,
//!   frontal area, rolling resistance, wheel radius;
//! - `chassis.num_wheels × chassis.wheel_inertia_kilogram_square_meters / r²`
//!   as an equivalent mass → `rotating_mass_factor = 1 + that / mass` (FASTSim
//!   counts the wheels' inertia only);
//! - `chassis.drive_axle_weight_frac` → `driven_axle_brake_share`;
//! - air density: FASTSim 3's default, 1.172 kg/m³ (22 °C at 180 m elevation;
//!   fastsim-core's `STD_DENSITY`), not in the file; gravity 9.81 m/s².

use std::fmt::Write as _;

use yaml_rust2::{Yaml, YamlLoader};

use super::config::{
    ChassisConfig, EngineThermalConfig, Kind, RgwdbConfig, ThermalEfficiencyConfig, VehicleConfig,
};
use crate::error::VehicleError;

/// FASTSim 3's default air density [kg/m³].
pub const FASTSIM_AIR_DENSITY_KGPM3: f64 = 1.172;

/// FASTSim's default ambient and battery temperature [°C] (295.15 K), where a
/// temperature-dependent battery efficiency is read.
pub const FASTSIM_BATTERY_TEMPERATURE_C: f64 = 22.0;

/// FASTSim's ambient temperature \[K\] (its cycles' default `temp_amb_air`,
/// 22 °C), the engine thermal model's ambient.
pub const FASTSIM_AMBIENT_K: f64 = 295.15;

/// FASTSim 3's adiabatic flame temperature of petrol burnt at 22 °C \[K\]
/// (`TE_ADIABATIC_STD`, the `te_adiabatic_kelvin` its files' thermal state
/// holds at rest); see [`crate::vehicle::thermal`] for why a constant.
pub const FASTSIM_ADIABATIC_FLAME_K: f64 = 3153.8328742654194;

/// Nominal battery voltage of an import \[V\]. FASTSim's battery has an energy
/// and no voltage; with the resistance and current limits derived in power
/// (see [`Import`]) the voltage changes no result, only the units of the
/// current columns.
pub const IMPORT_BATTERY_VOLTAGE_V: f64 = 250.0;

/// Engine speeds of an import, which FASTSim's power-based engine does not
/// have \[rpm\]: idle, the speed from which it gives its peak power (flat torque
/// below), and the maximum.
pub const IMPORT_ENGINE_SPEEDS_RPM: [f64; 3] = [1000.0, 4500.0, 5500.0];

/// Speed from which a P2 import's motor gives its peak power (flat torque
/// below) \[rpm\]: FASTSim's machine has a power rating only.
pub const IMPORT_MOTOR_BASE_RPM: f64 = 1500.0;

/// The layouts an import can take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImportKind {
    /// P2 parallel: FASTSim's own HEV topology (engine, one motor, one
    /// transmission), with an assumed six-speed gearbox.
    P2,
    /// Power-split (THS-II): the planetary, MG1 and MG2's gearing from the
    /// 2016 Toyota Prius's published figures.
    PowerSplit,
    /// FASTSim 3's own power-based HEV abstraction, with its controller's
    /// parameters (`fastsim-rgwdb`).
    Fastsim,
}

impl ImportKind {
    /// Every kind an import can take, with its `--kind` name and what it
    /// means: the one list the command line's help and its refusal read (a
    /// new kind is added here and in the `match`es below).
    pub const ALL: [ImportKind; 3] = [ImportKind::P2, ImportKind::PowerSplit, ImportKind::Fastsim];

    /// Its `--kind` name.
    pub fn name(self) -> &'static str {
        match self {
            ImportKind::P2 => "p2",
            ImportKind::PowerSplit => "power-split",
            ImportKind::Fastsim => "fastsim",
        }
    }

    /// What it writes, in a line.
    pub fn meaning(self) -> &'static str {
        match self {
            ImportKind::P2 => {
                "P2 parallel: FASTSim's own HEV topology (engine, one motor, one \
                 transmission) with an assumed six-speed gearbox and the gear as a control"
            }
            ImportKind::PowerSplit => {
                "power-split (THS-II): the planetary, MG1 and MG2's gearing from the 2016 \
                 Toyota Prius's published figures (for Toyota and Lexus hybrids)"
            }
            ImportKind::Fastsim => {
                "FASTSim's own power-based HEV: engine and motor power through one \
                 transmission efficiency at any speed, FASTSim's battery efficiency, \
                 engine ramp and controller (`--strategy fastsim-rgwdb`): parity with FASTSim"
            }
        }
    }

    /// The kind of a `--kind` name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The kinds as a list for a message: `  p2: …` per line.
    pub fn list() -> String {
        Self::ALL
            .iter()
            .map(|k| format!("  {}: {}", k.name(), k.meaning()))
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// The layout it writes.
    pub fn kind(self) -> Kind {
        match self {
            ImportKind::P2 => Kind::P2,
            ImportKind::PowerSplit => Kind::PowerSplit,
            ImportKind::Fastsim => Kind::Fastsim,
        }
    }
}

/// An efficiency curve read from the file: output power as a fraction of the
/// component's peak, efficiency.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Output power over peak power, from 0, strictly increasing, to ≥ 1.
    pub fraction: Vec<f64>,
    /// Efficiency at each.
    pub efficiency: Vec<f64>,
}

/// What the importer read and derived, before it is written as TOML.
#[derive(Debug, Clone, PartialEq)]
pub struct Import {
    /// The car's name in the file.
    pub name: String,
    /// `HEV` or `PHEV`.
    pub hybrid: &'static str,
    /// The chassis.
    pub chassis: ChassisConfig,
    /// Engine peak power \[W\] (`fc.pwr_out_max_watts`).
    pub engine_peak_w: f64,
    /// Engine efficiency against output power (`fc.eff_interp_from_pwr_out`).
    pub engine_curve: Curve,
    /// Fuel power at no output with the engine on \[W\] (`fc.pwr_idle_fuel_watts`).
    pub idle_fuel_w: f64,
    /// Motor peak power \[W\] (`em.pwr_out_max_watts`).
    pub motor_peak_w: f64,
    /// Motor efficiency against output power (`em.eff_interp_achieved`).
    pub motor_curve: Curve,
    /// Driveline efficiency (`transmission.eff_interp`).
    pub transmission_efficiency: f64,
    /// Battery energy \[J\] (`res.energy_capacity_joules`).
    pub battery_energy_j: f64,
    /// SoC window (`res.min_soc`, `res.max_soc`).
    pub soc_window: (f64, f64),
    /// The battery power both resistances are matched at \[W\]: the lesser of
    /// `res.pwr_out_max_watts` and what the motor draws at its peak plus the
    /// auxiliaries.
    pub battery_power_w: f64,
    /// FASTSim's battery efficiency at that power, discharging and charging.
    pub battery_efficiency: (f64, f64),
    /// How the efficiency was read (for the file's comments).
    pub battery_efficiency_source: String,
    /// Auxiliary load \[W\] (`pwr_aux_base_watts`).
    pub aux_w: f64,
    /// The engine's thermal model (`fc.thrml.FuelConverterThermal`), if any.
    pub thermal: Option<EngineThermalConfig>,
    /// What the file holds and the import leaves out, by path and why.
    pub left_out: Vec<(String, &'static str)>,
    /// The battery's rating \[W\] (`res.pwr_out_max_watts`).
    pub battery_max_w: f64,
    /// The battery's efficiency against C-rate (`res.eff_interp`), and how it
    /// was read.
    pub battery_curve: (Vec<f64>, Vec<f64>, String),
    /// The engine's ramp \[s\] and its floor \[W\] (`fc.pwr_ramp_lag_seconds`,
    /// `fc.pwr_out_max_init_watts`), if the file has them.
    pub engine_ramp: Option<(f64, f64)>,
    /// FASTSim's controller (`pt_cntrl.RGWDB`), if the file's is one.
    pub controller: Option<RgwdbConfig>,
}

/// A parsed FASTSim vehicle file.
#[derive(Debug, Clone)]
pub struct FastsimFile {
    doc: Yaml,
    file: String,
}

impl FastsimFile {
    /// Parses a FASTSim vehicle file's text; `file` names it in errors. A YAML
    /// that is not a FASTSim vehicle (no `pt_type`, no `chassis`) is refused.
    pub fn parse(text: &str, file: &str) -> Result<Self, VehicleError> {
        let docs = YamlLoader::load_from_str(text).map_err(|e| VehicleError::Parse {
            file: file.to_string(),
            message: format!("not a YAML file: {e}"),
        })?;
        let doc = docs.into_iter().next().ok_or_else(|| VehicleError::Parse {
            file: file.to_string(),
            message: "an empty YAML file, not a FASTSim vehicle".into(),
        })?;
        let f = FastsimFile {
            doc,
            file: file.to_string(),
        };
        for key in ["pt_type", "chassis", "mass_kilograms"] {
            if f.doc[key].is_badvalue() {
                return Err(f.invalid(
                    key,
                    "missing: this is not a FASTSim 3 vehicle file (it has `name`, `pt_type`, `chassis`, `mass_kilograms`, …)".into(),
                ));
            }
        }
        Ok(f)
    }

    /// Reads and parses a FASTSim vehicle file.
    pub fn load(path: &std::path::Path) -> Result<Self, VehicleError> {
        Self::parse(
            &super::config::read_text(path)?,
            &path.display().to_string(),
        )
    }

    fn invalid(&self, path: &str, reason: String) -> VehicleError {
        VehicleError::Invalid {
            file: self.file.clone(),
            field: path.to_string(),
            reason,
        }
    }

    /// The node at a dotted path.
    fn node(&self, path: &str) -> Result<&Yaml, VehicleError> {
        let mut y = &self.doc;
        for key in path.split('.') {
            y = &y[key];
            if y.is_badvalue() {
                return Err(self.invalid(path, "missing".into()));
            }
        }
        Ok(y)
    }

    /// The node at a dotted path, if there.
    fn get(&self, path: &str) -> Option<&Yaml> {
        self.node(path).ok()
    }

    /// The sequence of finite numbers at a node (`path` names it in errors).
    fn numbers_of(&self, y: &Yaml, path: &str) -> Result<Vec<f64>, VehicleError> {
        let seq = y
            .as_vec()
            .ok_or_else(|| self.invalid(path, format!("{y:?} is not a list of numbers")))?;
        seq.iter()
            .enumerate()
            .map(|(i, x)| {
                match x {
                    Yaml::Real(_) => x.as_f64(),
                    Yaml::Integer(n) => Some(*n as f64),
                    _ => None,
                }
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    self.invalid(path, format!("entry {i}, {x:?}, is not a finite number"))
                })
            })
            .collect()
    }

    /// A one-dimensional efficiency interpolator at `path` (`data.grid` with one
    /// axis of output-power fractions, `data.values`, linear): its grid must
    /// start at 0, rise strictly and reach 1 (FASTSim refuses to extrapolate).
    pub fn curve(&self, path: &str) -> Result<Curve, VehicleError> {
        let node = self.node(path)?;
        let grid_path = format!("{path}.data.grid");
        let values_path = format!("{path}.data.values");
        let grid = self.node(&grid_path)?;
        let axes = grid
            .as_vec()
            .ok_or_else(|| self.invalid(&grid_path, "is not a list of axes".into()))?;
        if axes.len() != 1 {
            return Err(self.invalid(
                &grid_path,
                format!("{} axes: only an efficiency against output power alone (one axis) can be imported", axes.len()),
            ));
        }
        let fraction = self.numbers_of(&axes[0], &grid_path)?;
        let efficiency = self.numbers_of(self.node(&values_path)?, &values_path)?;
        match node["strategy"].as_str() {
            Some("Linear") => {}
            _ => {
                return Err(self.invalid(
                    &format!("{path}.strategy"),
                    format!(
                        "{:?}: only linear interpolation (`Linear`) is represented",
                        node["strategy"]
                    ),
                ))
            }
        }
        if fraction.len() < 2 || fraction.len() != efficiency.len() {
            return Err(self.invalid(
                &values_path,
                format!(
                    "{} values for {} grid points: they must pair up (at least two)",
                    efficiency.len(),
                    fraction.len()
                ),
            ));
        }
        if let Some(i) = (1..fraction.len()).find(|&i| fraction[i] <= fraction[i - 1]) {
            return Err(self.invalid(
                &grid_path,
                format!(
                    "not monotone: point {i} ({}) does not rise above point {} ({})",
                    fraction[i],
                    i - 1,
                    fraction[i - 1]
                ),
            ));
        }
        if fraction[0] != 0.0 || fraction[fraction.len() - 1] < 1.0 {
            return Err(self.invalid(
                &grid_path,
                format!(
                    "runs from {} to {}: it must cover 0 to 1 (no output to peak power)",
                    fraction[0],
                    fraction[fraction.len() - 1]
                ),
            ));
        }
        if let Some((i, e)) = efficiency
            .iter()
            .enumerate()
            .find(|(_, &e)| !(e > 0.0 && e <= 1.0))
        {
            return Err(self.invalid(
                &values_path,
                format!("entry {i}, {e}, is not an efficiency in (0, 1]"),
            ));
        }
        Ok(Curve {
            fraction,
            efficiency,
        })
    }

    /// A constant efficiency at `path`: a number, or `{Constant: x}`.
    fn constant_efficiency(&self, path: &str) -> Result<f64, VehicleError> {
        let y = self.node(path)?;
        let x = match y {
            Yaml::Real(_) | Yaml::Integer(_) => self.number(path)?,
            Yaml::Hash(_) if !y["Constant"].is_badvalue() => {
                self.number(&format!("{path}.Constant"))?
            }
            _ => {
                return Err(self.invalid(
                    path,
                    format!("{y:?}: only a constant driveline efficiency can be imported"),
                ))
            }
        };
        if !(x > 0.0 && x <= 1.0) {
            return Err(self.invalid(path, format!("{x} is not an efficiency in (0, 1]")));
        }
        Ok(x)
    }

    /// The battery's discharge and charge efficiencies at C-rate `c` (1/h):
    /// `Constant`, `CRate` (one axis) or `CRateTemperature` (at
    /// [`FASTSIM_BATTERY_TEMPERATURE_C`]), linear and clamped as FASTSim does.
    fn battery_efficiency(&self, path: &str, c: f64) -> Result<((f64, f64), String), VehicleError> {
        let (rates, values, how) = self.battery_curve(path)?;
        if rates.len() == 1 {
            return Ok(((values[0], values[0]), how));
        }
        let lerp = |x: f64| {
            let (i, f) = super::table::locate(&rates, x);
            values[i] + f * (values[i + 1] - values[i])
        };
        Ok((
            (lerp(c), lerp(-c)),
            format!("{how} and ±{c:.2} C (clamped to its grid as FASTSim does)"),
        ))
    }

    /// The battery's efficiency against C-rate (1/h), as FASTSim reads it:
    /// `Constant` (one point), `CRate` (one axis) or `CRateTemperature` (at
    /// [`FASTSIM_BATTERY_TEMPERATURE_C`]); with how it was read.
    pub fn battery_curve(&self, path: &str) -> Result<(Vec<f64>, Vec<f64>, String), VehicleError> {
        let y = self.node(path)?;
        // Linear, clamped at the grid's ends (FASTSim's `Clamp`).
        let lerp = |xs: &[f64], ys: &[f64], x: f64| {
            let (i, f) = super::table::locate(xs, x);
            ys[i] + f * (ys[i + 1] - ys[i])
        };
        let increasing = |xs: &[f64], p: &str| -> Result<(), VehicleError> {
            match (1..xs.len()).find(|&i| xs[i] <= xs[i - 1]) {
                Some(i) => Err(self.invalid(
                    p,
                    format!(
                        "not monotone: point {i} ({}) does not rise above {}",
                        xs[i],
                        xs[i - 1]
                    ),
                )),
                None if xs.len() < 2 => Err(self.invalid(p, "needs at least two points".into())),
                None => Ok(()),
            }
        };
        let (rates, eff, how) = if !y["Constant"].is_badvalue() {
            let e = self.number(&format!("{path}.Constant"))?;
            (vec![0.0], vec![e], format!("{path}.Constant {e}"))
        } else if !y["CRateTemperature"].is_badvalue() {
            let p = format!("{path}.CRateTemperature");
            let grid_path = format!("{p}.data.grid");
            let axes = self.node(&grid_path)?.as_vec().cloned().unwrap_or_default();
            if axes.len() != 2 {
                return Err(self.invalid(
                    &grid_path,
                    "must hold two axes, C-rate and temperature".into(),
                ));
            }
            let rates = self.numbers_of(&axes[0], &grid_path)?;
            let temps = self.numbers_of(&axes[1], &grid_path)?;
            increasing(&rates, &grid_path)?;
            increasing(&temps, &grid_path)?;
            let values_path = format!("{p}.data.values");
            let rows = self
                .node(&values_path)?
                .as_vec()
                .cloned()
                .unwrap_or_default();
            if rows.len() != rates.len() {
                return Err(self.invalid(
                    &values_path,
                    format!("{} rows for {} C-rates", rows.len(), rates.len()),
                ));
            }
            let at_temp: Vec<f64> = rows
                .iter()
                .map(|r| {
                    let row = self.numbers_of(r, &values_path)?;
                    if row.len() != temps.len() {
                        return Err(self.invalid(
                            &values_path,
                            format!(
                                "a row of {} values for {} temperatures",
                                row.len(),
                                temps.len()
                            ),
                        ));
                    }
                    Ok(lerp(&temps, &row, FASTSIM_BATTERY_TEMPERATURE_C))
                })
                .collect::<Result<_, _>>()?;
            (
                rates,
                at_temp,
                format!("{p} at {FASTSIM_BATTERY_TEMPERATURE_C} °C"),
            )
        } else if !y["CRate"].is_badvalue() {
            let p = format!("{path}.CRate");
            let grid_path = format!("{p}.data.grid");
            let axes = self.node(&grid_path)?.as_vec().cloned().unwrap_or_default();
            if axes.len() != 1 {
                return Err(self.invalid(&grid_path, "must hold one axis, the C-rate".into()));
            }
            let rates = self.numbers_of(&axes[0], &grid_path)?;
            increasing(&rates, &grid_path)?;
            let values_path = format!("{p}.data.values");
            let values = self.numbers_of(self.node(&values_path)?, &values_path)?;
            if values.len() != rates.len() {
                return Err(self.invalid(
                    &values_path,
                    format!("{} values for {} C-rates", values.len(), rates.len()),
                ));
            }
            (rates, values, p)
        } else {
            return Err(self.invalid(
                path,
                format!("{y:?}: only Constant, CRate and CRateTemperature battery efficiencies can be imported"),
            ));
        };
        for &e in &eff {
            if !(e > 0.0 && e <= 1.0) {
                return Err(self.invalid(path, format!("{e} is not an efficiency in (0, 1]")));
            }
        }
        Ok((rates, eff, how))
    }

    /// Reads everything an import needs (see the module documentation).
    pub fn read(&self) -> Result<Import, VehicleError> {
        let hybrid = self.hybrid_kind()?;
        let pt = format!("pt_type.{hybrid}");
        let at = |s: &str| format!("{pt}.{s}");
        let name = self
            .get("name")
            .and_then(Yaml::as_str)
            .unwrap_or("FASTSim vehicle")
            .to_string();
        let chassis = self.chassis()?;
        let positive = |path: &str| -> Result<f64, VehicleError> {
            let x = self.number(path)?;
            if x > 0.0 {
                Ok(x)
            } else {
                Err(self.invalid(path, format!("{x} must be > 0")))
            }
        };
        let engine_peak_w = positive(&at("fc.pwr_out_max_watts"))?;
        let engine_curve = self.curve(&at("fc.eff_interp_from_pwr_out"))?;
        let idle_fuel_w = self.number(&at("fc.pwr_idle_fuel_watts"))?;
        if idle_fuel_w < 0.0 {
            return Err(self.invalid(
                &at("fc.pwr_idle_fuel_watts"),
                format!("{idle_fuel_w} must be ≥ 0"),
            ));
        }
        let motor_peak_w = positive(&at("em.pwr_out_max_watts"))?;
        let motor_curve = self.curve(&at("em.eff_interp_achieved"))?;
        let transmission_efficiency = self.constant_efficiency(&at("transmission.eff_interp"))?;
        let battery_energy_j = positive(&at("res.energy_capacity_joules"))?;
        let (lo, hi) = (
            self.number(&at("res.min_soc"))?,
            self.number(&at("res.max_soc"))?,
        );
        if !((0.0..1.0).contains(&lo) && lo < hi && hi <= 1.0) {
            return Err(self.invalid(
                &at("res.min_soc"),
                format!("the window {lo}…{hi} must lie in [0, 1] with min_soc < max_soc"),
            ));
        }
        let aux_w = self.number("pwr_aux_base_watts")?;
        if aux_w < 0.0 {
            return Err(self.invalid("pwr_aux_base_watts", format!("{aux_w} must be ≥ 0")));
        }
        let res_max_w = positive(&at("res.pwr_out_max_watts"))?;
        let motor_top_eff = motor_curve.efficiency[motor_curve.efficiency.len() - 1];
        let battery_power_w = res_max_w.min(motor_peak_w / motor_top_eff + aux_w);
        let c_rate = battery_power_w / (battery_energy_j / 3600.0);
        let (battery_efficiency, battery_efficiency_source) =
            self.battery_efficiency(&at("res.eff_interp"), c_rate)?;
        let thermal = self.engine_thermal(&at("fc.thrml"))?;
        let battery_curve = self.battery_curve(&at("res.eff_interp"))?;
        let engine_ramp = match self.get(&at("fc.pwr_ramp_lag_seconds")) {
            None => None,
            Some(_) => {
                let lag = positive(&at("fc.pwr_ramp_lag_seconds"))?;
                let init = self.number(&at("fc.pwr_out_max_init_watts"))?;
                if !(0.0..=engine_peak_w).contains(&init) {
                    return Err(self.invalid(
                        &at("fc.pwr_out_max_init_watts"),
                        format!("{init} must lie in 0 … fc.pwr_out_max_watts ({engine_peak_w})"),
                    ));
                }
                // FASTSim: an initial limit of 0 is a tenth of the peak.
                Some((
                    lag,
                    if init == 0.0 {
                        engine_peak_w / 10.0
                    } else {
                        init
                    },
                ))
            }
        };
        let controller = self.rgwdb(&at("pt_cntrl"))?;
        let mut left_out = Vec::new();
        for (path, why) in [
            (
                at("res.thrml"),
                "the battery's thermal model: its efficiency is read at 22 °C",
            ),
            ("cabin".to_string(), "the cabin's thermal model"),
            (
                "hvac".to_string(),
                "the HVAC load beyond pwr_aux_base_watts",
            ),
        ] {
            if self
                .get(&path)
                .is_some_and(|y| y.as_str() != Some("None") && !y.is_null())
            {
                left_out.push((path, why));
            }
        }
        if self.get(&at("pt_cntrl")).is_some() {
            left_out.push((
                at("pt_cntrl"),
                "FASTSim's own controller: emsbench's strategies and the DP replace it",
            ));
        }
        if self.get(&at("fc.pwr_ramp_lag_seconds")).is_some() {
            left_out.push((
                at("fc.pwr_ramp_lag_seconds"),
                "the engine's transient power ramp: quasi-static, full power at once",
            ));
        }
        Ok(Import {
            battery_max_w: res_max_w,
            battery_curve,
            engine_ramp,
            controller,
            left_out,
            name,
            hybrid,
            chassis,
            engine_peak_w,
            engine_curve,
            idle_fuel_w,
            motor_peak_w,
            motor_curve,
            transmission_efficiency,
            battery_energy_j,
            soc_window: (lo, hi),
            battery_power_w,
            battery_efficiency,
            battery_efficiency_source,
            aux_w,
            thermal,
        })
    }

    /// FASTSim's controller at `path` (`pt_cntrl`): its `RGWDB` parameters,
    /// FASTSim's defaults (`RESGreedyWithDynamicBuffers::init`) for the ones
    /// left `~`; `None` without one or for another controller.
    pub fn rgwdb(&self, path: &str) -> Result<Option<RgwdbConfig>, VehicleError> {
        let Some(y) = self.get(path) else {
            return Ok(None);
        };
        if y["RGWDB"].is_badvalue() {
            return Ok(None);
        }
        let p = format!("{path}.RGWDB");
        const MPH: f64 = 0.44704;
        let opt = |s: &str| -> Result<Option<f64>, VehicleError> {
            let q = format!("{p}.{s}");
            match self.get(&q) {
                None => Ok(None),
                Some(y) if y.is_null() => Ok(None),
                Some(_) => {
                    let x = self.number(&q)?;
                    if x < 0.0 {
                        return Err(self.invalid(&q, format!("{x} must be ≥ 0")));
                    }
                    Ok(Some(x))
                }
            }
        };
        let disch = opt("speed_soc_disch_buffer_meters_per_second")?.unwrap_or(50.0 * MPH);
        let frac = opt("frac_pwr_demand_fc_forced_on")?.unwrap_or(0.75);
        if frac > 1.0 {
            return Err(self.invalid(
                &format!("{p}.frac_pwr_demand_fc_forced_on"),
                format!("{frac} is a share of the rated power: it must lie in 0 … 1"),
            ));
        }
        let temp_on = opt("temp_fc_forced_on_kelvin")?;
        let temp_off = opt("temp_fc_allowed_off_kelvin")?;
        if temp_on.is_some() != temp_off.is_some() {
            return Err(self.invalid(
                &format!("{p}.temp_fc_forced_on_kelvin"),
                "FASTSim needs both temp_fc_forced_on_kelvin and temp_fc_allowed_off_kelvin, or neither".into(),
            ));
        }
        Ok(Some(RgwdbConfig {
            speed_soc_disch_buffer_mps: disch,
            speed_soc_disch_buffer_coeff: opt("speed_soc_disch_buffer_coeff")?.unwrap_or(1.0),
            speed_soc_fc_on_buffer_mps: opt("speed_soc_fc_on_buffer_meters_per_second")?
                .unwrap_or(1.2 * disch),
            speed_soc_fc_on_buffer_coeff: opt("speed_soc_fc_on_buffer_coeff")?.unwrap_or(1.0),
            speed_soc_regen_buffer_mps: opt("speed_soc_regen_buffer_meters_per_second")?
                .unwrap_or(30.0 * MPH),
            speed_soc_regen_buffer_coeff: opt("speed_soc_regen_buffer_coeff")?.unwrap_or(1.0),
            fc_min_time_on_s: opt("fc_min_time_on_seconds")?.unwrap_or(5.0),
            speed_fc_forced_on_mps: opt("speed_fc_forced_on_meters_per_second")?
                .unwrap_or(75.0 * MPH),
            frac_pwr_demand_fc_forced_on: frac,
            frac_of_most_eff_pwr_to_run_fc: opt("frac_of_most_eff_pwr_to_run_fc")?.unwrap_or(1.0),
            temp_fc_forced_on_k: temp_on,
            temp_fc_allowed_off_k: temp_off,
        }))
    }

    /// The engine's thermal model at `path` (`fc.thrml`): `None` for `None`
    /// or a missing one; a `FuelConverterThermal` read field by field, each
    /// error naming its YAML path.
    pub fn engine_thermal(&self, path: &str) -> Result<Option<EngineThermalConfig>, VehicleError> {
        let Some(y) = self.get(path) else {
            return Ok(None);
        };
        if y.is_null() || y.as_str() == Some("None") {
            return Ok(None);
        }
        if y["FuelConverterThermal"].is_badvalue() {
            return Err(self.invalid(
                path,
                format!("{y:?}: only `None` or a `FuelConverterThermal` engine thermal model can be imported"),
            ));
        }
        let p = format!("{path}.FuelConverterThermal");
        let at = |s: &str| format!("{p}.{s}");
        let num = |s: &str| self.number(&at(s));
        let positive = |s: &str| -> Result<f64, VehicleError> {
            let x = num(s)?;
            if x > 0.0 {
                Ok(x)
            } else {
                Err(self.invalid(&at(s), format!("{x} must be > 0")))
            }
        };
        let non_negative = |s: &str| -> Result<f64, VehicleError> {
            let x = num(s)?;
            if x >= 0.0 {
                Ok(x)
            } else {
                Err(self.invalid(&at(s), format!("{x} must be ≥ 0")))
            }
        };
        let max_frac = num("max_frac_from_comb")?;
        if !(0.0..=1.0).contains(&max_frac) {
            return Err(self.invalid(
                &at("max_frac_from_comb"),
                format!("{max_frac} is not a fraction in [0, 1]"),
            ));
        }
        // FASTSim's defaults where the thermostat fields are null: 85 °C, 5 K.
        let tstat_k = match self.get(&at("tstat_te_sto_kelvin")) {
            Some(y) if !y.is_null() => num("tstat_te_sto_kelvin")?,
            _ => 358.15,
        };
        if tstat_k <= FASTSIM_AMBIENT_K {
            return Err(self.invalid(
                &at("tstat_te_sto_kelvin"),
                format!("the thermostat opens at {tstat_k} K, not above FASTSim's ambient {FASTSIM_AMBIENT_K} K"),
            ));
        }
        let tstat_delta = match self.get(&at("tstat_te_delta_kelvin")) {
            Some(y) if !y.is_null() => positive("tstat_te_delta_kelvin")?,
            _ => 5.0,
        };
        let radiator = num("radiator_effectiveness")?;
        if radiator < 1.0 {
            return Err(self.invalid(
                &at("radiator_effectiveness"),
                format!("{radiator} must be ≥ 1 (FASTSim: the ratio of active to passive heat rejection)"),
            ));
        }
        let model = self.node(&at("fc_eff_model"))?;
        let efficiency = if !model["Exponential"].is_badvalue() {
            let m = |s: &str| format!("{p}.fc_eff_model.Exponential.{s}");
            let lag = self.number(&m("lag"))?;
            if lag <= 0.0 {
                return Err(self.invalid(&m("lag"), format!("{lag} must be > 0")));
            }
            ThermalEfficiencyConfig::Exponential {
                offset_k: self.number(&m("offset"))?,
                lag_k: lag,
                minimum: self.number(&m("minimum"))?,
            }
        } else if !model["Linear"].is_badvalue() {
            let m = |s: &str| format!("{p}.fc_eff_model.Linear.{s}");
            ThermalEfficiencyConfig::Linear {
                offset: self.number(&m("offset"))?,
                slope_per_k: self.number(&m("slope_per_kelvin"))?,
                minimum: self.number(&m("minimum"))?,
            }
        } else {
            return Err(self.invalid(
                &at("fc_eff_model"),
                format!("{model:?}: FASTSim's efficiency models are Exponential and Linear"),
            ));
        };
        let start = match self.get(&at("state.temperature_kelvin")) {
            Some(y) if !y.is_null() => num("state.temperature_kelvin")?,
            _ => FASTSIM_AMBIENT_K,
        };
        Ok(Some(EngineThermalConfig {
            heat_capacitance_j_per_k: positive("heat_capacitance_joules_per_kelvin")?,
            length_for_convection_m: positive("length_for_convection_meters")?,
            htc_to_amb_stop_w_per_m2k: non_negative(
                "htc_to_amb_stop_watts_per_square_meter_kelvin",
            )?,
            conductance_from_comb_w_per_k: non_negative("conductance_from_comb_watts_per_kelvin")?,
            max_frac_from_comb: max_frac,
            tstat_start_open_k: tstat_k,
            tstat_delta_k: tstat_delta,
            radiator_effectiveness: radiator,
            adiabatic_flame_temp_k: FASTSIM_ADIABATIC_FLAME_K,
            ambient_k: FASTSIM_AMBIENT_K,
            temp_start_k: start,
            efficiency,
        }))
    }

    /// The vehicle file of this car in the layout `kind` (TOML with comments
    /// naming every source path and assumption), validated.
    pub fn import(&self, kind: ImportKind) -> Result<(String, Import), VehicleError> {
        let import = self.read()?;
        let text = import.to_toml(&self.file, kind);
        VehicleConfig::from_toml(&text, &format!("the import of {}", self.file))?;
        Ok((text, import))
    }

    /// The number at a dotted path, finite.
    pub fn number(&self, path: &str) -> Result<f64, VehicleError> {
        let y = self.node(path)?;
        let x = match y {
            Yaml::Real(_) => y.as_f64(),
            Yaml::Integer(i) => Some(*i as f64),
            _ => None,
        }
        .filter(|x| x.is_finite());
        x.ok_or_else(|| self.invalid(path, format!("{y:?} is not a finite number")))
    }

    /// The file's powertrain type: `HEV` or `PHEV`. A conventional or
    /// battery-electric car has nothing to split and is refused.
    pub fn hybrid_kind(&self) -> Result<&'static str, VehicleError> {
        let pt = self.node("pt_type")?;
        for kind in ["HEV", "PHEV"] {
            if !pt[kind].is_badvalue() {
                return Ok(kind);
            }
        }
        let other = pt
            .as_hash()
            .and_then(|h| h.keys().next())
            .and_then(Yaml::as_str)
            .unwrap_or("?")
            .to_string();
        Err(self.invalid(
            "pt_type",
            format!("`{other}`: only hybrids (HEV, PHEV) can be imported; a conventional or battery-electric car has no power split to optimise"),
        ))
    }

    /// The chassis (see the module documentation for the mapping).
    pub fn chassis(&self) -> Result<ChassisConfig, VehicleError> {
        let mass = self.number("mass_kilograms")?;
        let radius = self.number("chassis.wheel_radius_meters")?;
        let wheels = self.number("chassis.num_wheels")?;
        let inertia = self.number("chassis.wheel_inertia_kilogram_square_meters")?;
        for (path, x) in [
            ("mass_kilograms", mass),
            ("chassis.wheel_radius_meters", radius),
        ] {
            if x <= 0.0 {
                return Err(self.invalid(path, format!("{x} must be > 0")));
            }
        }
        Ok(ChassisConfig {
            mass_kg: mass,
            rotating_mass_factor: 1.0 + wheels * inertia / (radius * radius) / mass,
            drag_coefficient: self.number("chassis.drag_coef")?,
            frontal_area_m2: self.number("chassis.frontal_area_square_meters")?,
            rolling_resistance: self.number("chassis.wheel_rr_coef")?,
            wheel_radius_m: radius,
            rear_brake_share: None,
            driven_axle_brake_share: Some(self.number("chassis.drive_axle_weight_frac")?),
            air_density_kgpm3: FASTSIM_AIR_DENSITY_KGPM3,
            gravity_mps2: 9.81,
        })
    }
}

/// A list of numbers as TOML.
fn list(xs: impl IntoIterator<Item = f64>) -> String {
    let items: Vec<String> = xs.into_iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// Rounded to `digits` significant digits (for readable derived values).
fn round(x: f64, digits: i32) -> f64 {
    if x == 0.0 {
        return 0.0;
    }
    let scale = 10f64.powi(digits - 1 - x.abs().log10().floor() as i32);
    (x * scale).round() / scale
}

impl Import {
    /// Battery resistances matched to FASTSim's losses at
    /// [`Import::battery_power_w`]: discharging, terminal power `P` and chemical
    /// power `P/η` give `R = (1 − η)·η·V²/P`; charging, `η·|P|` stored of `|P|`
    /// gives `R = (1 − η)/η·V²/|P|`. With the currents that give `P` there
    /// (`P/(η·V)` and `η·P/V`) as the limits.
    pub fn battery_resistances(&self, voltage_v: f64) -> ([f64; 2], [f64; 2]) {
        let p = self.battery_power_w;
        let (ed, ec) = self.battery_efficiency;
        let v2 = voltage_v * voltage_v;
        (
            [(1.0 - ed) * ed * v2 / p, (1.0 - ec) / ec * v2 / p],
            [p / (ed * voltage_v), ec * p / voltage_v],
        )
    }

    /// What an import of `kind` leaves out of the file (the fastsim kind
    /// carries the controller and the engine's ramp).
    pub fn left_out_of(&self, kind: ImportKind) -> Vec<&(String, &'static str)> {
        self.left_out
            .iter()
            .filter(|(path, _)| {
                kind != ImportKind::Fastsim
                    || !(path.ends_with("pwr_ramp_lag_seconds")
                        || (path.ends_with("pt_cntrl") && self.controller.is_some()))
            })
            .collect()
    }

    /// The vehicle file, in layout `kind`, imported from `file`.
    pub fn to_toml(&self, file: &str, kind: ImportKind) -> String {
        let pt = format!("pt_type.{}", self.hybrid);
        let c = &self.chassis;
        let [idle, rated, max] = IMPORT_ENGINE_SPEEDS_RPM;
        let w_rated = rated * super::RPM;
        let t_flat = self.engine_peak_w / w_rated;
        let full_speeds = [idle, rated, max];
        let full_torques = [t_flat, t_flat, self.engine_peak_w / (max * super::RPM)];
        let engine_kw = self.engine_peak_w / 1e3;
        let motor_kw = self.motor_peak_w / 1e3;
        let v = IMPORT_BATTERY_VOLTAGE_V;
        let ([r_d, r_c], [i_d, i_c]) = self.battery_resistances(v);
        let (lo, hi) = self.soc_window;
        let soc0 = round(0.5 * (lo + hi), 4);
        let ah = self.battery_energy_j / 3600.0 / v;
        let mut t = String::new();
        let w = &mut t;
        let kind_name = kind.kind().as_str();
        let _ = writeln!(w, "# emsbench vehicle file imported from the FASTSim 3 vehicle file\n# {file}\n# (`emsbench vehicle import --fastsim FILE --kind {kind_name}`; FASTSim is NREL's,\n# Apache-2.0). Every value names the YAML path it comes from; what FASTSim does\n# not describe is marked ASSUMED, with the reason: edit those for your car.\n# docs/fastsim-import.md explains every mapping.");
        let left_out = self.left_out_of(kind);
        if !left_out.is_empty() {
            let _ = writeln!(w, "#\n# Not represented (left out of the import):");
            for (path, why) in left_out {
                let _ = writeln!(w, "# - {path}: {why};");
            }
        }
        let _ = writeln!(
            w,
            "\nname = {:?}",
            format!("{} (FASTSim import, {kind_name})", self.name)
        );
        let _ = writeln!(w, "\n[powertrain]\nkind = \"{kind_name}\"");
        let _ = writeln!(
            w,
            "\n[chassis]\n# mass_kilograms (the test mass FASTSim simulates with).\nmass_kg = {:?}",
            c.mass_kg
        );
        let _ = writeln!(w, "# 1 + chassis.num_wheels × chassis.wheel_inertia_kilogram_square_meters / r² / mass\n# (FASTSim counts the wheels' inertia only).\nrotating_mass_factor = {:?}", c.rotating_mass_factor);
        let _ = writeln!(w, "# chassis.drag_coef, chassis.frontal_area_square_meters, chassis.wheel_rr_coef,\n# chassis.wheel_radius_meters.\ndrag_coefficient = {:?}\nfrontal_area_m2 = {:?}\nrolling_resistance = {:?}\nwheel_radius_m = {:?}", c.drag_coefficient, c.frontal_area_m2, c.rolling_resistance, c.wheel_radius_m);
        if kind != ImportKind::Fastsim {
            let _ = writeln!(w, "# chassis.drive_axle_weight_frac as the driven axle's share of the braking.\ndriven_axle_brake_share = {:?}", c.driven_axle_brake_share.unwrap_or(0.6));
        }
        let _ = writeln!(w, "# FASTSim 3's default air density (not in the file).\nair_density_kgpm3 = {FASTSIM_AIR_DENSITY_KGPM3:?}\ngravity_mps2 = 9.81");

        let _ = writeln!(w, "\n[engine]\n# FASTSim's engine is power-based: its efficiency depends on output power\n# only ({pt}.fc.eff_interp_from_pwr_out, below), at any speed.\n# ASSUMED (FASTSim has no engine speeds): idle {idle} rpm, max {max} rpm, a flat\n# torque of {t_flat:.1} Nm up to {rated} rpm where it reaches the peak power\n# {pt}.fc.pwr_out_max_watts = {engine_kw} kW, constant power above.");
        let _ = writeln!(w, "idle_speed_rpm = {idle:?}\nmax_speed_rpm = {max:?}\nfull_load_speed_rpm = {}\nfull_load_torque_nm = {}", list(full_speeds), list(full_torques.map(|x| round(x, 6))));
        let _ = writeln!(w, "# Fuel energy is what FASTSim reports (LHV basis): grams are that energy\n# over this heating value (petrol, EN 228).\nfuel_lhv_mj_per_kg = 43.0\nfuel_density_kg_per_l = 0.745");
        let _ = writeln!(
            w,
            "# FASTSim books no fuel for an engine start.\nstart_fuel_g = 0.0"
        );
        let _ = writeln!(w, "# The fuel map is sampled from the efficiency curve on this grid.\nmap_speed_step_rpm = 50.0\nmap_torque_step_nm = 1.0");
        let _ = writeln!(w, "\n[engine.efficiency_curve]\n# {pt}.fc.eff_interp_from_pwr_out: data.grid (fraction of peak power) ×\n# {engine_kw} kW, data.values; fuel power P/η(P) + idle fuel.");
        let _ = writeln!(
            w,
            "output_power_kw = {}\nefficiency = {}",
            list(
                self.engine_curve
                    .fraction
                    .iter()
                    .map(|f| round(f * engine_kw, 9))
            ),
            list(self.engine_curve.efficiency.iter().copied())
        );
        let _ = writeln!(
            w,
            "# {pt}.fc.pwr_idle_fuel_watts.\nidle_fuel_kw = {:?}",
            self.idle_fuel_w / 1e3
        );
        if let Some(th) = &self.thermal {
            let f = format!("{pt}.fc.thrml.FuelConverterThermal");
            let _ = writeln!(w, "\n[engine.thermal]\n# {f}: FASTSim's lumped engine temperature (src/vehicle/thermal.rs\n# gives the equations); its coefficient multiplies the efficiency above.");
            let _ = writeln!(w, "# heat_capacitance_joules_per_kelvin, length_for_convection_meters,\n# htc_to_amb_stop_watts_per_square_meter_kelvin, conductance_from_comb_watts_per_kelvin,\n# max_frac_from_comb, tstat_te_sto_kelvin, tstat_te_delta_kelvin, radiator_effectiveness.");
            let _ = writeln!(w, "heat_capacitance_j_per_k = {:?}\nlength_for_convection_m = {:?}\nhtc_to_amb_stop_w_per_m2k = {:?}\nconductance_from_comb_w_per_k = {:?}\nmax_frac_from_comb = {:?}\ntstat_start_open_k = {:?}\ntstat_delta_k = {:?}\nradiator_effectiveness = {:?}", th.heat_capacitance_j_per_k, th.length_for_convection_m, th.htc_to_amb_stop_w_per_m2k, th.conductance_from_comb_w_per_k, th.max_frac_from_comb, th.tstat_start_open_k, th.tstat_delta_k, th.radiator_effectiveness);
            let _ = writeln!(w, "# FASTSim's adiabatic flame temperature of petrol at 22 °C (constant here: it\n# enters only a bound that never binds) and its default ambient, 22 °C.\nadiabatic_flame_temp_k = {:?}\nambient_k = {:?}", th.adiabatic_flame_temp_k, th.ambient_k);
            let _ = writeln!(w, "# {f}.state.temperature_kelvin: the start (`--engine-temp-start K` overrides).\ntemp_start_k = {:?}", th.temp_start_k);
            match th.efficiency {
                ThermalEfficiencyConfig::Exponential {
                    offset_k,
                    lag_k,
                    minimum,
                } => {
                    let _ = writeln!(w, "\n[engine.thermal.efficiency]\n# {f}.fc_eff_model.Exponential: c(T) = max(minimum, 1 − exp(−(T − offset)/lag)).\nmodel = \"exponential\"\noffset_k = {offset_k:?}\nlag_k = {lag_k:?}\nminimum = {minimum:?}");
                }
                ThermalEfficiencyConfig::Linear {
                    offset,
                    slope_per_k,
                    minimum,
                } => {
                    let _ = writeln!(w, "\n[engine.thermal.efficiency]\n# {f}.fc_eff_model.Linear: c(T) = max(minimum, min(1, offset + slope·T)).\nmodel = \"linear\"\noffset = {offset:?}\nslope_per_k = {slope_per_k:?}\nminimum = {minimum:?}");
                }
            }
        }

        let motor_curve = |w: &mut String, peak_kw: f64, what: &str| {
            let _ = writeln!(w, "\n[{what}.efficiency_curve]\n# {pt}.em.eff_interp_achieved: data.grid × {peak_kw} kW, data.values; the same\n# efficiency motoring (P/η drawn) and generating (P·η delivered).");
            let _ = writeln!(
                w,
                "output_power_kw = {}\nefficiency = {}",
                list(
                    self.motor_curve
                        .fraction
                        .iter()
                        .map(|f| round(f * peak_kw, 9))
                ),
                list(self.motor_curve.efficiency.iter().copied())
            );
        };
        match kind {
            ImportKind::P2 => {
                let t_motor = round(self.motor_peak_w / (IMPORT_MOTOR_BASE_RPM * super::RPM), 6);
                let _ = writeln!(w, "\n[gearbox]\n# ASSUMED (FASTSim's transmission has an efficiency, no gears): a six-speed\n# automatic with the ratios of Hyundai's six-speed front-drive family and a\n# 3.51 final drive. {pt}.transmission.eff_interp as its efficiency.");
                let _ = writeln!(w, "ratios = [4.212, 2.637, 1.8, 1.386, 1.0, 0.772]\nfinal_drive_ratio = 3.51\ngearbox_efficiency = {:?}\nfinal_drive_efficiency = 1.0\nshift_low_rpm = 1300.0\nshift_high_rpm = 2500.0\nshift_power_ref_kw = 60.0", self.transmission_efficiency);
                let _ = writeln!(w, "\n[motor]\n# {pt}.em.pwr_out_max_watts = {motor_kw} kW on the gearbox input. ASSUMED (FASTSim's\n# machine has a power rating only): its peak power from {IMPORT_MOTOR_BASE_RPM} rpm (flat torque\n# below), 7000 rpm top speed.");
                let _ = writeln!(w, "gear_ratio = 1.0\ntransmission_efficiency = 1.0\nmax_torque_nm = {t_motor:?}\nmax_power_kw = {motor_kw:?}\nmax_speed_rpm = 7000.0\nmap_speed_step_rpm = 100.0\nmap_torque_step_nm = 2.0");
                motor_curve(w, motor_kw, "motor");
                let _ = writeln!(w, "\n[clutch]\n# FASTSim models neither clutch drag nor a launch element: no drag, launch\n# at engine idle.\ndisconnect_drag_nm = 0.0\nlaunch_speed_rpm = {idle:?}");
            }
            ImportKind::PowerSplit => {
                let _ = writeln!(w, "\n[planetary]\n# The 2016 Toyota Prius's P610 transaxle (FASTSim has no power-split device):\n# sun 30, ring 78 teeth (k = 2.6); ring to wheels 2.834 = counter gear 53/65 ×\n# final gear 73/21 (openinverter.org P610 page; the MathWorks Simscape HEV\n# model's PowerSplitHEV_params.m). {pt}.transmission.eff_interp as the\n# ring-to-wheel efficiency.");
                let _ = writeln!(w, "ring_sun_ratio = 2.6\nfinal_drive_ratio = 2.834\nfinal_drive_efficiency = {:?}", self.transmission_efficiency);
                let _ = writeln!(w, "\n[motor]\n# MG2: {pt}.em.pwr_out_max_watts = {motor_kw} kW. ASSUMED from the 2016 Prius\n# (openinverter.org P610 page; Nikkei Technology, Nov 2016): 163 Nm, 17 000 rpm,\n# geared to the ring at 3.824 (its 3.118 reduction over the 0.8154 counter gear).");
                let _ = writeln!(w, "gear_ratio = 3.824\ntransmission_efficiency = 1.0\nmax_torque_nm = 163.0\nmax_power_kw = {motor_kw:?}\nmax_speed_rpm = 17000.0\nmap_speed_step_rpm = 200.0\nmap_torque_step_nm = 1.0");
                motor_curve(w, motor_kw, "motor");
                let _ = writeln!(w, "\n[generator]\n# MG1 on the sun. FASTSim has one machine: ASSUMED from the 2016 Prius\n# (openinverter.org P610 page): 23 kW, 40 Nm, 17 000 rpm, with the motor's\n# efficiency curve scaled to its rating.");
                let _ = writeln!(w, "gear_ratio = 1.0\ntransmission_efficiency = 1.0\nmax_torque_nm = 40.0\nmax_power_kw = 23.0\nmax_speed_rpm = 17000.0\nmap_speed_step_rpm = 200.0\nmap_torque_step_nm = 0.5");
                motor_curve(w, 23.0, "generator");
            }
            ImportKind::Fastsim => {
                let _ = writeln!(w, "\n[motor]\n# {pt}.em.pwr_out_max_watts = {motor_kw} kW. FASTSim's machine is power-based: its\n# speed and torque fields are not used by the fastsim layout (ASSUMED, as for the p2\n# import, so the file reads like the others).");
                let t_motor = round(self.motor_peak_w / (IMPORT_MOTOR_BASE_RPM * super::RPM), 6);
                let _ = writeln!(w, "gear_ratio = 1.0\ntransmission_efficiency = 1.0\nmax_torque_nm = {t_motor:?}\nmax_power_kw = {motor_kw:?}\nmax_speed_rpm = 7000.0\nmap_speed_step_rpm = 100.0\nmap_torque_step_nm = 2.0");
                motor_curve(w, motor_kw, "motor");
                let (rates, effs, how) = &self.battery_curve;
                let _ = writeln!(w, "\n[fastsim]\n# FASTSim's own powertrain (docs/fastsim-import.md names each equation).\n# {pt}.transmission.eff_interp: P_in = P_wheel/η driving, P_wheel·η braking.\ntransmission_efficiency = {:?}", self.transmission_efficiency);
                let _ = writeln!(w, "# {pt}.res.pwr_out_max_watts, {pt}.res.energy_capacity_joules.\nbattery_power_max_kw = {:?}\nbattery_energy_j = {:?}", self.battery_max_w / 1e3, self.battery_energy_j);
                let _ = writeln!(w, "# {how}: efficiency against C-rate = P/(E in Wh),\n# chemical power P/η discharging, P·η charging.\nbattery_c_rate = {}\nbattery_efficiency = {}", list(rates.iter().copied()), list(effs.iter().copied()));
                let (lag, init) = self
                    .engine_ramp
                    .unwrap_or((f64::MIN_POSITIVE, self.engine_peak_w));
                let _ = writeln!(w, "# {pt}.fc.pwr_ramp_lag_seconds, {pt}.fc.pwr_out_max_init_watts: the engine's\n# output may rise by P_max/lag per second (the causal strategies' limit).\nengine_ramp_lag_s = {lag:?}\nengine_power_init_kw = {:?}", init / 1e3);
                let _ = writeln!(w, "# The engine's output levels with the engine on (plus the controller's\n# operating point): the candidates every strategy and the DP choose from.\nengine_power_step_kw = {:?}", round(engine_kw / 200.0, 3));
                if let Some(k) = &self.controller {
                    let _ = writeln!(w, "\n[fastsim.controller]\n# {pt}.pt_cntrl.RGWDB (RESGreedyWithDynamicBuffers), FASTSim's defaults where ~;\n# run by `--strategy fastsim-rgwdb`.");
                    let _ = writeln!(w, "speed_soc_disch_buffer_mps = {:?}\nspeed_soc_disch_buffer_coeff = {:?}\nspeed_soc_fc_on_buffer_mps = {:?}\nspeed_soc_fc_on_buffer_coeff = {:?}\nspeed_soc_regen_buffer_mps = {:?}\nspeed_soc_regen_buffer_coeff = {:?}\nfc_min_time_on_s = {:?}\nspeed_fc_forced_on_mps = {:?}\nfrac_pwr_demand_fc_forced_on = {:?}\nfrac_of_most_eff_pwr_to_run_fc = {:?}", k.speed_soc_disch_buffer_mps, k.speed_soc_disch_buffer_coeff, k.speed_soc_fc_on_buffer_mps, k.speed_soc_fc_on_buffer_coeff, k.speed_soc_regen_buffer_mps, k.speed_soc_regen_buffer_coeff, k.fc_min_time_on_s, k.speed_fc_forced_on_mps, k.frac_pwr_demand_fc_forced_on, k.frac_of_most_eff_pwr_to_run_fc);
                    if let (Some(on), Some(off)) = (k.temp_fc_forced_on_k, k.temp_fc_allowed_off_k)
                    {
                        let _ = writeln!(
                            w,
                            "temp_fc_forced_on_k = {on:?}\ntemp_fc_allowed_off_k = {off:?}"
                        );
                    }
                }
            }
        }
        if kind == ImportKind::Fastsim {
            self.fastsim_battery(w, &pt);
        } else {
            let _ = writeln!(w, "\n[battery]\n# {pt}.res.energy_capacity_joules = {:.3} MJ ({:.3} kWh). FASTSim's battery has no\n# voltage: ASSUMED flat {v} V (with the resistances and limits below set in\n# power, the voltage changes no result).", self.battery_energy_j / 1e6, self.battery_energy_j / 3.6e6);
            let _ = writeln!(
                w,
                "capacity_ah = {:?}\nsoc_breakpoints = [0.0, 1.0]\nvoc_v = [{v:?}, {v:?}]",
                round(ah, 9)
            );
            let _ = writeln!(w, "# FASTSim's efficiency (here {}:\n# {:.4} discharging, {:.4} charging) as equivalent resistances that lose what\n# FASTSim loses at {:.1} kW: the lesser of {pt}.res.pwr_out_max_watts and the\n# motor's draw at its peak plus the auxiliaries. Below that power these lose\n# less than FASTSim (the loss grows with the square of the current, not in\n# proportion to power). The current limits give that power.", self.battery_efficiency_source, self.battery_efficiency.0, self.battery_efficiency.1, self.battery_power_w / 1e3);
            let _ = writeln!(w, "r_discharge_ohm = [{0:?}, {0:?}]\nr_charge_ohm = [{1:?}, {1:?}]\ncurrent_max_discharge_a = {2:?}\ncurrent_max_charge_a = {3:?}", round(r_d, 6), round(r_c, 6), round(i_d, 6), round(i_c, 6));
            let _ = writeln!(w, "# {pt}.res.min_soc, {pt}.res.max_soc. A hybrid without a plug sustains its\n# charge: start at the window's middle, end there or above.\nsoc_min = {lo:?}\nsoc_max = {hi:?}\nsoc_init = {soc0:?}\nsoc_final = {soc0:?}");
            let _ = writeln!(w, "# pwr_aux_base_watts (FASTSim draws it from the battery, AuxOnResPriority).\naux_power_w = {:?}", self.aux_w);
        }
        if kind == ImportKind::Fastsim {
            let _ = writeln!(w, "\n[control]\n# Regeneration levels with the engine off (full to friction only).\nregen_levels = 41");
        } else {
            let _ = writeln!(w, "\n[control]\nregen_levels = 5");
        }
        match kind {
            ImportKind::P2 => {
                let _ = writeln!(w, "motor_levels = 9\ngear_choice = \"free\"");
            }
            ImportKind::PowerSplit => {
                let _ = writeln!(w, "# The engine grid: 12 speeds from idle to max, 11 torques from 0 to full load.\nengine_speed_levels = 12\nengine_torque_levels = 11");
            }
            ImportKind::Fastsim => {}
        }
        t
    }

    /// The `[battery]` of a fastsim import: FASTSim's battery is its energy and
    /// efficiency (`[fastsim]`); here a flat voltage without resistance, so that
    /// the shared battery step moves the SoC by the chemical power the layout
    /// gives, `ΔSoC = −P_chem·dt/E`, exactly as FASTSim.
    fn fastsim_battery(&self, w: &mut String, pt: &str) {
        let v = IMPORT_BATTERY_VOLTAGE_V;
        let (lo, hi) = self.soc_window;
        let soc0 = round(0.5 * (lo + hi), 4);
        let eta_min = self.battery_curve.1.iter().copied().fold(1.0, f64::min);
        // Above what the rating allows at the lowest efficiency: never binding
        // (the layout limits the power).
        let i_max = round(self.battery_max_w / eta_min / v * 1.01, 6);
        let _ = writeln!(w, "\n[battery]\n# {pt}.res.energy_capacity_joules = {:.3} MJ. ASSUMED flat {v} V without resistance:\n# FASTSim's losses are its efficiency ([fastsim]), booked by the layout, and the\n# voltage changes no result. The current limits are above what the rating allows.", self.battery_energy_j / 1e6);
        let _ = writeln!(w, "capacity_ah = {:?}\nsoc_breakpoints = [0.0, 1.0]\nvoc_v = [{v:?}, {v:?}]\nr_discharge_ohm = [0.0, 0.0]\nr_charge_ohm = [0.0, 0.0]\ncurrent_max_discharge_a = {i_max:?}\ncurrent_max_charge_a = {i_max:?}", self.battery_energy_j / 3600.0 / v);
        let _ = writeln!(w, "# {pt}.res.min_soc, {pt}.res.max_soc. A hybrid without a plug sustains its\n# charge: start at the window's middle (FASTSim's first balancing start), end there or above.\nsoc_min = {lo:?}\nsoc_max = {hi:?}\nsoc_init = {soc0:?}\nsoc_final = {soc0:?}");
        let _ = writeln!(
            w,
            "# pwr_aux_base_watts, on the battery (AuxOnResPriority).\naux_power_w = {:?}",
            self.aux_w
        );
    }
}
