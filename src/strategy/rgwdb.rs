//! `fastsim-rgwdb`: FASTSim 3's hybrid controller `RESGreedyWithDynamicBuffers`
//! (fastsim-core 3.1.0 `src/vehicle/hev.rs`), written from its equations and
//! order of updates, on the `fastsim` layout, with the parameters the import
//! carries from the file's `pt_cntrl.RGWDB` (`[fastsim.controller]`).
//!
//! Per step, as FASTSim (the "stale" values are the last step's):
//! 1. Engine-on causes (`handle_fc_on_causes`): the temperature below
//!    `temp_fc_forced_on` (FASTSim compares the fresh temperature twice, so
//!    the allowed-off threshold never acts); the last achieved speed above
//!    `speed_fc_forced_on`; SoC below the on-buffer `soc_min + max(0,
//!    ½m(v_on² − v²))·k_on/E_usable`; the last tractive power above
//!    `frac_pwr_demand_fc_forced_on` × (last motor limit + last engine limit)
//!    or at least the last motor limit; on for less than `fc_min_time_on`.
//! 2. Buffers (`set_curr_pwr_prop_out_max`): discharge `max(0, ½m(v_d² −
//!    v²))·k_d`, charge `max(0, ½m(v² − v_r²))·k_r`; the battery's limits
//!    (`set_pwr_disch_max`, `set_pwr_charge_max`) derated linearly inside
//!    them and bounded by what the SoC window holds over `dt`; the engine's
//!    ramp (`FuelConverter::set_curr_pwr_out_max`); the auxiliaries on the
//!    battery if it can give them, else on the engine, which is then forced
//!    on; the motor's limits from the battery's through its efficiency at
//!    maximum input (`ElectricMachine::set_curr_pwr_prop_out_max`).
//! 3. The split (`get_pwr_fc_and_em`): the motor first, within its limits; an
//!    engine that is on runs at least at `frac_of_most_eff_pwr_to_run_fc` ×
//!    its peak-efficiency power, the battery absorbing the surplus as far as
//!    it can, and takes what the motor cannot.
//!
//! The split is continuous; the candidate table is a grid: the strategy
//! applies the candidate nearest to it (the engine level nearest to the
//! engine's power, or with the engine off the regeneration level nearest to
//! the motor's). The controller's own operating point is one of the engine
//! levels (the layout puts it there).

use crate::model::Model;
use crate::powertrain::{Mode, Powertrain, StepData};
use crate::sim::{least_fuel_feasible, StepContext, Strategy, TripInfo};

/// Name on the command line and in reports.
pub const NAME: &str = "fastsim-rgwdb";

/// What the last step left for the next (FASTSim's stale states).
#[derive(Debug, Clone, Copy, Default)]
struct Stale {
    /// Tractive power \[W\] (`veh.state.pwr_tractive`).
    tractive_w: f64,
    /// The motor's forward limit \[W\] (`em.state.pwr_mech_fwd_out_max`).
    em_fwd_max_w: f64,
    /// The engine's output limit \[W\] (`fc.state.pwr_out_max`).
    fc_out_max_w: f64,
    /// The engine's output, propulsion plus auxiliaries \[W\].
    fc_out_w: f64,
    /// Engine on (`fc.state.fc_on`) and for how long (`time_on`) \[s\].
    fc_on: bool,
    time_on_s: f64,
    /// Fuel power after the thermal coefficient \[W\] and shaft power \[W\]
    /// (the thermal model's inputs).
    fuel_w: f64,
    shaft_w: f64,
}

/// FASTSim's RGWDB controller.
#[derive(Debug, Clone, Default)]
pub struct FastsimRgwdb {
    stale: Stale,
}

impl FastsimRgwdb {
    /// A controller at the start of a trip.
    pub fn new() -> Self {
        Self::default()
    }
}

/// Index of the value of increasing `levels` nearest to `x` among those for
/// which `ok` holds.
fn nearest(levels: &[f64], x: f64, ok: impl Fn(usize) -> bool) -> Option<usize> {
    (0..levels.len())
        .filter(|&i| ok(i))
        .min_by(|&a, &b| (levels[a] - x).abs().total_cmp(&(levels[b] - x).abs()))
}

impl Strategy for FastsimRgwdb {
    fn name(&self) -> &str {
        NAME
    }

    fn refuses(&self, model: &Model) -> Option<String> {
        match &model.powertrain {
            Powertrain::Fastsim(p) if p.controller.is_none() => Some(
                "its vehicle file has no [fastsim.controller] (FASTSim's pt_cntrl was not RGWDB)"
                    .into(),
            ),
            Powertrain::Fastsim(_) => None,
            other => Some(format!(
                "it is FASTSim's controller, which splits engine and motor power on FASTSim's own layout; this vehicle is {}: import the FASTSim file with `emsbench vehicle import --fastsim FILE --kind fastsim`",
                other.kind()
            )),
        }
    }

    fn reset(&mut self, _trip: &TripInfo) {
        self.stale = Stale::default();
    }

    fn decide(&mut self, ctx: &StepContext) -> Option<usize> {
        let (Powertrain::Fastsim(p), StepData::Fastsim(step)) =
            (&ctx.model.powertrain, &ctx.table.step)
        else {
            return None;
        };
        let k = p.controller.as_ref()?;
        let v = &ctx.model.vehicle;
        let d = &ctx.table.demand;
        let dt = d.dt_s;
        let s = self.stale;
        // The achieved speed at the step's start (FASTSim's stale speed).
        let v0 = (d.speed_mps - 0.5 * d.accel_mps2 * dt).max(0.0);
        let m = p.mass_kg;
        let ke = |speed: f64| 0.5 * m * speed * speed;
        let soc = ctx.soc;
        let e = p.battery_energy_j;
        let usable = e * (p.soc_max - p.soc_min);

        // 1. The causes that force the engine on.
        let temp = match (v.engine.thermal, ctx.engine_temp_k) {
            (Some(th), Some(t)) => Some(th.step(t, s.fuel_w, s.shaft_w, v0, dt).temp_k),
            _ => None,
        };
        let too_cold = matches!((temp, k.temp_fc_forced_on_k), (Some(t), Some(on)) if t < on);
        let too_fast = v0 > k.speed_fc_forced_on_mps;
        let soc_on_buffer = (ke(k.speed_soc_fc_on_buffer_mps) - ke(v0)).max(0.0)
            * k.speed_soc_fc_on_buffer_coeff
            / usable
            + p.soc_min;
        let low_soc = soc < soc_on_buffer;
        let demand_soft =
            s.tractive_w > k.frac_pwr_demand_fc_forced_on * (s.em_fwd_max_w + s.fc_out_max_w);
        let demand_hard = s.tractive_w - s.em_fwd_max_w >= 0.0;
        let on_too_short = s.fc_on && s.time_on_s < k.fc_min_time_on_s;

        // 2. The buffers and this step's limits.
        let disch_buffer =
            (ke(k.speed_soc_disch_buffer_mps) - ke(v0)).max(0.0) * k.speed_soc_disch_buffer_coeff;
        let chrg_buffer =
            (ke(v0) - ke(k.speed_soc_regen_buffer_mps)).max(0.0) * k.speed_soc_regen_buffer_coeff;
        let fc_out_max = (s.fc_out_w + p.engine_max_w / p.engine_ramp_lag_s * dt)
            .min(p.engine_max_w)
            .max(p.engine_power_init_w);
        let p_res = p.battery_max_w;
        let delta_d = (disch_buffer / usable).max(0.0);
        let disch_max = if soc > p.soc_min + delta_d {
            p_res
        } else if soc > p.soc_min && delta_d > 0.0 {
            p_res * (soc - p.soc_min) / delta_d
        } else {
            0.0
        }
        .min(((soc - p.soc_min) * e / dt).max(0.0));
        let delta_c = (chrg_buffer / usable).max(0.0);
        let charge_max = if soc <= p.soc_max - delta_c {
            p_res
        } else if soc < p.soc_max && delta_c > 0.0 {
            p_res * (p.soc_max - soc) / delta_c
        } else {
            0.0
        }
        .min(((p.soc_max - soc) * e / dt).max(0.0));
        let aux = v.battery.aux_power_w;
        let (aux_res, aux_fc) = if aux <= disch_max {
            (aux, 0.0)
        } else {
            (0.0, aux)
        };
        let fc_prop_max = fc_out_max - aux_fc;
        let res_prop_max = disch_max - aux_res;
        let res_regen_max = charge_max + aux_res;
        let em_max = p.motor_max_w;
        let em_fwd_max =
            em_max.min(res_prop_max * p.motor_efficiency_at_max_input(res_prop_max / em_max));
        let em_regen_max =
            em_max.min(res_regen_max / p.motor_efficiency_at_max_input(res_regen_max / em_max));
        let fc_on = too_cold
            || too_fast
            || on_too_short
            || demand_hard
            || demand_soft
            || aux_fc > 0.0
            || low_soc;

        // 3. The split.
        let p_in = step.p_in_w;
        let mut em = p_in.min(em_fwd_max).max(-em_regen_max);
        let mut fc = 0.0;
        if fc_on {
            let best = k.frac_of_most_eff_pwr_to_run_fc * p.engine_peak_eff_w;
            fc = if p_in < 0.0 {
                (em_regen_max + p_in).min(best).max(0.0)
            } else if p_in - em > best {
                p_in - em
            } else {
                (p_in - em).max(best).min(p_in + em_regen_max)
            }
            .min(fc_prop_max);
            em = (p_in - fc).max(-em_regen_max);
        }

        // The candidate nearest to it.
        let chosen = if fc_on {
            nearest(&p.engine_levels, fc, |i| step.find_on(i).is_some())
                .and_then(|i| step.find_on(i))
        } else if ctx.table.mode == Mode::Braking {
            let full = p_in.max(-em_max);
            let share = if full < 0.0 { em / full } else { 0.0 };
            nearest(&p.regen_levels, share, |i| step.find_off(i).is_some())
                .and_then(|i| step.find_off(i))
        } else {
            step.find_off(0)
        };
        let i = match chosen {
            Some(i) if ctx.battery(i).is_ok() => i,
            _ => least_fuel_feasible(ctx)?,
        };

        // What this step leaves for the next.
        let c = ctx.table.controls[i];
        let fc_applied = if c.engine_on {
            p.engine_levels[usize::from(c.i2)]
        } else {
            0.0
        };
        self.stale = Stale {
            tractive_w: if ctx.table.mode == Mode::Standstill {
                0.0
            } else {
                d.wheel_power_w
            },
            em_fwd_max_w: em_fwd_max,
            fc_out_max_w: fc_out_max,
            fc_out_w: fc_applied + if c.engine_on { aux_fc } else { 0.0 },
            fc_on: c.engine_on,
            time_on_s: if c.engine_on { s.time_on_s + dt } else { 0.0 },
            fuel_w: ctx.table.fuel_g[i] / dt * v.engine.lhv_j_per_g / ctx.thermal_coefficient,
            shaft_w: fc_applied,
        };
        Some(i)
    }
}
