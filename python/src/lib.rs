//! `emsbench._emsbench`: the Rust side of the Python package.
//!
//! Everything here calls the emsbench library through the same functions the
//! command line uses (vehicle and cycle resolution, `dp_on_cycle`, the PMP
//! shooting, the strategies, the simulator's [`Episode`]), so a figure from
//! Python is the CLI's figure. Results cross as plain Python objects: metrics and
//! reports as the dicts of the CLI's JSON, trajectories as numpy arrays (one per
//! CSV column). Solves release the GIL. Every error is a Python exception with
//! the library's message; nothing panics across the boundary.
//!
//! The Python layer (`emsbench/__init__.py`, `emsbench/gym.py`) wraps these in
//! classes with docstrings; `emsbench/_emsbench.pyi` types this module.

mod env;
mod policy;
mod score;
mod vector;

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use emsbench::cycle::{self, DriveCycle};
use emsbench::model::Model;
use emsbench::sim::{self, SimOptions, SimResult};
use emsbench::solver::{self, DpReport, DpSettings, PmpReport, PmpSettings, PmpStatus};
use emsbench::strategy::{self, StrategySettings};
use emsbench::vehicle::{library, Vehicle};
use numpy::{IntoPyArray, PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::{
    PyFileNotFoundError, PyMemoryError, PyOSError, PyRuntimeError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// An error of the library as the Python exception a user expects: a missing
/// file `FileNotFoundError`, an unreadable one `OSError`, a solve or table that
/// would not fit `MemoryError`, anything else about the input `ValueError`.
/// The message is the library's (the CLI prints the same).
/// The library's message of `e` and its causes, its command-line hints
/// worded as the keyword arguments they are here.
fn message(e: &(dyn std::error::Error + 'static)) -> String {
    chain(e)
        .replace("--max-memory GB", "max_memory_gb")
        .replace("--max-memory", "max_memory_gb")
        .replace("--soc-step", "soc_step")
}

fn to_py(e: &(dyn std::error::Error + 'static)) -> PyErr {
    let message = message(e);
    let memory = |err: &(dyn std::error::Error + 'static)| {
        use emsbench::model::TablesError;
        use solver::{CycleDpError, DpError};
        err.downcast_ref::<emsbench::limits::MemoryError>()
            .is_some()
            || matches!(
                err.downcast_ref::<CycleDpError>(),
                Some(
                    CycleDpError::Memory(_)
                        | CycleDpError::Refused(DpError::Memory(_))
                        | CycleDpError::Tables(TablesError::Memory(_))
                )
            )
            || matches!(
                err.downcast_ref::<TablesError>(),
                Some(TablesError::Memory(_))
            )
    };
    let mut source: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(err) = source {
        if let Some(io) = err.downcast_ref::<std::io::Error>() {
            return if io.kind() == std::io::ErrorKind::NotFound {
                PyFileNotFoundError::new_err(message)
            } else {
                PyOSError::new_err(message)
            };
        }
        if memory(err) {
            return PyMemoryError::new_err(message);
        }
        source = err.source();
    }
    PyValueError::new_err(message)
}

/// The error and its causes, as the CLI prints them (`a: b`), without repeats
/// (a transparent wrapper says what its source says).
fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut parts: Vec<String> = vec![e.to_string()];
    let mut source = e.source();
    while let Some(s) = source {
        let text = s.to_string();
        if !parts.iter().any(|p| p.contains(&text)) {
            parts.push(text);
        }
        source = s.source();
    }
    parts.join(": ")
}

fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// A JSON-serialisable value as the Python object `json.loads` makes of the
/// CLI's output: the same keys, the same floats (serde_json writes the shortest
/// round-tripping form, Python parses it exactly).
fn to_python<T: serde::Serialize>(py: Python<'_>, value: &T) -> PyResult<Py<PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

/// Any one-dimensional array-like of numbers as `f64`s (through
/// `numpy.asarray`), or a `ValueError` naming the argument.
fn f64_vector(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    let np = obj.py().import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj, "float64"))
        .map_err(|e| value_error(format!("{name}: not an array of numbers ({e})")))?;
    let arr: PyReadonlyArray1<'_, f64> = arr.extract().map_err(|_| {
        value_error(format!(
            "{name}: give a one-dimensional array (one value per sample)"
        ))
    })?;
    Ok(arr.to_vec()?)
}

/// A drive cycle (speed against time, with grade).
#[pyclass(frozen, module = "emsbench._emsbench", name = "Cycle")]
struct PyCycle {
    inner: Arc<DriveCycle>,
}

#[pymethods]
impl PyCycle {
    /// A built-in cycle or trip (`emsbench.cycles()`), or a composition such as
    /// `udds+hwfet` or `nedc*8`.
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<Self> {
        let path = std::path::Path::new(name);
        if path.extension().is_some_and(|e| e == "csv") {
            return Err(value_error(format!(
                "`{name}` is a file name: use Cycle.from_csv for a CSV file"
            )));
        }
        let c = cycle::resolve(name).map_err(|e| to_py(&e))?;
        Ok(PyCycle { inner: Arc::new(c) })
    }

    /// A cycle from a CSV file with `time_s,speed_mps[,grade]`,
    /// `time_s,speed_kmh[,grade]` or FASTSim's
    /// `time_seconds,speed_meters_per_second,grade`; named after the file.
    #[staticmethod]
    fn from_csv(path: PathBuf) -> PyResult<Self> {
        let c = cycle::load_csv(&path).map_err(|e| to_py(&e))?;
        Ok(PyCycle { inner: Arc::new(c) })
    }

    /// A cycle from arrays of time [s], speed [m/s] and grade (rise over run;
    /// zero if not given), each one value per sample.
    #[staticmethod]
    #[pyo3(signature = (time_s, speed_mps, grade = None, name = "arrays"))]
    fn from_arrays(
        time_s: &Bound<'_, PyAny>,
        speed_mps: &Bound<'_, PyAny>,
        grade: Option<&Bound<'_, PyAny>>,
        name: &str,
    ) -> PyResult<Self> {
        let (t, v) = (
            f64_vector(time_s, "time_s")?,
            f64_vector(speed_mps, "speed_mps")?,
        );
        let g = grade
            .filter(|g| !g.is_none())
            .map(|g| f64_vector(g, "grade"))
            .transpose()?;
        if v.len() != t.len() || g.as_ref().is_some_and(|g| g.len() != t.len()) {
            return Err(value_error(format!(
                "{name}: time_s has {} samples, speed_mps {}{}: give one value per sample in each",
                t.len(),
                v.len(),
                g.as_ref()
                    .map_or(String::new(), |g| format!(", grade {}", g.len()))
            )));
        }
        let c = DriveCycle::new(name, t, v, g).map_err(|e| to_py(&e))?;
        Ok(PyCycle { inner: Arc::new(c) })
    }

    /// The cycle's name.
    #[getter]
    fn name(&self) -> &str {
        self.inner.name()
    }

    /// Sample times [s].
    #[getter]
    fn time_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.time_s())
    }

    /// Sample speeds [m/s].
    #[getter]
    fn speed_mps<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.speed_mps())
    }

    /// Grade per sample (rise over run).
    #[getter]
    fn grade<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.grade())
    }

    /// Steps (samples − 1).
    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps()
    }

    /// Duration [s].
    #[getter]
    fn duration_s(&self) -> f64 {
        self.inner.duration_s()
    }

    /// Distance [m].
    #[getter]
    fn distance_m(&self) -> f64 {
        self.inner.distance_m()
    }

    /// The trip-length estimate given to causal strategies [m].
    #[getter]
    fn estimated_distance_m(&self) -> f64 {
        self.inner.estimated_distance_m()
    }

    fn __len__(&self) -> usize {
        self.inner.steps() + 1
    }

    fn __repr__(&self) -> String {
        format!(
            "Cycle('{}', {} steps, {:.0} s, {:.3} km)",
            self.inner.name(),
            self.inner.steps(),
            self.inner.duration_s(),
            self.inner.distance_m() / 1e3
        )
    }
}

/// A vehicle, with its model ready (candidate tables are built per cycle).
#[pyclass(frozen, module = "emsbench._emsbench", name = "Vehicle")]
struct PyVehicle {
    model: Arc<Model>,
    /// How missing equivalence factors were derived, if they were.
    note: Option<String>,
}

impl PyVehicle {
    fn from_vehicle(py: Python<'_>, v: Vehicle) -> PyResult<Self> {
        let (v, note) = py
            .detach(|| emsbench::analysis::complete_factors(v))
            .map_err(|e| to_py(&e))?;
        Ok(PyVehicle {
            model: Arc::new(Model::new(v)),
            note,
        })
    }
}

#[pymethods]
impl PyVehicle {
    /// A library vehicle by name (`Vehicle.library()`); the built-in
    /// V60-PHEV-like car by default.
    #[staticmethod]
    #[pyo3(signature = (name = "v60-phev-like"))]
    fn builtin(py: Python<'_>, name: &str) -> PyResult<Self> {
        let entry = library::entry(name).ok_or_else(|| {
            value_error(format!(
                "unknown vehicle `{name}` (library: {}; Vehicle.from_toml reads a file)",
                library::names()
            ))
        })?;
        Self::from_vehicle(py, entry.vehicle().map_err(|e| to_py(&e))?)
    }

    /// A vehicle file (TOML; `emsbench vehicle` prints a documented one). A file
    /// without `[factors]` gets them derived on NEDC, as on the command line
    /// (`note` says how).
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let v = Vehicle::load(&path).map_err(|e| to_py(&e))?;
        Self::from_vehicle(py, v)
    }

    /// The library's names.
    #[staticmethod]
    fn library() -> Vec<&'static str> {
        library::LIBRARY.iter().map(|e| e.name).collect()
    }

    /// The vehicle's name (its file's `name`).
    #[getter]
    fn name(&self) -> &str {
        &self.model.vehicle.config.name
    }

    /// The layout: through-the-road, p2, series or power-split.
    #[getter]
    fn kind(&self) -> &'static str {
        self.model.vehicle.config.powertrain.kind.as_str()
    }

    /// How missing equivalence factors were derived (None if the file has them).
    #[getter]
    fn note(&self) -> Option<&str> {
        self.note.as_deref()
    }

    /// The battery's figures and the problem's SoC window: capacity_ah, soc_min,
    /// soc_max, soc_init, soc_final, current limits [A], aux_power_w.
    #[getter]
    fn battery<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let b = &self.model.vehicle.config.battery;
        let d = PyDict::new(py);
        d.set_item("capacity_ah", b.capacity_ah)?;
        d.set_item("soc_min", b.soc_min)?;
        d.set_item("soc_max", b.soc_max)?;
        d.set_item("soc_init", b.soc_init)?;
        d.set_item("soc_final", b.soc_final)?;
        d.set_item("current_max_discharge_a", b.current_max_discharge_a)?;
        d.set_item("current_max_charge_a", b.current_max_charge_a)?;
        d.set_item("aux_power_w", b.aux_power_w)?;
        Ok(d)
    }

    /// The equivalence factors: s_dis (prices the final-SoC correction),
    /// s_chg, s_sustain.
    #[getter]
    fn factors(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        to_python(py, &self.model.vehicle.factors)
    }

    /// The fuel's lower heating value [J/g].
    #[getter]
    fn lhv_j_per_g(&self) -> f64 {
        self.model.vehicle.engine.lhv_j_per_g
    }

    /// Fuel of an engine start [g].
    #[getter]
    fn start_fuel_g(&self) -> f64 {
        self.model.vehicle.engine.start_fuel_g
    }

    fn __repr__(&self) -> String {
        format!("Vehicle('{}', {})", self.name(), self.kind())
    }
}

/// The trajectory as numpy arrays, one per CSV column (`emsbench dp --csv`
/// writes the same numbers), and `candidate` (the applied candidate's index in
/// its step's table). A column with undefined entries (`s`, `lambda`) comes
/// with a boolean mask `<name>_defined`; its undefined entries are 0.
fn trajectory_dict<'py>(py: Python<'py>, run: &SimResult) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, col) in sim::trajectory_table(&run.trajectory) {
        let values: Vec<f64> = col.iter().map(|v| v.unwrap_or(0.0)).collect();
        if col.iter().any(Option::is_none) {
            let defined: Vec<bool> = col.iter().map(Option::is_some).collect();
            d.set_item(format!("{name}_defined"), defined.into_pyarray(py))?;
        }
        d.set_item(name, values.into_pyarray(py))?;
    }
    let candidates: Vec<u64> = run
        .trajectory
        .samples
        .iter()
        .map(|s| s.candidate as u64)
        .collect();
    d.set_item("candidate", candidates.into_pyarray(py))?;
    Ok(d)
}

fn cycle_of(obj: &Bound<'_, PyAny>) -> PyResult<Arc<DriveCycle>> {
    if let Ok(c) = obj.cast::<PyCycle>() {
        return Ok(Arc::clone(&c.get().inner));
    }
    // As the command line's `--cycle NAME|FILE|COMPOSITION`: a built-in name,
    // a composition, or a CSV file (a str or an os.PathLike).
    if let Ok(spec) = obj.extract::<PathBuf>() {
        let spec = spec.to_string_lossy();
        let c = cycle::resolve(&spec).map_err(|e| to_py(&e))?;
        return Ok(Arc::new(c));
    }
    Err(pyo3::exceptions::PyTypeError::new_err(
        "cycle: give an emsbench.Cycle, the name of a built-in cycle or a CSV file's path",
    ))
}

/// The cycle `model`'s car drives, as every command drives it
/// ([`Model::follow`]): the cycle itself, or where the powertrain cannot meet
/// the trace the achieved one, said by a `UserWarning` (the results carry the
/// deficit: `metrics["trace_miss"]`); a car that cannot move at all
/// raises.
fn followed(py: Python<'_>, model: &Model, cycle: Arc<DriveCycle>) -> PyResult<Arc<DriveCycle>> {
    let achieved = py.detach(|| model.follow(&cycle)).map_err(|e| to_py(&e))?;
    let Some(line) = achieved.trace_miss_line() else {
        return Ok(cycle);
    };
    let warnings = py.import("warnings")?;
    warnings.call_method1("warn", (line,))?;
    Ok(Arc::new(achieved))
}

fn model_of(py: Python<'_>, obj: Option<&Bound<'_, PyAny>>) -> PyResult<Arc<Model>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(PyVehicle::builtin(py, "v60-phev-like")?.model);
    };
    if let Ok(v) = obj.cast::<PyVehicle>() {
        return Ok(Arc::clone(&v.get().model));
    }
    // As the command line's `--vehicle FILE|NAME`: a vehicle file (a str or
    // an os.PathLike), or a library name.
    if let Ok(path) = obj.extract::<PathBuf>() {
        let v = library::resolve(&path).map_err(|e| to_py(&e))?;
        return Ok(PyVehicle::from_vehicle(py, v)?.model);
    }
    Err(pyo3::exceptions::PyTypeError::new_err(
        "vehicle: give an emsbench.Vehicle, the name of a library vehicle or a vehicle file's path",
    ))
}

/// `None` (the defaults), a dict shaped like the settings file, or the path of
/// a settings file (TOML, `emsbench settings` prints the defaults).
fn settings_of(obj: Option<&Bound<'_, PyAny>>) -> PyResult<StrategySettings> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(StrategySettings::default());
    };
    if obj.is_instance_of::<PyDict>() {
        let py = obj.py();
        let text: String = py
            .import("json")?
            .call_method1("dumps", (obj,))?
            .extract()?;
        let s: StrategySettings =
            serde_json::from_str(&text).map_err(|e| value_error(format!("settings: {e}")))?;
        s.validate()
            .map_err(|e| value_error(format!("settings: {e}")))?;
        return Ok(s);
    }
    let path: PathBuf = obj.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err("settings: give a dict, a path or None")
    })?;
    let text = emsbench::io::read_text(&path, emsbench::limits::MAX_TEXT_INPUT_BYTES)
        .map_err(|e| to_py(&e))?;
    StrategySettings::from_toml(&text, &path.display().to_string())
        .map_err(|e| value_error(e.to_string()))
}

fn max_memory(gb: Option<f64>) -> PyResult<u64> {
    Ok(match gb {
        Some(gb) => emsbench::limits::max_memory_bytes(gb).map_err(|e| to_py(&e))?,
        None => emsbench::limits::DEFAULT_MAX_MEMORY_BYTES,
    })
}

/// The built-in cycles and trips with their figures (`emsbench cycles --json`).
#[pyfunction]
fn cycles(py: Python<'_>) -> PyResult<Py<PyAny>> {
    to_python(py, &cycle::catalogue())
}

/// The default strategy settings as a dict (the sections of `emsbench settings`).
#[pyfunction]
fn default_settings(py: Python<'_>) -> PyResult<Py<PyAny>> {
    to_python(py, &StrategySettings::default())
}

/// The DP on a cycle, as `emsbench dp --cycle` computes it. Returns a dict:
/// `report` (the CLI's `--json`), `trajectory` (when optimal), `path`, and with
/// `cost_to_go` the stage × engine state × SoC array and its `soc_grid`. With
/// `tolerance` (% ; floor `tolerance_g` grams, default 1) the DP is refined
/// until its bracket is within it. On a car with an engine thermal model the
/// engine temperature is a DP state (`temp_step` K apart, default 2;
/// `temperature_state=False` for the one-state DP of the warm map), started at
/// `engine_temp_start` K (default the file's) with `ambient` K; `cost_to_go`
/// is then stage × engine state × temperature × SoC, with `temperature_grid`.
#[pyfunction]
#[pyo3(signature = (cycle, vehicle = None, soc_step = 0.001, engine_state = true, max_memory_gb = None, cost_to_go = false, loss_weight = 0.0, wear_weight = 0.0, tolerance = None, tolerance_g = None, temp_step = None, temperature_state = true, engine_temp_start = None, ambient = None))]
#[allow(clippy::too_many_arguments)]
fn dp<'py>(
    py: Python<'py>,
    cycle: &Bound<'py, PyAny>,
    vehicle: Option<&Bound<'py, PyAny>>,
    soc_step: f64,
    engine_state: bool,
    max_memory_gb: Option<f64>,
    cost_to_go: bool,
    loss_weight: f64,
    wear_weight: f64,
    tolerance: Option<f64>,
    tolerance_g: Option<f64>,
    temp_step: Option<f64>,
    temperature_state: bool,
    engine_temp_start: Option<f64>,
    ambient: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let tolerance = match (tolerance, tolerance_g) {
        (None, None) => None,
        (None, Some(_)) => {
            return Err(value_error(
                "tolerance_g is the floor of a tolerance: give tolerance (in %) too",
            ))
        }
        (Some(pct), g) => {
            let t = solver::Tolerance {
                pct,
                g: g.unwrap_or(1.0),
            };
            t.check()
                .map_err(|e| value_error(format!("tolerance {pct}: {e}")))?;
            Some(t)
        }
    };
    let cycle = cycle_of(cycle)?;
    let mut model: Model = (*model_of(py, vehicle)?).clone();
    let battery = emsbench::vehicle::BatteryWeights {
        loss_g_per_kj: loss_weight,
        wear_g_per_ah: wear_weight,
    };
    battery
        .check("loss_weight / wear_weight")
        .map_err(value_error)?;
    for (name, value) in [
        ("engine_temp_start", engine_temp_start),
        ("ambient", ambient),
    ] {
        let Some(t) = value else { continue };
        if !(t.is_finite() && (150.0..=1000.0).contains(&t)) {
            return Err(value_error(format!(
                "{name} is a temperature in kelvin between 150 and 1000, got {t}"
            )));
        }
        let Some(th) = model.vehicle.engine.thermal.as_mut() else {
            return Err(value_error(format!(
                "{name} needs a vehicle with an [engine.thermal] model; `{}` has none",
                model.vehicle.config.name
            )));
        };
        if name == "ambient" {
            th.ambient_k = t;
        } else {
            th.temp_start_k = t;
        }
    }
    let temperature_step_k = match (temperature_state, temp_step) {
        (false, Some(_)) => {
            return Err(value_error(
                "temp_step is the temperature state's spacing: not with temperature_state=False",
            ))
        }
        (false, None) => None,
        (true, step) => {
            let step = step.unwrap_or(emsbench::solver::dp::TEMP_STEP_K);
            if !(step.is_finite() && step > 0.0 && step <= 50.0) {
                return Err(value_error(format!(
                    "temp_step is the DP's temperature spacing in kelvin, > 0 and at most 50, got {step}"
                )));
            }
            Some(step)
        }
    };
    let settings = DpSettings {
        temperature_step_k,
        battery,
        soc_step,
        engine_state,
        max_memory_bytes: max_memory(max_memory_gb)?,
        keep_cost_to_go: cost_to_go,
        tolerance,
        ..DpSettings::default()
    };
    let cycle = followed(py, &model, cycle)?;
    let started = Instant::now();
    let (problem, run, report, solve_s) = py.detach(|| {
        let (problem, run) = solver::dp_on_cycle(&model, &cycle, &settings, &|_| {}, started)
            .map_err(|e| to_py(&e))?;
        let solve_s = started.elapsed().as_secs_f64();
        let report =
            DpReport::new(&problem, &run.solution, run.run.as_ref(), solve_s).ok_or_else(|| {
                PyRuntimeError::new_err("internal error: the DP's path does not match its problem")
            })?;
        Ok::<_, PyErr>((problem, run, report, solve_s))
    })?;
    drop(problem);
    let d = PyDict::new(py);
    d.set_item("report", to_python(py, &report)?)?;
    d.set_item("solve_s", solve_s)?;
    let path: Vec<u64> = run.solution.path.iter().map(|&i| i as u64).collect();
    d.set_item("path", path.into_pyarray(py))?;
    if let Some(r) = &run.run {
        d.set_item("trajectory", trajectory_dict(py, r)?)?;
        d.set_item("metrics", to_python(py, &r.metrics)?)?;
    }
    if let Some(c) = run.solution.cost_to_go {
        d.set_item("soc_grid", c.soc.into_pyarray(py))?;
        d.set_item("cost_to_go", c.values.into_pyarray(py))?;
    }
    if let Some(c) = run.solution.slow_cost_to_go {
        d.set_item("soc_grid", c.soc.into_pyarray(py))?;
        for a in &c.axes {
            let key = match a.name {
                "engine_temp" => "temperature_grid".to_string(),
                other => format!("{other}_grid"),
            };
            d.set_item(key, a.nodes.clone().into_pyarray(py))?;
        }
        d.set_item("cost_to_go", c.values.into_pyarray(py))?;
    }
    Ok(d)
}

/// The Pontryagin shooting, as `emsbench pmp` runs it: `report` (its
/// `--json`), `metrics`, `trajectory`.
#[pyfunction]
#[pyo3(signature = (cycle, vehicle = None, dynamic_costate = false, engine_costate = true))]
fn pmp<'py>(
    py: Python<'py>,
    cycle: &Bound<'py, PyAny>,
    vehicle: Option<&Bound<'py, PyAny>>,
    dynamic_costate: bool,
    engine_costate: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let model = model_of(py, vehicle)?;
    let cycle = followed(py, &model, cycle_of(cycle)?)?;
    let settings = PmpSettings {
        dynamic_costate,
        engine_costate,
        ..PmpSettings::default()
    };
    let sol = py.detach(|| {
        let tables = model.tables(&cycle).map_err(|e| to_py(&e))?;
        solver::shoot_pmp(&model, &cycle, &tables, &settings, &SimOptions::default())
            .map_err(|e| to_py(&e))
    })?;
    let d = PyDict::new(py);
    d.set_item("report", to_python(py, &PmpReport::new(&sol, &settings))?)?;
    d.set_item(
        "optimal",
        matches!(sol.status, PmpStatus::Optimal | PmpStatus::Inactive),
    )?;
    d.set_item("metrics", to_python(py, &sol.run.metrics)?)?;
    d.set_item("trajectory", trajectory_dict(py, &sol.run)?)?;
    Ok(d)
}

/// A causal strategy (or `pmp`) over a cycle, as `emsbench simulate` runs it:
/// `metrics` (its `--json`) and `trajectory`.
#[pyfunction]
#[pyo3(signature = (cycle, vehicle = None, strategy = "rule-cdcs", settings = None, s = None, trip_km = None))]
fn simulate<'py>(
    py: Python<'py>,
    cycle: &Bound<'py, PyAny>,
    vehicle: Option<&Bound<'py, PyAny>>,
    strategy: &str,
    settings: Option<&Bound<'py, PyAny>>,
    s: Option<f64>,
    trip_km: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let model = model_of(py, vehicle)?;
    let cycle = followed(py, &model, cycle_of(cycle)?)?;
    let settings = settings_of(settings)?;
    if let Some(km) = trip_km {
        if !(km.is_finite() && km > 0.0 && km <= 1e6) {
            return Err(value_error(format!(
                "trip_km must be a positive number of kilometres up to 1e6, got {km}"
            )));
        }
    }
    if s.is_some() && strategy != "ecms-const" {
        return Err(value_error(format!(
            "s is the factor of ecms-const; `{strategy}` takes its factors from settings"
        )));
    }
    let opts = SimOptions {
        estimated_distance_m: trip_km.map(|km| km * 1e3),
        ..SimOptions::default()
    };
    let run = if strategy == "pmp" {
        py.detach(|| {
            let tables = model.tables(&cycle).map_err(|e| to_py(&e))?;
            solver::shoot_pmp(&model, &cycle, &tables, &PmpSettings::default(), &opts)
                .map(|sol| sol.run)
                .map_err(|e| to_py(&e))
        })?
    } else {
        let mut strat =
            strategy::build(strategy, &settings, s).map_err(|e| value_error(e.to_string()))?;
        py.detach(|| sim::simulate(&model, &cycle, strat.as_mut(), &opts))
            .map_err(|e| to_py(&e))?
    };
    let d = PyDict::new(py);
    d.set_item("metrics", to_python(py, &run.metrics)?)?;
    d.set_item("trajectory", trajectory_dict(py, &run)?)?;
    Ok(d)
}

/// The discretised problem as `emsbench export` writes it
/// (emsbench.problem.v1): the JSON text, also written atomically to `path` if
/// given.
#[pyfunction]
#[pyo3(signature = (cycle, vehicle = None, soc_step = 0.001, path = None))]
fn export_problem<'py>(
    py: Python<'py>,
    cycle: &Bound<'py, PyAny>,
    vehicle: Option<&Bound<'py, PyAny>>,
    soc_step: f64,
    path: Option<PathBuf>,
) -> PyResult<String> {
    let model = model_of(py, vehicle)?;
    let cycle = followed(py, &model, cycle_of(cycle)?)?;
    let b = &model.vehicle.config.battery;
    emsbench::limits::check_soc_step("soc_step", soc_step, b.soc_min, b.soc_max)
        .map_err(|e| to_py(&e))?;
    let text = py.detach(|| {
        let problem = solver::Problem::build(&model, &cycle, soc_step).map_err(|e| to_py(&e))?;
        serde_json::to_string(&problem.to_file())
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    })?;
    if let Some(p) = path {
        emsbench::io::write_atomic(&p, text.as_bytes()).map_err(|e| to_py(&e))?;
    }
    Ok(text)
}

/// The benchmark with its report, as `emsbench run` writes it: `vehicles`
/// (library names or files; default: the whole library — one vehicle gets the
/// one-vehicle layout), `cycles`, `strategies` (defaults: the CLI's),
/// `settings` (a TOML file). Returns the summary rows (summary.json).
#[pyfunction]
#[pyo3(signature = (out, vehicles = None, cycles = None, strategies = None, settings = None, soc_step = 0.001, experiments = true, trajectories = "gz"))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    out: PathBuf,
    vehicles: Option<Vec<PathBuf>>,
    cycles: Option<Vec<String>>,
    strategies: Option<Vec<String>>,
    settings: Option<&Bound<'_, PyAny>>,
    soc_step: f64,
    experiments: bool,
    trajectories: &str,
) -> PyResult<Py<PyAny>> {
    use emsbench::suite;
    let vehicles = vehicles.unwrap_or_else(|| {
        library::LIBRARY
            .iter()
            .map(|e| PathBuf::from(e.name))
            .collect()
    });
    let req = suite::Request {
        out: out.clone(),
        single: vehicles.len() == 1,
        vehicles,
        cycles: cycles.unwrap_or_else(emsbench::run::default_cycles),
        strategies: strategies.unwrap_or_else(|| {
            emsbench::run::DEFAULT_STRATEGIES
                .iter()
                .map(|s| s.to_string())
                .collect()
        }),
        settings: settings_of(settings)?,
        soc_step,
        temperature_step_k: Some(emsbench::solver::dp::TEMP_STEP_K),
        engine_temp_start_k: None,
        ambient_k: None,
        // As `emsbench run` without --tolerance: each DP's bracket reported.
        tolerance: None,
        max_memory_bytes: emsbench::limits::DEFAULT_MAX_MEMORY_BYTES,
        experiments,
        trajectories: trajectories
            .parse()
            .map_err(|e: String| value_error(format!("trajectories: {e}")))?,
        pareto: false,
        stamp: emsbench::results::utc_stamp(std::time::SystemTime::now()),
        command: vec!["emsbench.run".to_string()],
    };
    let notes = std::sync::Mutex::new(Vec::new());
    let mut counter = Counter {
        total: 0,
        done: Default::default(),
        tty: std::io::IsTerminal::is_terminal(&std::io::stderr()),
        warnings: Default::default(),
    };
    let finished = py.detach(|| {
        let planned = suite::plan(&req, &|n| {
            if let Ok(mut v) = notes.lock() {
                v.push(n);
            }
        })?;
        counter.total = planned.iter().map(suite::Planned::cases).sum();
        let r = suite::execute(&req, planned, &AtomicBool::new(false), &counter);
        if counter.tty {
            eprintln!("\r\x1b[K");
        }
        r
    });
    let mut said = notes.into_inner().unwrap_or_default();
    said.extend(counter.warnings.into_inner().unwrap_or_default());
    for n in said {
        PyErr::warn(
            py,
            &py.get_type::<pyo3::exceptions::PyUserWarning>(),
            &std::ffi::CString::new(n).unwrap_or_default(),
            1,
        )?;
    }
    let finished = finished.map_err(|e| to_py(&e))?;
    if !finished.write_errors.is_empty() {
        return Err(PyOSError::new_err(format!(
            "could not write: {}",
            finished.write_errors.join("; ")
        )));
    }
    let rows: Vec<&emsbench::run::Row> = finished
        .vehicles
        .iter()
        .flat_map(|(_, o, _)| o.cases.iter().map(|c| &c.row))
        .collect();
    let names: Vec<&str> = finished
        .vehicles
        .iter()
        .flat_map(|(p, o, _)| o.cases.iter().map(|_| p.name.as_str()))
        .collect();
    let list = to_python(py, &rows)?;
    let bound = list.bind(py);
    for (i, name) in names.iter().enumerate() {
        bound.get_item(i)?.set_item("vehicle", name)?;
    }
    Ok(list)
}

/// `run`'s progress: a counter of cases on stderr when it is a terminal; the
/// run's warnings kept for Python's `warnings`.
struct Counter {
    total: usize,
    done: std::sync::atomic::AtomicUsize,
    tty: bool,
    warnings: std::sync::Mutex<Vec<String>>,
}

impl emsbench::suite::Progress for Counter {
    fn case(&self, label: &str, case: &emsbench::run::Case) {
        let n = self.done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        if self.tty {
            eprint!(
                "\r\x1b[Kemsbench.run: {n}/{} cases  {label}{} {}",
                self.total, case.row.cycle, case.row.strategy
            );
        }
    }
    fn estimate(&self, _: &str, _: &emsbench::run::EstimatePoint) {}
    fn stage(&self, label: &str, what: &str) {
        if self.tty {
            eprint!("\r\x1b[Kemsbench.run: {label}{what}");
        }
    }
    fn warning(&self, label: &str, text: &str) {
        if let Ok(mut w) = self.warnings.lock() {
            w.push(format!("{label}{text}"));
        }
    }
}

/// The extension module.
#[pymodule]
fn _emsbench(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCycle>()?;
    m.add_class::<PyVehicle>()?;
    m.add_class::<env::EnvCore>()?;
    m.add_class::<vector::VecEnvCore>()?;
    m.add_function(wrap_pyfunction!(cycles, m)?)?;
    m.add_function(wrap_pyfunction!(default_settings, m)?)?;
    m.add_function(wrap_pyfunction!(dp, m)?)?;
    m.add_function(wrap_pyfunction!(pmp, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(export_problem, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(score::score, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
