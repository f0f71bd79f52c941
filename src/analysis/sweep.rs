//! The equivalence-factor sweep (thesis §4, its figure 4.2, after Sciarretta et al.
//! 2004): runs with a constant `s` over a range give points (battery energy, fuel
//! energy); the discharging and the charging runs lie on two lines whose slopes are
//! the equivalence factors of the cycle.
//!
//! - Battery energy `E_b = ∫ Voc·i dt` (chemical; > 0 discharged) and fuel energy
//!   `E_f = m_fuel·Q_lhv` (start fuel included) of each run.
//! - Each constant-`s` run minimises `E_f + s·E_b` (to the discreteness of the
//!   controls), so the points trace a convex, falling curve whose slope at a point
//!   is `−s` of its run, with a kink at charge-sustaining operation.
//! - `s_chg` = −slope of the line through the discharging runs (`E_b > 0`): the
//!   fuel saved per joule taken from the battery, which is the worth of charge
//!   while charging; `s_dis` = −slope of the line through the charging runs
//!   (`E_b < 0`): the fuel it costs to put a joule back, the worth of charge while
//!   discharging. (The naming of Sciarretta et al.; the thesis found 2.75 and 1.85.)
//! - `s_sustain = (s_dis + s_chg)/2` (thesis: 2.3 from 2.75 and 1.85). Also
//!   reported: `s_neutral`, the `s` at which the run is charge-neutral
//!   (interpolated between the two runs around `E_b = 0`).
//!
//! The runs use `ecms-const` with the ECMS's own start penalty and minimum on-time
//! (the factors are for that controller), from `soc_start` (default SoC_final +
//! 0.15 for a plug-in: near the sustaining level, but far enough above SoC_min
//! that an all-electric NEDC does not reach it; SoC_final for a charge-sustaining
//! problem, whose trips start there). A run whose SoC comes within
//! [`SOC_LIMIT_MARGIN`] of a window limit is kept out of the lines: the limit,
//! not `s`, decided its end (a small hybrid battery fills on NEDC).
//!
//! [`vehicle_factors`] gives a vehicle's factors: its file's `[factors]`, or this
//! sweep on NEDC.

use std::path::Path;

use serde::Serialize;

use crate::cycle::DriveCycle;
use crate::error::SimError;
use crate::model::{CandidateTable, Model};
use crate::plot::{line_chart, Chart, Mark, PlotError};
use crate::sim::{simulate_tables, SimOptions};
use crate::strategy::{Ecms, EcmsMode, EcmsSettings};
use crate::vehicle::Factors;

use super::fit::{line, Fit};

/// Two runs whose battery energies differ by less than this are the same point [MJ].
const SAME_POINT_MJ: f64 = 1e-9;

/// A run whose SoC comes this close to a window limit is not fitted.
pub const SOC_LIMIT_MARGIN: f64 = 1e-3;

/// Range of the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSettings {
    /// Smallest `s`.
    pub s_min: f64,
    /// Largest `s`.
    pub s_max: f64,
    /// Spacing of `s`.
    pub s_step: f64,
    /// Initial SoC of every run (default: SoC_final + 0.15).
    pub soc_start: Option<f64>,
}

impl Default for SweepSettings {
    fn default() -> Self {
        SweepSettings {
            s_min: 1.0,
            s_max: 4.5,
            s_step: 0.05,
            soc_start: None,
        }
    }
}

/// One constant-`s` run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SweepPoint {
    /// The equivalence factor.
    pub s: f64,
    /// Chemical battery energy used \[MJ\] (> 0 discharged).
    pub battery_mj: f64,
    /// Fuel energy \[MJ\].
    pub fuel_mj: f64,
    /// Fuel \[g\].
    pub fuel_g: f64,
    /// SoC at the end.
    pub soc_final: f64,
    /// Whether the run came within [`SOC_LIMIT_MARGIN`] of a SoC limit (not
    /// fitted).
    pub at_limit: bool,
}

/// A fitted line `E_f = intercept + slope·E_b` \[MJ\].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepLine {
    /// Intercept \[MJ\].
    pub intercept_mj: f64,
    /// Slope (−s).
    pub slope: f64,
    /// Distinct points fitted.
    pub points: usize,
    /// RMS residual \[MJ\].
    pub rms_mj: f64,
    /// Largest residual \[MJ\].
    pub max_mj: f64,
}

impl From<Fit> for SweepLine {
    fn from(f: Fit) -> Self {
        SweepLine {
            intercept_mj: f.coefficients[0],
            slope: f.coefficients[1],
            points: f.points,
            rms_mj: f.rms,
            max_mj: f.max_abs,
        }
    }
}

/// The sweep's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepResult {
    /// Cycle name.
    pub cycle: String,
    /// Initial SoC of the runs.
    pub soc_start: f64,
    /// `s_dis`: −slope of the charging runs' line.
    pub s_dis: f64,
    /// `s_chg`: −slope of the discharging runs' line.
    pub s_chg: f64,
    /// `(s_dis + s_chg)/2`.
    pub s_sustain: f64,
    /// The `s` of a charge-neutral run, if the range crosses `E_b = 0`.
    pub s_neutral: Option<f64>,
    /// Line through the discharging runs.
    pub discharging: SweepLine,
    /// Line through the charging runs.
    pub charging: SweepLine,
    /// Every run, in order of `s`.
    pub points: Vec<SweepPoint>,
}

/// Why a sweep gave no factors.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A run failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A setting is out of its range (the s range, the start SoC).
    #[error(transparent)]
    Range(#[from] crate::limits::RangeError),
    /// The cycle's candidate tables could not be built.
    #[error("{0}")]
    Tables(String),
    /// Too few distinct points on one side.
    #[error("the sweep gives {found} distinct {side} runs, 2 are needed for a line: widen the range of s (now {s_min} to {s_max})")]
    TooFewPoints {
        /// `charging` or `discharging`.
        side: &'static str,
        /// Distinct points found.
        found: usize,
        /// Range.
        s_min: f64,
        /// Range.
        s_max: f64,
    },
}

/// Runs the sweep on `cycle` with the ECMS constants of `ecms`.
pub fn sweep(
    model: &Model,
    cycle: &DriveCycle,
    tables: &[CandidateTable],
    ecms: &EcmsSettings,
    settings: &SweepSettings,
) -> Result<SweepResult, SweepError> {
    let st = settings;
    let count = crate::limits::check_s_range(st.s_min, st.s_max, st.s_step)?;
    let v = &model.vehicle;
    if let Some(soc) = st.soc_start {
        crate::limits::check_soc("--soc-start", soc, v.battery.soc_min, v.battery.soc_max)?;
    }
    let b = &v.config.battery;
    let sustaining = b.soc_final >= b.soc_init;
    let soc_start = st
        .soc_start
        .unwrap_or(if sustaining {
            b.soc_final
        } else {
            b.soc_final + 0.15
        })
        .clamp(v.battery.soc_min, v.battery.soc_max);
    let opts = SimOptions {
        soc_init: Some(soc_start),
        // The runs are read for their fuel and battery energy, never scored:
        // no correction price is needed (the factors are what the sweep finds).
        factors: Some(Factors::UNPRICED),
        ..SimOptions::default()
    };
    let mut points = Vec::with_capacity(count);
    for j in 0..count {
        let s = st.s_min + j as f64 * st.s_step;
        let mut strat = Ecms::new(EcmsMode::Const(s), ecms.clone());
        let run = simulate_tables(
            model,
            cycle,
            tables,
            &mut strat,
            &opts,
            std::time::Instant::now(),
        )?;
        let battery_j: f64 = run
            .trajectory
            .battery
            .iter()
            .enumerate()
            .map(|(k, b)| b.chemical_w * (cycle.time_s()[k + 1] - cycle.time_s()[k]))
            .sum();
        points.push(SweepPoint {
            s,
            battery_mj: battery_j / 1e6,
            fuel_mj: run.metrics.fuel_g * v.engine.lhv_j_per_g / 1e6,
            fuel_g: run.metrics.fuel_g,
            soc_final: run.metrics.soc_final,
            at_limit: run.trajectory.samples.iter().any(|x| {
                x.soc <= v.battery.soc_min + SOC_LIMIT_MARGIN
                    || x.soc >= v.battery.soc_max - SOC_LIMIT_MARGIN
            }),
        });
    }
    let side = |discharging: bool| {
        let mut xs: Vec<f64> = Vec::new();
        let mut ys: Vec<f64> = Vec::new();
        for p in &points {
            let on_side = if discharging {
                p.battery_mj > SAME_POINT_MJ
            } else {
                p.battery_mj < -SAME_POINT_MJ
            };
            if on_side
                && !p.at_limit
                && !xs.iter().zip(&ys).any(|(x, y)| {
                    (x - p.battery_mj).abs() < SAME_POINT_MJ
                        && (y - p.fuel_mj).abs() < SAME_POINT_MJ
                })
            {
                xs.push(p.battery_mj);
                ys.push(p.fuel_mj);
            }
        }
        let name = if discharging {
            "discharging"
        } else {
            "charging"
        };
        let too_few = SweepError::TooFewPoints {
            side: name,
            found: xs.len(),
            s_min: st.s_min,
            s_max: st.s_max,
        };
        if xs.len() < 2 {
            return Err(too_few);
        }
        line(&xs, &ys).map(SweepLine::from).ok_or(too_few)
    };
    let discharging = side(true)?;
    let charging = side(false)?;
    let s_dis = -charging.slope;
    let s_chg = -discharging.slope;
    let s_neutral = points.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        (a.battery_mj > 0.0 && b.battery_mj <= 0.0)
            .then(|| a.s + (b.s - a.s) * a.battery_mj / (a.battery_mj - b.battery_mj))
    });
    Ok(SweepResult {
        cycle: cycle.name().to_string(),
        soc_start,
        s_dis,
        s_chg,
        s_sustain: 0.5 * (s_dis + s_chg),
        s_neutral,
        discharging,
        charging,
        points,
    })
}

/// Range of `s` of the sweep that derives a vehicle's factors: wider than the
/// CLI's default, for cars whose charge costs more (a series genset).
pub const FACTOR_SWEEP: SweepSettings = SweepSettings {
    s_min: 0.5,
    s_max: 8.0,
    s_step: 0.05,
    soc_start: None,
};

/// Where a vehicle's factors came from.
#[derive(Debug, Clone, PartialEq)]
pub enum FactorSource {
    /// The vehicle file's `[factors]` section.
    File,
    /// A plug-in's sweep on NEDC ([`FACTOR_SWEEP`]).
    Sweep(Box<SweepResult>),
    /// A charge-sustaining problem's DP on NEDC: the mean over the trip of the
    /// optimum's own `s` (its co-state as an equivalence factor), one value for
    /// all three. A small battery fills or empties on NEDC under most constant
    /// `s`, so the sweep's lines are not there to fit.
    DpCostate {
        /// The mean `s`.
        s_mean: f64,
    },
}

/// A vehicle's equivalence factors: its file's `[factors]` if it has them;
/// otherwise, for a plug-in, its sweep on NEDC, and for a charge-sustaining
/// problem, the DP's mean `s` on NEDC ([`FactorSource`]).
pub fn vehicle_factors(
    model: &Model,
    ecms: &EcmsSettings,
) -> Result<(Factors, FactorSource), SweepError> {
    if let Some(f) = model.vehicle.factors {
        return Ok((f, FactorSource::File));
    }
    let nedc = crate::cycle::builtin("nedc").expect("nedc is built in");
    let tables = model.tables(&nedc).map_err(|e| match e {
        crate::model::TablesError::CannotFollow(c) => SweepError::Sim(SimError::CannotFollow(c)),
        other => SweepError::Tables(other.to_string()),
    })?;
    let b = &model.vehicle.config.battery;
    if b.soc_final >= b.soc_init {
        let p = crate::solver::Problem::from_tables(model, &nedc, &tables, 0.001);
        let sol = crate::solver::dp::solve(&p, &crate::solver::DpSettings::default(), &|_| {})
            .map_err(|e| SweepError::Tables(e.to_string()))?;
        let s: Vec<f64> = sol.s.iter().flatten().copied().collect();
        if sol.status != crate::solver::DpStatus::Optimal || s.is_empty() {
            return Err(SweepError::Tables(format!(
                "the DP on nedc gives no co-state ({:?})",
                sol.status
            )));
        }
        let s_mean = s.iter().sum::<f64>() / s.len() as f64;
        let f = Factors {
            s_dis: s_mean,
            s_chg: s_mean,
            s_sustain: s_mean,
            derived_for: Some(crate::vehicle::fingerprint(&model.vehicle.config)),
        };
        return Ok((f, FactorSource::DpCostate { s_mean }));
    }
    let r = sweep(model, &nedc, &tables, ecms, &FACTOR_SWEEP)?;
    let f = Factors {
        s_dis: r.s_dis,
        s_chg: r.s_chg,
        s_sustain: r.s_sustain,
        derived_for: Some(crate::vehicle::fingerprint(&model.vehicle.config)),
    };
    Ok((f, FactorSource::Sweep(Box::new(r))))
}

/// The vehicle with its equivalence factors: unchanged when its file has a
/// `[factors]` section, else with those [`vehicle_factors`] derives and a note
/// saying how (what every front end tells its user). The error says what to add.
pub fn complete_factors(
    mut vehicle: crate::vehicle::Vehicle,
) -> Result<(crate::vehicle::Vehicle, Option<String>), SweepError> {
    if let Some(f) = vehicle.factors {
        // Factors derived for other parameters (an edited copy of a library
        // car keeps the car's [factors]): said, since they price another
        // car's charge; the file's factors are still used, as written.
        let now = crate::vehicle::fingerprint(&vehicle.config);
        let note = f.derived_for.filter(|was| *was != now).map(|was| {
            format!(
                "warning: `{}`'s [factors] (s_dis {:.3}) were derived for other parameters \
                 (derived_for = \"{was}\", this file's parameters are \"{now}\"): they price \
                 another car's charge. Delete the [factors] section to derive them for this \
                 car, or set derived_for = \"{now}\" to keep them on purpose",
                vehicle.config.name, f.s_dis
            )
        });
        return Ok((vehicle, note));
    }
    let model = Model::new(vehicle.clone());
    let (f, source) = vehicle_factors(&model, &EcmsSettings::default()).map_err(|e| {
        SweepError::Tables(format!(
            "`{}` has no [factors] section and deriving them on NEDC failed ({e}); add the section",
            vehicle.config.name
        ))
    })?;
    let how = match source {
        FactorSource::DpCostate { .. } => "the DP's mean s on nedc (a charge-sustaining problem)",
        _ => "its sweep on nedc",
    };
    let note = format!(
        "`{}` has no [factors]: from {how}, s_dis {:.3}, s_chg {:.3}, s_sustain {:.3} (add them as a [factors] section to fix them, with derived_for = \"{}\")",
        vehicle.config.name,
        f.s_dis,
        f.s_chg,
        f.s_sustain,
        f.derived_for.map_or(String::new(), |d| d.to_string())
    );
    vehicle.factors = Some(f);
    Ok((vehicle, Some(note)))
}

/// The equivalence-factor sweep: the runs' (battery energy, fuel energy) points
/// and the two fitted lines, each labelled with its factor.
pub fn sweep_chart(r: &SweepResult, path: &Path) -> Result<(), PlotError> {
    let mut c = Chart::new(
        format!(
            "Equivalence-factor sweep on {} (constant-s ECMS from SoC {:.2})",
            r.cycle, r.soc_start
        ),
        "Battery energy used, ∫Voc·i dt [MJ] (> 0 discharged)",
        "Fuel energy [MJ]",
    );
    let (bmin, bmax) = r
        .points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (l.min(p.battery_mj), h.max(p.battery_mj))
        });
    c.add(
        "runs with constant s",
        r.points.iter().map(|p| (p.battery_mj, p.fuel_mj)).collect(),
        Mark::Points,
    );
    let line = |l: &SweepLine, x0: f64, x1: f64| {
        vec![
            (x0, l.intercept_mj + l.slope * x0),
            (x1, l.intercept_mj + l.slope * x1),
        ]
    };
    c.add(
        format!("charging runs: s_dis = {:.3}", r.s_dis),
        line(&r.charging, bmin, 0.25 * bmax),
        Mark::Line,
    );
    c.add(
        format!("discharging runs: s_chg = {:.3}", r.s_chg),
        line(&r.discharging, 0.25 * bmin, bmax),
        Mark::Line,
    );
    line_chart(&c, path)
}
