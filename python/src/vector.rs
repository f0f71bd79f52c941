//! The vector environment's Rust side (`emsbench.gym.HybridEmsVectorEnv`):
//! N episodes stepped in one call, numpy arrays in and out, with Gymnasium's
//! next-step autoreset (a sub-environment whose episode ended at a step is
//! reset at the next, which ignores its action and returns its first
//! observation with reward 0). Each sub-environment is an [`EnvState`] on
//! the single environments' [`CycleData`] (their tables and DP reference
//! shared), stepped by the same code as `EnvCore`: the vector equals N single
//! environments stepped alike, bit for bit. Large batches are stepped on the
//! rayon pool with the GIL released; every sub-environment writes only its
//! own slots, so the result does not depend on the threads.

use std::sync::Arc;

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use crate::env::{
    box_request, discrete_request, CycleData, Ending, EnvCore, EnvState, Request, StepError,
    Stepped, Unsettled, OBS_LEN,
};
use crate::value_error;

/// Sub-environments below which a step runs on the calling thread (the
/// pool's hand-off costs more than a few steps).
const PARALLEL_MIN_ENVS: usize = 64;

/// Most sub-environments of one vector.
const MAX_ENVS: usize = 1 << 16;

/// One sub-environment's share of a step.
#[derive(Debug, Clone, Copy, Default)]
struct Slot {
    obs: [f32; OBS_LEN],
    stepped: Stepped,
    /// The episode ended at this step: the DP reference to settle in.
    ending: Option<Ending>,
    /// Reset at this call (its action ignored).
    reset: bool,
}

/// N episodes on the cycles of the single environments' cores.
#[pyclass(module = "emsbench._emsbench", name = "VecEnvCore")]
pub(crate) struct VecEnvCore {
    cycles: Vec<Arc<CycleData>>,
    envs: Vec<EnvState>,
    /// The episode ended at the last step: reset at the next.
    pending: Vec<bool>,
    discrete: bool,
    slots: Vec<Slot>,
}

impl VecEnvCore {
    fn cycle_indices(&self, idx: Option<PyReadonlyArray1<'_, i64>>) -> PyResult<Vec<usize>> {
        let n = self.envs.len();
        let Some(idx) = idx else {
            return Ok(vec![0; n]);
        };
        let idx = idx.as_slice()?;
        if idx.len() != n {
            return Err(value_error(format!(
                "cycle indices: give one per sub-environment ({n}), got {}",
                idx.len()
            )));
        }
        idx.iter()
            .enumerate()
            .map(|(i, &c)| {
                usize::try_from(c)
                    .ok()
                    .filter(|&c| c < self.cycles.len())
                    .ok_or_else(|| {
                        value_error(format!(
                            "cycle index {c} of sub-environment {i} is out of range (0 … {})",
                            self.cycles.len() - 1
                        ))
                    })
            })
            .collect()
    }

    fn requests(&self, actions: &Bound<'_, PyAny>) -> PyResult<Vec<Request>> {
        let n = self.envs.len();
        let bad = |i: usize, e: String| value_error(format!("sub-environment {i}: {e}"));
        if self.discrete {
            let a: PyReadonlyArray1<'_, i64> = actions.extract().map_err(|_| {
                value_error(format!(
                    "Discrete actions: give an integer array of shape ({n},)"
                ))
            })?;
            let a = a.as_slice()?;
            if a.len() != n {
                return Err(value_error(format!(
                    "Discrete actions: give one per sub-environment ({n}), got {}",
                    a.len()
                )));
            }
            a.iter()
                .enumerate()
                .map(|(i, &x)| discrete_request(x, self.cycles[0].levels).map_err(|e| bad(i, e)))
                .collect()
        } else {
            let a: PyReadonlyArray2<'_, f64> = actions.extract().map_err(|_| {
                value_error(format!(
                    "continuous actions: give a float array of shape ({n}, 2)"
                ))
            })?;
            let a = a.as_array();
            if a.shape() != [n, 2] {
                return Err(value_error(format!(
                    "continuous actions: give shape ({n}, 2), got {:?}",
                    a.shape()
                )));
            }
            (0..n)
                .map(|i| box_request(a[[i, 0]], a[[i, 1]]).map_err(|e| bad(i, e)))
                .collect()
        }
    }

    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let flat: Vec<f32> = self.slots.iter().flat_map(|s| s.obs).collect();
        flat.into_pyarray(py).reshape([self.envs.len(), OBS_LEN])
    }
}

/// One sub-environment's step: a reset if its episode ended at the last.
fn step_one(
    env: &mut EnvState,
    pending: &mut bool,
    slot: &mut Slot,
    request: Request,
    next: &Arc<CycleData>,
) -> Result<(), StepError> {
    if *pending {
        env.reset(Some(next)).map_err(StepError::Value)?;
        *pending = false;
        *slot = Slot {
            obs: env.observation()?,
            stepped: Stepped::default(),
            ending: None,
            reset: true,
        };
        return Ok(());
    }
    env.check_running()?;
    // The reference is settled in after the pool's work (see
    // `EnvState::step_unsettled`).
    let u = env.step_unsettled(request)?;
    *pending = u.stepped.done;
    *slot = Slot {
        obs: env.observation()?,
        stepped: u.stepped,
        ending: u.ending,
        reset: false,
    };
    Ok(())
}

#[pymethods]
impl VecEnvCore {
    /// `num_envs` sub-environments on the cycles of `cores` (single
    /// environments' cores, one per cycle, all of one vehicle, levels and
    /// grid); `action_type` `discrete` or `continuous`.
    #[new]
    fn new(cores: Vec<PyRef<'_, EnvCore>>, num_envs: usize, action_type: &str) -> PyResult<Self> {
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(value_error(format!(
                "num_envs must be 1 … {MAX_ENVS}, got {num_envs}"
            )));
        }
        let discrete = match action_type {
            "discrete" => true,
            "continuous" => false,
            other => {
                return Err(value_error(format!(
                    "action_type must be 'discrete' or 'continuous', got '{other}'"
                )))
            }
        };
        let cycles: Vec<Arc<CycleData>> = cores.iter().map(|c| Arc::clone(&c.state.data)).collect();
        let Some(first) = cycles.first() else {
            return Err(value_error("cycles is empty: give at least one cycle"));
        };
        Ok(VecEnvCore {
            envs: (0..num_envs)
                .map(|_| EnvState::new(Arc::clone(first)))
                .collect(),
            pending: vec![false; num_envs],
            slots: vec![Slot::default(); num_envs],
            discrete,
            cycles,
        })
    }

    /// Starts every sub-environment's episode, sub-environment i on cycle
    /// `cycle_index[i]` (default 0): the observations, shape (N, 7).
    #[pyo3(signature = (cycle_index = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        cycle_index: Option<PyReadonlyArray1<'py, i64>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let idx = self.cycle_indices(cycle_index)?;
        for ((env, slot), &c) in self.envs.iter_mut().zip(&mut self.slots).zip(&idx) {
            env.reset(Some(&self.cycles[c])).map_err(value_error)?;
            *slot = Slot {
                obs: env.observation()?,
                ..Slot::default()
            };
        }
        self.pending.fill(false);
        self.observations(py)
    }

    /// One step of every sub-environment: `actions` (int64, shape (N,), or
    /// float64, shape (N, 2)); `next_cycle[i]`, the cycle of sub-environment
    /// i if it resets at this step (default 0). Returns (observations,
    /// rewards, terminated, reset, info): `reset[i]` says sub-environment i
    /// was reset (its action ignored); info holds arrays `fuel_g`, `soc`,
    /// `candidate` (−1 where none), and at an episode's end (`ended`)
    /// `episode_fuel_g`, `episode_fuel_corrected_g`, `soc_final`,
    /// `dp_fuel_corrected_g`, `gap_pct`, `failed`.
    #[pyo3(signature = (actions, next_cycle = None))]
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        next_cycle: Option<PyReadonlyArray1<'py, i64>>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyDict>,
    )> {
        let requests = self.requests(actions)?;
        let next = self.cycle_indices(next_cycle)?;
        let cycles = &self.cycles;
        let work = self
            .envs
            .iter_mut()
            .zip(&mut self.pending)
            .zip(&mut self.slots)
            .zip(requests.iter().zip(&next));
        let results: Vec<Result<(), StepError>> = if requests.len() >= PARALLEL_MIN_ENVS {
            let work: Vec<_> = work.collect();
            py.detach(|| {
                work.into_par_iter()
                    .map(|(((env, pending), slot), (&r, &c))| {
                        step_one(env, pending, slot, r, &cycles[c])
                    })
                    .collect()
            })
        } else {
            py.detach(|| {
                work.map(|(((env, pending), slot), (&r, &c))| {
                    step_one(env, pending, slot, r, &cycles[c])
                })
                .collect()
            })
        };
        let named = |i: usize, e: StepError| match e {
            StepError::Value(m) => value_error(format!("sub-environment {i}: {m}")),
            StepError::Runtime(m) => PyRuntimeError::new_err(format!("sub-environment {i}: {m}")),
        };
        for (i, r) in results.into_iter().enumerate() {
            r.map_err(|e| named(i, e))?;
        }
        // The ended episodes' DP references, on this thread (solved at a
        // cycle's first end, with the GIL released; the DP uses the pool).
        for (i, (slot, env)) in self.slots.iter_mut().zip(&self.envs).enumerate() {
            if let Some(ending) = slot.ending.take() {
                let u = Unsettled {
                    stepped: slot.stepped,
                    ending: Some(ending),
                };
                slot.stepped = py.detach(|| u.settle(&env.data)).map_err(|e| named(i, e))?;
            }
        }
        let s = &self.slots;
        let col = |f: &dyn Fn(&Slot) -> f64| -> Vec<f64> { s.iter().map(f).collect() };
        let end = |f: &dyn Fn(&crate::env::End) -> f64| -> Vec<f64> {
            s.iter()
                .map(|x| x.stepped.end.as_ref().map_or(0.0, f))
                .collect()
        };
        let info = PyDict::new(py);
        info.set_item("fuel_g", col(&|x| x.stepped.fuel_g).into_pyarray(py))?;
        info.set_item("soc", col(&|x| x.stepped.soc).into_pyarray(py))?;
        let candidate: Vec<i64> = s
            .iter()
            .map(|x| x.stepped.candidate.map_or(-1, |c| c as i64))
            .collect();
        info.set_item("candidate", candidate.into_pyarray(py))?;
        let ended: Vec<bool> = s.iter().map(|x| x.stepped.end.is_some()).collect();
        info.set_item("ended", ended.into_pyarray(py))?;
        info.set_item("episode_fuel_g", end(&|e| e.fuel_g).into_pyarray(py))?;
        info.set_item(
            "episode_fuel_corrected_g",
            end(&|e| e.fuel_corrected_g).into_pyarray(py),
        )?;
        info.set_item("soc_final", end(&|e| e.soc_final).into_pyarray(py))?;
        info.set_item(
            "dp_fuel_corrected_g",
            end(&|e| e.dp_fuel_corrected_g).into_pyarray(py),
        )?;
        info.set_item("gap_pct", end(&|e| e.gap_pct()).into_pyarray(py))?;
        let failed: Vec<bool> = s
            .iter()
            .map(|x| x.stepped.end.is_some_and(|e| e.failed.is_some()))
            .collect();
        info.set_item("failed", failed.into_pyarray(py))?;
        let rewards: Vec<f64> = col(&|x| x.stepped.reward);
        let terminated: Vec<bool> = s.iter().map(|x| x.stepped.done).collect();
        let reset: Vec<bool> = s.iter().map(|x| x.reset).collect();
        Ok((
            self.observations(py)?,
            rewards.into_pyarray(py),
            terminated.into_pyarray(py),
            reset.into_pyarray(py),
            info,
        ))
    }

    /// Sub-environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.envs.len()
    }
}
