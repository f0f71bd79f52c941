//! `emsbench.score`: a controller on a held-out test set against the
//! certified optimum, as `emsbench score` runs it (the same library call,
//! `emsbench::score::score_with`), with a Python policy as a third kind of
//! controller beside a registry strategy and an external process.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use emsbench::model::Model;
use emsbench::run::Registry;
use emsbench::score::{score_with, Controller, ScoreSpec, TestSetSpec};
use emsbench::strategy::ExternalSettings;
use pyo3::prelude::*;

use crate::policy::{Mode, PyPolicy, Serial};
use crate::{max_memory, model_of, settings_of, to_py, to_python, value_error};

/// The controller of a score that is not a Python policy: an external
/// `controller_cmd` or a registry `strategy` (exactly one).
fn controller(
    controller_cmd: Option<String>,
    strategy: Option<String>,
    s: Option<f64>,
    step_timeout: f64,
) -> PyResult<Controller> {
    match (controller_cmd, strategy) {
        (Some(command), None) => {
            if !(step_timeout.is_finite() && step_timeout > 0.0 && step_timeout <= 3600.0) {
                return Err(value_error(format!(
                    "step_timeout {step_timeout}: give seconds above 0 and at most 3600"
                )));
            }
            Ok(Controller::External(ExternalSettings {
                command,
                step_timeout: Duration::from_secs_f64(step_timeout),
            }))
        }
        (None, Some(name)) => Ok(Controller::Strategy { name, s_const: s }),
        _ => Err(value_error(
            "give exactly one controller: policy (a Python callable), controller_cmd (a process) or strategy (a name)",
        )),
    }
}

/// Scores a controller on the test set drawn from `seed`; returns the card
/// (the dict of `score.json`) and writes `report.md`, `score.json` and the
/// generated cycles (`cycles/`) to `out`.
#[pyfunction]
#[pyo3(signature = (out, policy = None, controller_cmd = None, strategy = None, s = None, name = "python", observation = "protocol", action_type = "discrete", levels = 11, step_timeout = 10.0, seed = 0, train = None, generated = 3, minutes = 20.0, standard = true, soc_init = None, vehicle = None, soc_step = 0.001, tolerance = None, tolerance_g = None, max_memory_gb = None, settings = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn score<'py>(
    py: Python<'py>,
    out: PathBuf,
    policy: Option<&Bound<'py, PyAny>>,
    controller_cmd: Option<String>,
    strategy: Option<String>,
    s: Option<f64>,
    name: &str,
    observation: &str,
    action_type: &str,
    levels: usize,
    step_timeout: f64,
    seed: u64,
    train: Option<Vec<String>>,
    generated: usize,
    minutes: f64,
    standard: bool,
    soc_init: Option<f64>,
    vehicle: Option<&Bound<'py, PyAny>>,
    soc_step: f64,
    tolerance: Option<f64>,
    tolerance_g: Option<f64>,
    max_memory_gb: Option<f64>,
    settings: Option<&Bound<'py, PyAny>>,
) -> PyResult<Py<PyAny>> {
    let policy = policy.filter(|p| !p.is_none());
    if policy.is_some() && (controller_cmd.is_some() || strategy.is_some()) {
        return Err(value_error(
            "give exactly one controller: policy (a Python callable), controller_cmd (a process) or strategy (a name)",
        ));
    }
    let mut model: Model = (*model_of(py, vehicle)?).clone();
    if let Some(soc) = soc_init {
        let b = &model.vehicle.config.battery;
        emsbench::limits::check_soc("soc_init", soc, b.soc_min, b.soc_max)
            .map_err(|e| to_py(&e))?;
        model.vehicle.config.battery.soc_init = soc;
    }
    let b = &model.vehicle.config.battery;
    emsbench::limits::check_soc_step("soc_step", soc_step, b.soc_min, b.soc_max)
        .map_err(|e| to_py(&e))?;
    let tolerance = match (tolerance, tolerance_g) {
        (None, None) => None,
        (None, Some(_)) => {
            return Err(value_error(
                "tolerance_g is the floor of a tolerance: give tolerance (in %) too",
            ))
        }
        (Some(pct), g) => {
            let t = emsbench::solver::Tolerance {
                pct,
                g: g.unwrap_or(1.0),
            };
            t.check()
                .map_err(|e| value_error(format!("tolerance {pct}: {e}")))?;
            Some(t)
        }
    };
    let mut registry = Registry::builtin();
    let controller = if let Some(p) = policy {
        if !p.is_callable() {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "policy: give a callable (the step's observation → its action)",
            ));
        }
        let mode = match (observation, action_type) {
            ("protocol", _) => Mode::Protocol,
            ("env", "discrete") => {
                if !(2..=1001).contains(&levels) {
                    return Err(value_error(format!(
                        "levels must be 2 … 1001 battery-power levels per engine state, got {levels}"
                    )));
                }
                Mode::Env {
                    discrete: true,
                    levels,
                }
            }
            ("env", "continuous") => Mode::Env {
                discrete: false,
                levels,
            },
            ("env", other) => {
                return Err(value_error(format!(
                    "action_type must be 'discrete' or 'continuous', got '{other}'"
                )))
            }
            (other, _) => {
                return Err(value_error(format!(
                    "observation must be 'protocol' (the external protocol's messages) or 'env' (the Gymnasium environment's), got '{other}'"
                )))
            }
        };
        let callable = Arc::new(p.clone().unbind());
        let serial = Arc::new(Serial::default());
        let owned = name.to_string();
        registry
            .register(name, move |_| {
                Ok(Box::new(PyPolicy::new(
                    &owned,
                    Arc::clone(&callable),
                    mode,
                    Arc::clone(&serial),
                )) as Box<dyn emsbench::sim::Strategy>)
            })
            .map_err(|e| value_error(format!("name: {e}")))?;
        Controller::Strategy {
            name: name.to_string(),
            s_const: None,
        }
    } else {
        controller(controller_cmd, strategy, s, step_timeout)?
    };
    let spec = ScoreSpec {
        test_set: TestSetSpec {
            seed,
            train: train.unwrap_or_default(),
            generated,
            minutes,
            standard,
        },
        controller,
        soc_step,
        // As the command line's default: the temperature state on a car
        // with an engine thermal model.
        temperature_step_k: Some(emsbench::solver::dp::TEMP_STEP_K),
        tolerance,
        max_memory_bytes: max_memory(max_memory_gb)?,
        settings: settings_of(settings)?,
    };
    let cycles_dir = out.join("cycles");
    // The GIL released: the DP runs on every core, and a Python policy's
    // case takes the GIL at each of its steps.
    let card = py
        .detach(|| {
            score_with(
                &model,
                &spec,
                registry,
                &cycles_dir,
                &AtomicBool::new(false),
                &|_| {},
            )
        })
        .map_err(|e| to_py(&e))?;
    let json = serde_json::to_string_pretty(&card).map_err(|e| value_error(e.to_string()))?;
    for (file, text) in [
        ("score.json", json.as_str()),
        ("report.md", &card.markdown()),
    ] {
        let path = out.join(file);
        emsbench::io::write_atomic(&path, text.as_bytes()).map_err(|e| to_py(&e))?;
    }
    to_python(py, &card)
}
