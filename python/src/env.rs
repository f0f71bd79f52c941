//! The Gymnasium environment's Rust side: one cycle's data ([`CycleData`]:
//! the candidate tables, the action scale, the DP reference solved once), one
//! episode's state ([`EnvState`]), and the single environment
//! `EnvCore` (`emsbench.gym.HybridEmsEnv`) over them. The vector environment
//! (`vector.rs`) steps many [`EnvState`]s on shared [`CycleData`], and the
//! Python policy of `emsbench.score` (`policy.rs`) reads the same observation
//! and maps its actions through the same [`nearest`], so all three agree bit
//! for bit.

use std::sync::{Arc, OnceLock};
use std::time::Instant;

use emsbench::cycle::DriveCycle;
use emsbench::model::{CandidateTable, Model};
use emsbench::sim::{Episode, SimOptions, SimResult, StepContext};
use emsbench::solver::{self, DpSettings};
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::{
    chain, cycle_of, followed, model_of, to_py, to_python, trajectory_dict, value_error, PyCycle,
};

/// What a step returns to Python: (observation, reward, terminated, info).
type StepOutput<'py> = (Bound<'py, PyArray1<f32>>, f64, bool, Bound<'py, PyDict>);

/// Observation names of the environment, in order.
pub(crate) const OBSERVATIONS: [&str; 7] = [
    "speed_mps",
    "accel_mps2",
    "wheel_power_w",
    "soc",
    "engine_on",
    "distance_fraction",
    "dt_s",
];

/// Entries of an observation.
pub(crate) const OBS_LEN: usize = OBSERVATIONS.len();

/// The observation of step `table` (`None` at the cycle's end, where the
/// speed is the last sample's `end_speed_mps` and nothing else moves).
pub(crate) fn observation(
    table: Option<&CandidateTable>,
    end_speed_mps: f64,
    soc: f64,
    engine_on: bool,
    distance_m: f64,
    total_m: f64,
) -> [f32; OBS_LEN] {
    let fraction = if total_m > 0.0 {
        (distance_m / total_m).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let (v, a, p, dt) = match table {
        Some(t) => (
            t.demand.speed_mps,
            t.demand.accel_mps2,
            t.demand.wheel_power_w,
            t.demand.dt_s,
        ),
        None => (end_speed_mps, 0.0, 0.0, 0.0),
    };
    let obs = [v, a, p, soc, f64::from(u8::from(engine_on)), fraction, dt];
    obs.map(|x| x as f32)
}

/// The battery power of action fraction +1 and −1 (a magnitude) \[W\]: the
/// highest open-circuit voltage times the current limits.
pub(crate) fn power_scale_w(model: &Model) -> (f64, f64) {
    let b = &model.vehicle.config.battery;
    let voc_max = b.voc_v.iter().copied().fold(0.0, f64::max);
    (
        voc_max * b.current_max_discharge_a,
        voc_max * b.current_max_charge_a,
    )
}

/// An engine request and a battery-power fraction, as the action spaces
/// define them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Request {
    pub engine_on: bool,
    pub fraction: f64,
}

/// The request of Discrete action `action` in [0, 2·levels): engine on for
/// `a ≥ levels`, battery-power level `a mod levels` (fraction −1 … +1).
pub(crate) fn discrete_request(action: i64, levels: usize) -> Result<Request, String> {
    let n = 2 * levels as i64;
    if !(0..n).contains(&action) {
        return Err(format!(
            "action {action} is out of range: the Discrete space has actions 0 … {}",
            n - 1
        ));
    }
    let j = action as usize % levels;
    Ok(Request {
        engine_on: action as usize >= levels,
        fraction: -1.0 + 2.0 * j as f64 / (levels - 1) as f64,
    })
}

/// The request of Box action (engine in [0, 1], on at ≥ 0.5; fraction in
/// [−1, 1]); NaN is out of range.
pub(crate) fn box_request(engine: f64, fraction: f64) -> Result<Request, String> {
    if !((0.0..=1.0).contains(&engine) && (-1.0..=1.0).contains(&fraction)) {
        return Err(format!(
            "action [{engine}, {fraction}] is out of range: the Box space is [0, 1] × [−1, 1]"
        ));
    }
    Ok(Request {
        engine_on: engine >= 0.5,
        fraction,
    })
}

/// The battery power a request asks for \[W\].
pub(crate) fn requested_w(fraction: f64, (p_discharge_w, p_charge_w): (f64, f64)) -> f64 {
    if fraction >= 0.0 {
        fraction * p_discharge_w
    } else {
        fraction * p_charge_w
    }
}

/// The feasible candidate of the wanted engine state nearest in battery
/// power to `p_w` (ties: less fuel with its start, then the lower index); of
/// any engine state when that state has no feasible candidate; `None` when
/// no candidate keeps the battery within its limits.
pub(crate) fn nearest(ctx: &StepContext, engine_on: bool, p_w: f64) -> Option<usize> {
    let table = ctx.table;
    let pick = |state: Option<bool>| {
        (0..table.len())
            .filter(|&i| state.is_none_or(|s| table.engine_on[i] == s))
            .filter(|&i| ctx.battery(i).is_ok())
            .min_by(|&a, &b| {
                (table.power_w[a] - p_w)
                    .abs()
                    .total_cmp(&(table.power_w[b] - p_w).abs())
                    .then(
                        ctx.fuel_with_start_g(a)
                            .total_cmp(&ctx.fuel_with_start_g(b)),
                    )
            })
    };
    pick(Some(engine_on)).or_else(|| pick(None))
}

/// A step's candidates in ascending battery power (ties: ascending index),
/// of each engine state and of both: the order [`PowerOrder::nearest`]
/// searches from the asked power outwards.
pub(crate) struct PowerOrder {
    off: Vec<u32>,
    on: Vec<u32>,
    all: Vec<u32>,
}

impl PowerOrder {
    pub fn new(table: &CandidateTable) -> Self {
        let mut all: Vec<u32> = (0..table.len() as u32).collect();
        // Stable: equal powers keep the ascending index.
        all.sort_by(|&a, &b| table.power_w[a as usize].total_cmp(&table.power_w[b as usize]));
        let of = |s: bool| {
            all.iter()
                .copied()
                .filter(|&i| table.engine_on[i as usize] == s)
                .collect()
        };
        PowerOrder {
            off: of(false),
            on: of(true),
            all,
        }
    }

    /// The feasible candidate of the wanted engine state nearest in battery
    /// power to `p_w` (of any engine state when that state has none; `None`
    /// when no candidate keeps the battery within its limits), found from
    /// the asked power outwards: the distance `|P_i − p_w|` grows
    /// monotonically on each side of `p_w` (rounded subtraction is
    /// monotone), so the first feasible candidates met are the nearest, and
    /// only they and their equals in distance are tried on the battery (a
    /// few, not the whole table). The choice of [`nearest`]'s scan of the
    /// whole table, bit for bit: least distance, then least fuel with the
    /// start, then the lowest index.
    pub fn nearest(&self, ctx: &StepContext, engine_on: bool, p_w: f64) -> Option<usize> {
        let order = if engine_on { &self.on } else { &self.off };
        Self::search(order, ctx, p_w).or_else(|| Self::search(&self.all, ctx, p_w))
    }

    fn search(order: &[u32], ctx: &StepContext, p_w: f64) -> Option<usize> {
        let power = &ctx.table.power_w;
        let dist = |j: usize| (power[order[j] as usize] - p_w).abs();
        // Left side: positions below `split` (powers < p_w), walked down;
        // right side: from `split` up (powers ≥ p_w).
        let split = order.partition_point(|&i| power[i as usize] < p_w);
        let (mut left, mut right) = (split, split);
        let mut best: Option<(f64, f64, usize)> = None;
        loop {
            let l = left.checked_sub(1).map(|j| (j, dist(j)));
            let r = (right < order.len()).then(|| (right, dist(right)));
            let (j, d, from_left) = match (l, r) {
                (None, None) => break,
                (Some((j, d)), None) => (j, d, true),
                (None, Some((j, d))) => (j, d, false),
                (Some((jl, dl)), Some((jr, dr))) => {
                    if dl.total_cmp(&dr).is_le() {
                        (jl, dl, true)
                    } else {
                        (jr, dr, false)
                    }
                }
            };
            if let Some((bd, _, _)) = best {
                if d.total_cmp(&bd).is_gt() {
                    break;
                }
            }
            if from_left {
                left = j;
            } else {
                right = j + 1;
            }
            let i = order[j] as usize;
            if ctx.battery(i).is_err() {
                continue;
            }
            let fuel = ctx.fuel_with_start_g(i);
            let better = match best {
                None => true,
                Some((bd, bf, bi)) => d
                    .total_cmp(&bd)
                    .then(fuel.total_cmp(&bf))
                    .then(i.cmp(&bi))
                    .is_lt(),
            };
            if better {
                best = Some((d, fuel, i));
            }
        }
        best.map(|(_, _, i)| i)
    }
}

/// The DP reference of a cycle, solved once.
type Reference = Arc<(solver::DpSolution, SimResult)>;

/// One cycle on one vehicle: what every episode on it shares.
pub(crate) struct CycleData {
    pub model: Arc<Model>,
    pub cycle: Arc<DriveCycle>,
    pub tables: Vec<CandidateTable>,
    /// The cycle's distance \[m\], the observation's denominator: summed
    /// once here, not over the whole cycle at every step.
    distance_m: f64,
    /// Each table's candidates in power order.
    orders: Vec<PowerOrder>,
    /// Battery power of action fraction +1 and −1 (as a magnitude) \[W\].
    pub power_scale_w: (f64, f64),
    /// Discrete action levels per engine state.
    pub levels: usize,
    soc_step: f64,
    reference: OnceLock<Result<Reference, String>>,
}

impl CycleData {
    fn new(
        py: Python<'_>,
        cycle: Arc<DriveCycle>,
        model: Arc<Model>,
        levels: usize,
        soc_step: f64,
    ) -> PyResult<Self> {
        if !(2..=1001).contains(&levels) {
            return Err(value_error(format!(
                "levels must be 2 … 1001 battery-power levels per engine state, got {levels}"
            )));
        }
        let b = &model.vehicle.config.battery;
        emsbench::limits::check_soc_step("soc_step", soc_step, b.soc_min, b.soc_max)
            .map_err(|e| to_py(&e))?;
        // The reference DP is solved at the first episode's end: refuse now a
        // grid it could not afford, not after a whole episode.
        let dp = DpSettings {
            soc_step,
            ..DpSettings::default()
        };
        solver::dp::check_memory_for(cycle.name(), cycle.steps(), b.soc_max - b.soc_min, &dp)
            .map_err(|e| to_py(&e))?;
        // The probe of the first steps, then the rest within the memory limit.
        let tables = py.detach(|| model.tables(&cycle)).map_err(|e| to_py(&e))?;
        let orders = tables.iter().map(PowerOrder::new).collect();
        Ok(CycleData {
            distance_m: cycle.distance_m(),
            orders,
            power_scale_w: power_scale_w(&model),
            model,
            cycle,
            tables,
            levels,
            soc_step,
            reference: OnceLock::new(),
        })
    }

    /// The DP optimum (solved at the first call; callers release the GIL).
    pub fn reference(&self) -> Result<Reference, String> {
        self.reference
            .get_or_init(|| {
                let settings = DpSettings {
                    soc_step: self.soc_step,
                    ..DpSettings::default()
                };
                let (_, run) = solver::dp_on_cycle(
                    &self.model,
                    &self.cycle,
                    &settings,
                    &|_| {},
                    Instant::now(),
                )
                .map_err(|e| chain(&e))?;
                match run.run {
                    Some(sim) => Ok(Arc::new((run.solution, sim))),
                    None => Err(format!(
                        "the DP found no feasible solution on `{}`: {:?}",
                        self.cycle.name(),
                        run.solution.status
                    )),
                }
            })
            .clone()
    }
}

/// What one step did (the single env makes its info dict of it, the vector
/// env its arrays).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Stepped {
    pub reward: f64,
    pub done: bool,
    /// The applied candidate (`None`: none was feasible, the episode failed).
    pub candidate: Option<usize>,
    /// The step's fuel with its start \[g\].
    pub fuel_g: f64,
    pub soc: f64,
    pub engine_on: bool,
    pub battery_w: f64,
    /// At the episode's end.
    pub end: Option<End>,
}

/// The episode's figures at its end.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct End {
    /// The step it failed at (no candidate feasible), with the penalty \[g\].
    pub failed: Option<(usize, f64)>,
    pub fuel_g: f64,
    pub fuel_corrected_g: f64,
    pub soc_final: f64,
    pub dp_fuel_corrected_g: f64,
}

impl End {
    pub fn gap_pct(&self) -> f64 {
        let dp = self.dp_fuel_corrected_g;
        if dp > 0.0 {
            100.0 * (self.fuel_corrected_g - dp) / dp
        } else {
            0.0
        }
    }
}

/// A step's failure: bad input (a Python `ValueError`), a call out of order
/// or an internal error (`RuntimeError`).
pub(crate) enum StepError {
    Value(String),
    Runtime(String),
}

impl From<StepError> for PyErr {
    fn from(e: StepError) -> PyErr {
        match e {
            StepError::Value(m) => value_error(m),
            StepError::Runtime(m) => PyRuntimeError::new_err(m),
        }
    }
}

/// One episode on a cycle.
pub(crate) struct EnvState {
    pub data: Arc<CycleData>,
    episode: Option<Episode<Arc<Model>, Arc<DriveCycle>>>,
    /// Steps' fuel including starts \[g\], for the episode's total.
    fuel_g: f64,
    /// Set when no candidate is feasible: the episode ended there.
    failed: Option<String>,
    finished: Option<SimResult>,
    /// The observation at the end of a finished episode.
    end_obs: Option<[f32; OBS_LEN]>,
}

impl EnvState {
    pub fn new(data: Arc<CycleData>) -> Self {
        EnvState {
            data,
            episode: None,
            fuel_g: 0.0,
            failed: None,
            finished: None,
            end_obs: None,
        }
    }

    /// Starts an episode (on `data`, when given: the cycle drawn for it).
    pub fn reset(&mut self, data: Option<&Arc<CycleData>>) -> Result<(), String> {
        if let Some(d) = data {
            self.data = Arc::clone(d);
        }
        let e = Episode::new(
            Arc::clone(&self.data.model),
            Arc::clone(&self.data.cycle),
            &SimOptions::default(),
        )
        .map_err(|e| e.to_string())?;
        self.episode = Some(e);
        self.fuel_g = 0.0;
        self.failed = None;
        self.finished = None;
        self.end_obs = None;
        Ok(())
    }

    fn episode(&self) -> Result<&Episode<Arc<Model>, Arc<DriveCycle>>, StepError> {
        self.episode
            .as_ref()
            .ok_or_else(|| StepError::Runtime("call reset() before step()".into()))
    }

    /// Refuses a step before a reset or after the episode's end.
    pub fn check_running(&self) -> Result<(), StepError> {
        if self.failed.is_some() || self.finished.is_some() {
            return Err(StepError::Runtime(
                "the episode has ended: call reset() before step()".into(),
            ));
        }
        self.episode().map(|_| ())
    }

    /// The observation now (the last one's after the end).
    pub fn observation(&self) -> Result<[f32; OBS_LEN], StepError> {
        if let (None, Some(obs)) = (&self.episode, self.end_obs) {
            return Ok(obs);
        }
        let e = self.episode()?;
        let k = e.step();
        let d = &self.data;
        Ok(observation(
            d.tables.get(k),
            d.cycle.speed_mps()[k],
            e.soc(),
            e.engine_on(),
            e.distance_m(),
            d.distance_m,
        ))
    }

    /// The candidate a request addresses at the coming step.
    pub fn candidate_of(&self, r: Request) -> Result<Option<usize>, StepError> {
        let e = self.episode()?;
        let k = e.step();
        let ctx = e.context(&self.data.tables[k]);
        Ok(self.data.orders[k].nearest(
            &ctx,
            r.engine_on,
            requested_w(r.fraction, self.data.power_scale_w),
        ))
    }

    /// Steps with a request (after [`EnvState::check_running`]), the DP
    /// reference's figures settled in at an episode's end ([`Unsettled`]).
    pub fn step(&mut self, r: Request) -> Result<Stepped, StepError> {
        self.step_unsettled(r)?.settle(&self.data)
    }

    /// Steps with a request without solving the cycle's DP reference: the
    /// vector environment steps on the thread pool this way and settles the
    /// ended episodes afterwards on the calling thread. The reference's
    /// `OnceLock` must not be initialised on a pool thread: the DP's own
    /// parallel work lets that thread pick up another sub-environment's step,
    /// which would then wait on the same lock (a deadlock).
    pub fn step_unsettled(&mut self, r: Request) -> Result<Unsettled, StepError> {
        let i = self.candidate_of(r)?;
        self.apply(i)
    }

    /// Applies candidate `i` (`None`: no candidate is feasible, the episode
    /// ends here).
    fn apply(&mut self, i: Option<usize>) -> Result<Unsettled, StepError> {
        let data = Arc::clone(&self.data);
        let Some(i) = i else {
            // No candidate keeps the battery in its window: the episode ends
            // here. Ending early must never pay, so the last reward charges a
            // whole cycle at the optimum's corrected fuel (added when
            // settled), plus the final-SoC correction at the SoC reached:
            // the return is then always worse than finishing at the optimum.
            let e = self.episode()?;
            let table = &data.tables[e.step()];
            let why = e.infeasible(&e.context(table)).to_string();
            let (soc, step) = (e.soc(), e.step());
            let v = &data.model.vehicle;
            let b = &v.config.battery;
            let correction_g = emsbench::sim::corrected_fuel_g(
                0.0,
                soc,
                b.soc_final,
                e.trip().factors.s_dis,
                b.capacity_ah,
                v.battery.voc.eval(soc),
                v.engine.lhv_j_per_g,
            );
            let engine_on = e.engine_on();
            self.failed = Some(why);
            return Ok(Unsettled {
                stepped: Stepped {
                    reward: 0.0,
                    done: true,
                    candidate: None,
                    fuel_g: 0.0,
                    soc,
                    engine_on,
                    battery_w: 0.0,
                    end: None,
                },
                ending: Some(Ending::Failed {
                    step,
                    correction_g,
                    fuel_g: self.fuel_g,
                    soc,
                }),
            });
        };
        let e = self
            .episode
            .as_mut()
            .ok_or_else(|| StepError::Runtime("call reset() before step()".into()))?;
        let table = &data.tables[e.step()];
        let fuel = e.context(table).fuel_with_start_g(i);
        let sample = *e.apply(table, i, None, None).map_err(|l| {
            StepError::Runtime(format!(
                "internal error: the chosen candidate breaks a battery limit: {l}"
            ))
        })?;
        self.fuel_g += fuel;
        let mut out = Stepped {
            reward: -fuel,
            done: e.step() == data.cycle.steps(),
            candidate: Some(i),
            fuel_g: fuel,
            soc: e.soc(),
            engine_on: sample.engine_on,
            battery_w: sample.battery_w,
            end: None,
        };
        let mut ending = None;
        if out.done {
            // The last observation kept: the episode is consumed by its result.
            self.end_obs = Some(self.observation()?);
            let result = self
                .episode
                .take()
                .map(|e| e.finish("python", Instant::now()))
                .ok_or_else(|| StepError::Runtime("the episode vanished".into()))?;
            let m = &result.metrics;
            let (fuel, corrected, soc_final) = (m.fuel_g, m.fuel_corrected_g, m.soc_final);
            // Kept before the reference is solved: a reference that fails
            // (say, memory) leaves the finished episode readable.
            self.finished = Some(result);
            out.reward -= corrected - fuel;
            ending = Some(Ending::Finished {
                fuel_g: fuel,
                fuel_corrected_g: corrected,
                soc_final,
            });
        }
        Ok(Unsettled {
            stepped: out,
            ending,
        })
    }
}

/// How an episode ended, before the DP reference's figure is in.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Ending {
    /// No candidate was feasible at `step`; the final-SoC correction at the
    /// SoC reached \[g\].
    Failed {
        step: usize,
        correction_g: f64,
        fuel_g: f64,
        soc: f64,
    },
    /// The cycle's last step.
    Finished {
        fuel_g: f64,
        fuel_corrected_g: f64,
        soc_final: f64,
    },
}

/// A step before the DP reference is settled in (see
/// [`EnvState::step_unsettled`]).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Unsettled {
    pub stepped: Stepped,
    pub ending: Option<Ending>,
}

impl Unsettled {
    /// The step with the DP reference of `data` (the ended episode's cycle)
    /// in its end figures, solved at the first call (callers release the GIL
    /// and are not on the thread pool).
    pub fn settle(self, data: &CycleData) -> Result<Stepped, StepError> {
        let mut out = self.stepped;
        let Some(ending) = self.ending else {
            return Ok(out);
        };
        let dp = data
            .reference()
            .map_err(StepError::Value)?
            .1
            .metrics
            .fuel_corrected_g;
        out.end = Some(match ending {
            Ending::Failed {
                step,
                correction_g,
                fuel_g,
                soc,
            } => {
                let penalty = dp + correction_g;
                out.reward = -penalty;
                End {
                    failed: Some((step, penalty)),
                    fuel_g,
                    fuel_corrected_g: fuel_g + penalty,
                    soc_final: soc,
                    dp_fuel_corrected_g: dp,
                }
            }
            Ending::Finished {
                fuel_g,
                fuel_corrected_g,
                soc_final,
            } => End {
                failed: None,
                fuel_g,
                fuel_corrected_g,
                soc_final,
                dp_fuel_corrected_g: dp,
            },
        });
        Ok(out)
    }
}

/// The Rust side of `emsbench.gym.HybridEmsEnv`: one cycle on one vehicle, its
/// candidate tables built once, an [`Episode`] per reset, and the DP reference
/// solved once, when first asked for.
#[pyclass(module = "emsbench._emsbench", name = "EnvCore")]
pub(crate) struct EnvCore {
    pub state: EnvState,
}

impl EnvCore {
    fn output<'py>(&self, py: Python<'py>, s: Stepped) -> PyResult<StepOutput<'py>> {
        let info = PyDict::new(py);
        if let Some(i) = s.candidate {
            info.set_item("fuel_g", s.fuel_g)?;
            info.set_item("soc", s.soc)?;
            info.set_item("candidate", i)?;
            info.set_item("engine_on", s.engine_on)?;
            info.set_item("battery_w", s.battery_w)?;
        }
        if let Some(end) = s.end {
            if let Some((step, penalty)) = end.failed {
                info.set_item("failed", self.state.failed.as_deref().unwrap_or(""))?;
                info.set_item("failed_at_step", step)?;
                info.set_item("penalty_g", penalty)?;
            }
            info.set_item("episode_fuel_g", end.fuel_g)?;
            info.set_item("episode_fuel_corrected_g", end.fuel_corrected_g)?;
            info.set_item("soc_final", end.soc_final)?;
            info.set_item("dp_fuel_corrected_g", end.dp_fuel_corrected_g)?;
            info.set_item("gap_pct", end.gap_pct())?;
            info.set_item("gap_g", end.fuel_corrected_g - end.dp_fuel_corrected_g)?;
        }
        let obs = self.state.observation()?;
        Ok((PyArray1::from_slice(py, &obs), s.reward, s.done, info))
    }

    fn step_request<'py>(&mut self, py: Python<'py>, r: Request) -> PyResult<StepOutput<'py>> {
        // The reference may be solved at the end: without the GIL.
        let state = &mut self.state;
        let s = py.detach(|| state.step(r))?;
        self.output(py, s)
    }
}

#[pymethods]
impl EnvCore {
    #[new]
    #[pyo3(signature = (cycle, vehicle = None, levels = 11, soc_step = 0.001))]
    fn new(
        py: Python<'_>,
        cycle: &Bound<'_, PyAny>,
        vehicle: Option<&Bound<'_, PyAny>>,
        levels: usize,
        soc_step: f64,
    ) -> PyResult<Self> {
        let model = model_of(py, vehicle)?;
        let cycle = followed(py, &model, cycle_of(cycle)?)?;
        let data = CycleData::new(py, cycle, model, levels, soc_step)?;
        Ok(EnvCore {
            state: EnvState::new(Arc::new(data)),
        })
    }

    /// Starts an episode: the observation at step 0.
    fn reset<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.state.reset(None).map_err(value_error)?;
        Ok(PyArray1::from_slice(py, &self.state.observation()?))
    }

    /// A step with a Discrete action `a` in [0, 2·levels): engine on for
    /// `a ≥ levels`, battery-power level `a mod levels` (fraction −1 … +1).
    fn step_discrete<'py>(&mut self, py: Python<'py>, action: i64) -> PyResult<StepOutput<'py>> {
        self.state.check_running()?;
        let r = discrete_request(action, self.state.data.levels).map_err(value_error)?;
        self.step_request(py, r)
    }

    /// A step with a Box action (engine request in [0, 1], on at ≥ 0.5;
    /// battery-power fraction in [−1, 1]).
    fn step_box<'py>(
        &mut self,
        py: Python<'py>,
        engine: f64,
        fraction: f64,
    ) -> PyResult<StepOutput<'py>> {
        self.state.check_running()?;
        let r = box_request(engine, fraction).map_err(value_error)?;
        self.step_request(py, r)
    }

    /// The current step's candidates: arrays fuel_g (with the start fuel from
    /// the current engine state), battery_w, chemical_w and soc_next (+inf
    /// where infeasible), feasible, engine_on; and the step's figures as
    /// floats: speed_mps (its mean speed), dt_s, soc, engine_was_on,
    /// engine_on_for_s.
    fn candidates<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.state.check_running()?;
        let e = self.state.episode()?;
        let table = &self.state.data.tables[e.step()];
        let ctx = e.context(table);
        let n = table.len();
        let (mut fuel, mut chem, mut soc_next, mut feasible) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for i in 0..n {
            fuel.push(ctx.fuel_with_start_g(i));
            match ctx.battery(i) {
                Ok(b) => {
                    chem.push(b.chemical_w);
                    soc_next.push(b.soc_next);
                    feasible.push(true);
                }
                Err(_) => {
                    chem.push(f64::INFINITY);
                    soc_next.push(f64::INFINITY);
                    feasible.push(false);
                }
            }
        }
        let d = PyDict::new(py);
        d.set_item("fuel_g", fuel.into_pyarray(py))?;
        d.set_item("battery_w", PyArray1::from_slice(py, &table.power_w))?;
        d.set_item("chemical_w", chem.into_pyarray(py))?;
        d.set_item("soc_next", soc_next.into_pyarray(py))?;
        d.set_item("feasible", feasible.into_pyarray(py))?;
        d.set_item("engine_on", PyArray1::from_slice(py, &table.engine_on))?;
        d.set_item("speed_mps", table.demand.speed_mps)?;
        d.set_item("dt_s", table.dt_s())?;
        d.set_item("soc", ctx.soc)?;
        d.set_item("engine_was_on", ctx.engine_on)?;
        d.set_item("engine_on_for_s", ctx.engine_on_for_s)?;
        Ok(d)
    }

    /// Battery power of fraction +1 (discharging) and −1 (charging, a
    /// magnitude) [W].
    #[getter]
    fn power_scale_w(&self) -> (f64, f64) {
        self.state.data.power_scale_w
    }

    /// The next step's index.
    #[getter]
    fn step_index(&self) -> usize {
        self.state
            .episode
            .as_ref()
            .map_or(self.state.data.cycle.steps(), |e| e.step())
    }

    /// Steps of the cycle.
    #[getter]
    fn steps(&self) -> usize {
        self.state.data.cycle.steps()
    }

    /// The cycle.
    #[getter]
    fn cycle(&self) -> PyCycle {
        PyCycle {
            inner: Arc::clone(&self.state.data.cycle),
        }
    }

    /// The finished episode as `simulate` returns a run (`metrics`,
    /// `trajectory`), or None before the end.
    fn result<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(r) = &self.state.finished else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("metrics", to_python(py, &r.metrics)?)?;
        d.set_item("trajectory", trajectory_dict(py, r)?)?;
        Ok(Some(d))
    }

    /// The DP optimum of this cycle and vehicle (solved once): as `dp()`
    /// returns it (without the cost-to-go).
    fn reference<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let data = &self.state.data;
        let r = py.detach(|| data.reference()).map_err(value_error)?;
        let d = PyDict::new(py);
        let path: Vec<u64> = r.0.path.iter().map(|&i| i as u64).collect();
        d.set_item("path", path.into_pyarray(py))?;
        d.set_item("metrics", to_python(py, &r.1.metrics)?)?;
        d.set_item("trajectory", trajectory_dict(py, &r.1)?)?;
        d.set_item("status", "optimal")?;
        Ok(d)
    }

    /// The observation names, in order.
    #[staticmethod]
    fn observation_names(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
        PyList::new(py, OBSERVATIONS)
    }

    /// The least and largest value of each observation over the cycle (as
    /// float32, the observations' type): the Box's bounds, finite, so that
    /// `check_env` has nothing to warn about and every observation lies in
    /// them exactly.
    fn observation_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        let mut lo = vec![0.0f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mut hi = vec![0.0f32, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0];
        let mut see = |i: usize, x: f64| {
            let x = x as f32;
            lo[i] = lo[i].min(x);
            hi[i] = hi[i].max(x);
        };
        let d = &self.state.data;
        for t in &d.tables {
            see(0, t.demand.speed_mps);
            see(1, t.demand.accel_mps2);
            see(2, t.demand.wheel_power_w);
            see(6, t.demand.dt_s);
        }
        for &v in d.cycle.speed_mps() {
            see(0, v);
        }
        (lo, hi)
    }
}
