//! Rule-based charge-depleting / charge-sustaining control (the thesis's baseline,
//! SPEC §2).
//!
//! - Charge depleting: drive electrically while the motor can meet the demand and
//!   the speed is below `ev_max_speed_kmh`; otherwise the engine drives alone (motor
//!   off), with the motor assisting only when the engine cannot meet the demand.
//! - Charge sustaining, latched once SoC reaches the target: hold SoC in the band
//!   `[SoC_final, SoC_final + cs_band]` with the engine and ISG charging (hysteresis);
//!   electric drive only at low speed and power and while not charging.
//! - ISG charging at `critical_charge_level` whenever SoC is below `critical_soc`.
//! - The engine stays on at least `min_on_time_s` once started.
//! - Braking: regenerate as much as the motor and the battery allow.

use serde::{Deserialize, Serialize};

use crate::model::{Mode, StepData};
use crate::powertrain::{
    p2, power_split, series, through_the_road, PowerSplit, Powertrain, Series, ThroughTheRoad, P2,
};
use crate::sim::{least_fuel_feasible, StepContext, Strategy, TripInfo};

/// Thresholds of the rule-based controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RuleCdcsSettings {
    /// Above this speed the engine drives, whatever the SoC [km/h] (thesis: 100).
    pub ev_max_speed_kmh: f64,
    /// Minimum engine on-time \[s\] (thesis: 4).
    pub min_on_time_s: f64,
    /// Width of the sustaining band above the target SoC.
    pub cs_band: f64,
    /// ISG level while sustaining (share of its limit, < 0 charges).
    pub cs_charge_level: f64,
    /// Electric drive allowed while sustaining below this speed [km/h].
    pub cs_ev_max_speed_kmh: f64,
    /// … and below this wheel power \[kW\].
    pub cs_ev_max_power_kw: f64,
    /// Below this SoC the ISG charges at `critical_charge_level`, at rest too. The
    /// thesis's controller charged below 10 %; our window ends at 10 %, so the
    /// default starts 2 points above it.
    pub critical_soc: f64,
    /// ISG level when SoC is critical.
    pub critical_charge_level: f64,
}

impl Default for RuleCdcsSettings {
    fn default() -> Self {
        RuleCdcsSettings {
            ev_max_speed_kmh: 100.0,
            min_on_time_s: 4.0,
            cs_band: 0.02,
            cs_charge_level: -0.5,
            cs_ev_max_speed_kmh: 50.0,
            cs_ev_max_power_kw: 10.0,
            critical_soc: 0.12,
            critical_charge_level: -1.0,
        }
    }
}

impl RuleCdcsSettings {
    /// Checks the ranges; the error names the field.
    pub fn validate(&self) -> Result<(), crate::error::StrategyError> {
        let checks = [
            (
                "rule_cdcs.ev_max_speed_kmh",
                self.ev_max_speed_kmh,
                self.ev_max_speed_kmh >= 0.0,
            ),
            (
                "rule_cdcs.min_on_time_s",
                self.min_on_time_s,
                self.min_on_time_s >= 0.0,
            ),
            (
                "rule_cdcs.cs_band",
                self.cs_band,
                self.cs_band >= 0.0 && self.cs_band < 0.5,
            ),
            (
                "rule_cdcs.cs_charge_level",
                self.cs_charge_level,
                (-1.0..=0.0).contains(&self.cs_charge_level),
            ),
            (
                "rule_cdcs.cs_ev_max_speed_kmh",
                self.cs_ev_max_speed_kmh,
                self.cs_ev_max_speed_kmh >= 0.0,
            ),
            (
                "rule_cdcs.cs_ev_max_power_kw",
                self.cs_ev_max_power_kw,
                self.cs_ev_max_power_kw >= 0.0,
            ),
            (
                "rule_cdcs.critical_soc",
                self.critical_soc,
                (0.0..1.0).contains(&self.critical_soc),
            ),
            (
                "rule_cdcs.critical_charge_level",
                self.critical_charge_level,
                (-1.0..=0.0).contains(&self.critical_charge_level),
            ),
        ];
        match checks.iter().find(|(_, _, ok)| !ok) {
            Some((field, value, _)) => Err(crate::error::StrategyError::Invalid {
                file: String::new(),
                field: field.to_string(),
                value: *value,
            }),
            None => Ok(()),
        }
    }
}

/// The rule-based CDCS controller.
#[derive(Debug, Clone, Default)]
pub struct RuleCdcs {
    settings: RuleCdcsSettings,
    sustaining: bool,
    charging: bool,
}

impl RuleCdcs {
    /// A controller with these thresholds.
    pub fn new(settings: RuleCdcsSettings) -> Self {
        RuleCdcs {
            settings,
            sustaining: false,
            charging: false,
        }
    }
}

impl Strategy for RuleCdcs {
    fn name(&self) -> &str {
        "rule-cdcs"
    }

    fn reset(&mut self, _trip: &TripInfo) {
        self.sustaining = false;
        self.charging = false;
    }

    fn decide(&mut self, ctx: &StepContext) -> Option<usize> {
        let st = &self.settings;
        let t = ctx.table;
        let soc_final = ctx.trip.soc_final;
        if ctx.soc <= soc_final {
            self.sustaining = true;
        }
        if self.sustaining {
            if ctx.soc < soc_final {
                self.charging = true;
            } else if ctx.soc > soc_final + st.cs_band {
                self.charging = false;
            }
        }
        let critical = ctx.soc < st.critical_soc;
        let charge_u2 = if critical {
            st.critical_charge_level
        } else if self.sustaining && self.charging {
            st.cs_charge_level
        } else {
            0.0
        };
        let v_kmh = ctx.speed_mps() * 3.6;
        let p_kw = t.demand.wheel_power_w / 1e3;
        let ok = |i: &usize| ctx.battery(*i).is_ok();
        let layout = Layout::of(ctx)?;
        // The electric candidate in order of preference.
        let ev = layout.electric(t.mode, &ok);
        let series = matches!(layout, Layout::Series(..));
        let mut engine = match t.mode {
            Mode::Traction => {
                let ev_allowed = if self.sustaining {
                    // Series: a thermostat, the genset runs only to recharge.
                    !self.charging
                        && (series
                            || (v_kmh < st.cs_ev_max_speed_kmh && p_kw < st.cs_ev_max_power_kw))
                } else {
                    series || v_kmh < st.ev_max_speed_kmh
                };
                critical || !ev_allowed || ev.is_none()
            }
            Mode::Braking | Mode::Standstill => critical || ev.is_none(),
        };
        if ctx.engine_on && ctx.engine_on_for_s < st.min_on_time_s {
            engine = true;
        }
        if !engine {
            return ev.or_else(|| least_fuel_feasible(ctx));
        }
        let choice = layout.engine(ctx, charge_u2, &ok);
        choice.or(ev).or_else(|| least_fuel_feasible(ctx))
    }
}

/// The layout-specific half of the rules: which candidate is "electric drive"
/// and which is "the engine drives, charging at this level".
enum Layout<'a> {
    ThroughTheRoad(&'a ThroughTheRoad, &'a through_the_road::Step),
    P2(&'a P2, &'a p2::Step, usize),
    Series(&'a Series, &'a series::Step),
    PowerSplit(&'a PowerSplit, &'a power_split::Step),
}

/// Index of the level nearest to `x`.
fn nearest(levels: &[f64], x: f64) -> usize {
    (0..levels.len())
        .min_by(|&a, &b| (levels[a] - x).abs().total_cmp(&(levels[b] - x).abs()))
        .unwrap_or(0)
}

impl<'a> Layout<'a> {
    fn of(ctx: &'a StepContext) -> Option<Self> {
        let t = ctx.table;
        let v = &ctx.model.vehicle;
        match (&ctx.model.powertrain, &t.step) {
            (Powertrain::ThroughTheRoad(p), StepData::ThroughTheRoad(s)) => {
                Some(Layout::ThroughTheRoad(p, s))
            }
            (Powertrain::P2(p), StepData::P2(s)) => {
                // The shift schedule's gear (at rest the table lists first gear).
                let gear = if t.mode == Mode::Standstill {
                    0
                } else {
                    p.scheduled_gear(v, t)
                };
                Some(Layout::P2(p, s, gear))
            }
            (Powertrain::Series(p), StepData::Series(s)) => Some(Layout::Series(p, s)),
            (Powertrain::PowerSplit(p), StepData::PowerSplit(s)) => Some(Layout::PowerSplit(p, s)),
            _ => None,
        }
    }

    /// Electric drive: traction on the motor alone; braking with the most
    /// regeneration the battery takes; at rest, nothing.
    fn electric(&self, mode: Mode, ok: &dyn Fn(&usize) -> bool) -> Option<usize> {
        match *self {
            Layout::ThroughTheRoad(p, step) => {
                let i2_off = p.u2_levels.len() / 2;
                match mode {
                    Mode::Traction => step.find(false, p.u1_levels.len() - 1, i2_off).filter(ok),
                    // Braking: most regeneration first; standstill has one level.
                    _ => (0..p.regen_levels.len())
                        .filter_map(|i1| step.find(false, i1, i2_off))
                        .find(ok),
                }
            }
            Layout::P2(p, step, gear) => (0..p.regen_levels.len())
                .filter_map(|i1| step.find(false, gear, i1, 0))
                .find(ok),
            Layout::Series(p, step) => (0..p.regen_levels.len())
                .filter_map(|i1| step.find(i1, None))
                .find(ok),
            Layout::PowerSplit(p, step) => (0..p.regen_levels.len())
                .filter_map(|i1| step.find(i1, None))
                .find(ok),
        }
    }

    /// The engine on, charging at `charge` (a share of the charging machine's
    /// limit, ≤ 0; 0 = no charging): through-the-road, the engine drives and the
    /// ISG charges, the rear motor assisting only as much as needed; P2, the
    /// engine follows the load in the scheduled gear and the motor charges or,
    /// if needed, assists; series, the genset follows the electrical load plus
    /// the charging share of its power; power-split, the engine gives the
    /// wheels' power plus the charging share of MG1's limit with the least
    /// fuel (on its best-efficiency line, so to speak), the battery taking any
    /// shortfall.
    fn engine(&self, ctx: &StepContext, charge: f64, ok: &dyn Fn(&usize) -> bool) -> Option<usize> {
        let mode = ctx.table.mode;
        match *self {
            Layout::ThroughTheRoad(p, step) => {
                let i2_charge = nearest(&p.u2_levels, charge);
                let i2_off = p.u2_levels.len() / 2;
                let n1 = match mode {
                    Mode::Traction => p.u1_levels.len(),
                    _ => p.regen_levels.len(),
                };
                [i2_charge, i2_off]
                    .iter()
                    .find_map(|&i2| (0..n1).filter_map(|i1| step.find(true, i1, i2)).find(ok))
            }
            Layout::P2(p, step, gear) => {
                // Charging level first, then engine alone, then more and more
                // assist; braking, most regeneration first.
                let i_charge = nearest(&p.motor_levels, charge);
                let i_zero = nearest(&p.motor_levels, 0.0);
                let mut order = [i_charge, i_zero]
                    .into_iter()
                    .chain(i_zero + 1..p.motor_levels.len());
                let n1 = if mode == Mode::Braking {
                    p.regen_levels.len()
                } else {
                    1
                };
                order.find_map(|i2| {
                    (0..n1)
                        .filter_map(|i1| step.find(true, gear, i1, i2))
                        .find(ok)
                })
            }
            Layout::Series(p, step) => {
                let top = p.line.last().map_or(0.0, |g| g.power_w);
                // The bus load without the genset: the motor and the auxiliaries.
                let ev_power = ctx
                    .table
                    .controls
                    .iter()
                    .position(|c| !c.engine_on)
                    .map_or(0.0, |i| ctx.table.power_w[i]);
                let want = (ev_power.max(0.0) - charge * top).min(top);
                let powers: Vec<f64> = p.line.iter().map(|g| g.power_w).collect();
                let first = nearest(&powers, want);
                // The nearest level, then the higher ones (the battery may be
                // unable to take the difference), then the lower ones.
                let mut order = std::iter::once(first)
                    .chain(first + 1..powers.len())
                    .chain((0..first).rev());
                let n1 = if mode == Mode::Braking {
                    p.regen_levels.len()
                } else {
                    1
                };
                order.find_map(|l| (0..n1).filter_map(|i1| step.find(i1, Some(l))).find(ok))
            }
            Layout::PowerSplit(p, _) => {
                let t = ctx.table;
                let wheel_w = t.demand.wheel_power_w.max(0.0) / p.final_drive_efficiency;
                let want = wheel_w - charge * p.generator.max_power_w;
                let shaft = |i: usize| {
                    let e = p.engine_points[usize::from(t.controls[i].i2)];
                    e.radps * e.torque_nm
                };
                // Braking: with the most regeneration (level 0).
                let engine_on = |i: &usize| t.controls[*i].engine_on && t.controls[*i].i1 == 0;
                // The least fuel among the points that give the power …
                let enough = (0..t.len())
                    .filter(engine_on)
                    .filter(|&i| shaft(i) >= want)
                    .filter(ok)
                    .min_by(|&a, &b| t.fuel_g[a].total_cmp(&t.fuel_g[b]));
                // … or, when none can, the most powerful the battery allows.
                enough.or_else(|| {
                    (0..t.len())
                        .filter(engine_on)
                        .filter(ok)
                        .max_by(|&a, &b| shaft(a).total_cmp(&shaft(b)))
                })
            }
        }
    }
}
