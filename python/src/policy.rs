//! A Python policy as an emsbench controller: a [`Strategy`] that calls a
//! Python callable at every step (taking the GIL for the call), so that
//! `emsbench.score` runs a policy through the whole Rust score machinery (the
//! test set, the certified DP, the card) as it runs a registry strategy.
//!
//! Two kinds of observation:
//! - `protocol`: the external-controller protocol's messages
//!   (docs/score-protocol.md) as Python objects — `policy.reset(start)` at
//!   each cycle's start when the policy has a `reset`, then `policy(step)` per
//!   step, answered by a candidate index or `{"candidate": i, "s": s}`. The
//!   messages are the same JSON text the process receives (one function makes
//!   both, `strategy::step_message`), read by Python's `json`, and the answer
//!   is checked by the same `strategy::parse_answer`: the same ECMS gives the
//!   same card through either path.
//! - `env`: the Gymnasium environment's observation (float32, 7 entries) and
//!   its actions (Discrete or Box), mapped to a candidate by the
//!   environment's own rule ([`crate::env::nearest`]): an agent trained on
//!   `HybridEmsEnv` is scored as it acts there.
//!
//! A policy that raises, or answers what is not an action, fails the case
//! with the reason (as a crashed process does); the others go on. The cases
//! of one policy object run one at a time ([`Serial`]): it may keep state
//! over a cycle, and the GIL would serialise its calls anyway.

use std::sync::{Arc, Condvar, Mutex};

use emsbench::model::Model;
use emsbench::sim::{StepContext, Strategy, TripInfo};
use emsbench::strategy::{parse_answer, start_message, step_message};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};

use crate::env::{box_request, discrete_request, nearest, observation, power_scale_w, requested_w};

/// What the policy observes and answers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Mode {
    /// The protocol's messages; a candidate index.
    Protocol,
    /// The environment's observation; its Discrete action (`levels` per
    /// engine state) or its Box action.
    Env { discrete: bool, levels: usize },
}

/// A token held by the case that calls the policy, from its first step to
/// its end: one case at a time per policy object.
#[derive(Default)]
pub(crate) struct Serial {
    busy: Mutex<bool>,
    free: Condvar,
}

impl Serial {
    fn acquire(&self) {
        // A poisoned lock only means another case panicked: the flag is
        // still a plain bool.
        let mut busy = self.busy.lock().unwrap_or_else(|p| p.into_inner());
        while *busy {
            busy = self.free.wait(busy).unwrap_or_else(|p| p.into_inner());
        }
        *busy = true;
    }

    fn release(&self) {
        *self.busy.lock().unwrap_or_else(|p| p.into_inner()) = false;
        self.free.notify_one();
    }
}

/// The strategy of a Python policy (see the module's docs).
pub(crate) struct PyPolicy {
    name: String,
    policy: Arc<Py<PyAny>>,
    mode: Mode,
    serial: Arc<Serial>,
    held: bool,
    started: bool,
    failure: Option<String>,
    last_s: Option<f64>,
    feasible: Vec<usize>,
}

impl PyPolicy {
    pub fn new(name: &str, policy: Arc<Py<PyAny>>, mode: Mode, serial: Arc<Serial>) -> Self {
        PyPolicy {
            name: name.to_string(),
            policy,
            mode,
            serial,
            held: false,
            started: false,
            failure: None,
            last_s: None,
            feasible: Vec::new(),
        }
    }

    fn release(&mut self) {
        if self.held {
            self.held = false;
            self.serial.release();
        }
    }

    fn try_decide(&mut self, py: Python<'_>, ctx: &StepContext) -> Result<Option<usize>, String> {
        let raised =
            |what: &str, e: PyErr| format!("the policy raised at step {} ({what}): {e}", ctx.k);
        let json = py.import("json").map_err(|e| e.to_string())?;
        let policy = self.policy.bind(py);
        if !self.started {
            self.started = true;
            if policy.hasattr("reset").map_err(|e| e.to_string())? {
                let start = json
                    .call_method1("loads", (start_message(ctx)?,))
                    .map_err(|e| e.to_string())?;
                policy
                    .call_method1("reset", (start,))
                    .map_err(|e| raised("reset", e))?;
            }
        }
        match self.mode {
            Mode::Protocol => {
                let Some(line) = step_message(ctx, &mut self.feasible)? else {
                    // The battery's failure, not the policy's.
                    return Ok(None);
                };
                let step = json
                    .call_method1("loads", (line,))
                    .map_err(|e| e.to_string())?;
                let answer = policy.call1((step,)).map_err(|e| raised("step", e))?;
                let (candidate, s) = if answer.is_instance_of::<PyBool>() {
                    return Err(format!(
                        "the policy answered {answer} at step {}: give a candidate index or {{\"candidate\": INDEX}}",
                        ctx.k
                    ));
                } else if let Ok(i) = answer.extract::<i64>() {
                    let line = format!("{{\"candidate\": {i}}}");
                    parse_answer(&line, &self.feasible)
                        .map_err(|e| format!("at step {}: {e}", ctx.k))?
                } else if answer.is_instance_of::<PyDict>() {
                    let line: String = json
                        .call_method1("dumps", (&answer,))
                        .and_then(|t| t.extract())
                        .map_err(|e| format!("at step {}: the answer is not JSON ({e})", ctx.k))?;
                    parse_answer(&line, &self.feasible)
                        .map_err(|e| format!("at step {}: {e}", ctx.k))?
                } else {
                    let shown: String = answer.to_string().chars().take(80).collect();
                    return Err(format!(
                        "the policy answered `{shown}` at step {}: give a candidate index or {{\"candidate\": INDEX}}",
                        ctx.k
                    ));
                };
                self.last_s = s;
                Ok(Some(candidate))
            }
            Mode::Env { discrete, levels } => {
                let obs = observation(
                    Some(ctx.table),
                    0.0,
                    ctx.soc,
                    ctx.engine_on,
                    ctx.distance_m,
                    ctx.trip.estimated_distance_m,
                );
                let action = policy
                    .call1((PyArray1::from_slice(py, &obs),))
                    .map_err(|e| raised("step", e))?;
                let request = if discrete {
                    let a: i64 = action.extract().map_err(|_| {
                        format!(
                            "the policy answered `{action}` at step {}: not a Discrete action (an integer)",
                            ctx.k
                        )
                    })?;
                    discrete_request(a, levels)
                } else {
                    let a = box_action(py, &action).map_err(|e| format!("at step {}: {e}", ctx.k))?;
                    box_request(a[0], a[1])
                }
                .map_err(|e| format!("at step {}: {e}", ctx.k))?;
                Ok(nearest(
                    ctx,
                    request.engine_on,
                    requested_w(request.fraction, power_scale_w(ctx.model)),
                ))
            }
        }
    }
}

/// A Box action (any array-like of two numbers) as two `f64`s.
fn box_action(py: Python<'_>, action: &Bound<'_, PyAny>) -> Result<[f64; 2], String> {
    let np = py.import("numpy").map_err(|e| e.to_string())?;
    let a: Vec<f64> = np
        .call_method1("asarray", (action, "float64"))
        .and_then(|a| a.call_method0("ravel"))
        .and_then(|a| a.call_method0("tolist"))
        .and_then(|a| a.extract())
        .map_err(|_| format!("the action `{action}` is not an array of numbers"))?;
    match a.as_slice() {
        [e, f] => Ok([*e, *f]),
        _ => Err(format!(
            "a continuous action has shape (2,), got {} numbers",
            a.len()
        )),
    }
}

impl Strategy for PyPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self, _trip: &TripInfo) {
        if !self.held {
            self.serial.acquire();
            self.held = true;
        }
        self.started = false;
        self.failure = None;
        self.last_s = None;
    }

    fn decide(&mut self, ctx: &StepContext) -> Option<usize> {
        if self.failure.is_some() {
            return None;
        }
        match Python::attach(|py| self.try_decide(py, ctx)) {
            Ok(i) => i,
            Err(reason) => {
                self.failure = Some(reason);
                None
            }
        }
    }

    fn failure(&self) -> Option<String> {
        self.failure.clone()
    }

    fn equivalence_factor(&self) -> Option<f64> {
        self.last_s
    }

    fn refuses(&self, _model: &Model) -> Option<String> {
        None
    }
}

impl Drop for PyPolicy {
    fn drop(&mut self) {
        self.release();
    }
}
