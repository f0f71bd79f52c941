//! A whole benchmark run over several vehicles — `emsbench run` and Python's
//! `emsbench.run()`: every vehicle and cycle resolved and every DP's memory
//! estimated before the first solve, then each vehicle's cases, files and
//! report, then the joint summary and report. Front ends supply the progress
//! display and the stop flag, and print what [`Finished`] holds.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::model::Model;
use crate::report::{self, Report};
use crate::results::{self, RunMeta, TrajectoryFormat};
use crate::run::{Case, EstimatePoint, Registry, RunOutput, RunSpec};
use crate::solver::{self, DpSettings};
use crate::strategy::StrategySettings;

/// An error of a suite run, with what it was doing.
#[derive(Debug, thiserror::Error)]
// The source is the error's cause, printed after it by `{:#}` (anyhow's
// chain): not repeated in its own message, or the reason would show twice.
#[error("{what}")]
pub struct SuiteError {
    /// What failed (`--vehicles: \`x\``, …).
    pub what: String,
    /// Why.
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync>,
}

fn context<E: std::error::Error + Send + Sync + 'static>(
    what: impl Into<String>,
) -> impl FnOnce(E) -> SuiteError {
    let what = what.into();
    move |e| SuiteError {
        what,
        source: Box::new(e),
    }
}

fn refuse(what: &str, why: String) -> SuiteError {
    SuiteError {
        what: what.to_string(),
        source: why.into(),
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct Request {
    /// Output directory; must not hold a run already.
    pub out: PathBuf,
    /// Vehicles (library names or files).
    pub vehicles: Vec<PathBuf>,
    /// One vehicle's layout (its files at the top of `out`) instead of a folder
    /// per vehicle and a joint report.
    pub single: bool,
    /// Cycles.
    pub cycles: Vec<String>,
    /// Strategies.
    pub strategies: Vec<String>,
    /// Strategy settings.
    pub settings: StrategySettings,
    /// DP grid spacing.
    pub soc_step: f64,
    /// The DP's engine-temperature spacing \[K\] on a car with an engine
    /// thermal model (`None`: the one-state DP).
    pub temperature_step_k: Option<f64>,
    /// The engine's start temperature \[K\] on every car with a thermal model
    /// (`None`: each file's).
    pub engine_temp_start_k: Option<f64>,
    /// The ambient temperature \[K\] of every car with a thermal model.
    pub ambient_k: Option<f64>,
    /// The tolerance every DP is certified to.
    pub tolerance: Option<crate::solver::Tolerance>,
    /// Largest allocation of one DP solve \[bytes\].
    pub max_memory_bytes: u64,
    /// The trip-distance study, the sweep and the convex cross-check.
    pub experiments: bool,
    /// How trajectories are stored.
    pub trajectories: TrajectoryFormat,
    /// The fuel-against-battery-loss front on every cycle beyond the electric
    /// range (a DP per weight: opt-in).
    pub pareto: bool,
    /// The run's start time, UTC (`results::utc_stamp`).
    pub stamp: String,
    /// The command that started it (recorded in run.json).
    pub command: Vec<String>,
}

/// One vehicle of a run, ready to go.
#[derive(Debug)]
pub struct Planned {
    /// Its folder name (library name or file stem).
    pub name: String,
    /// The model.
    pub model: Model,
    /// Its cases.
    pub spec: RunSpec,
    /// Where its results go.
    pub dir: PathBuf,
    /// What the run changed for it, said in the report.
    pub notes: Vec<String>,
    /// The start temperature \[K\] of the cold-start experiment's hot runs
    /// (a car with an engine thermal model, experiments asked for).
    pub hot_start_k: Option<f64>,
}

impl Planned {
    /// The cases its run will report, the cold-start experiment's included
    /// (a progress bar's total).
    pub fn cases(&self) -> usize {
        let once = self.spec.cycles.len() * self.spec.strategies.len();
        once * (1 + usize::from(self.hot_start_k.is_some()))
    }
}

/// Resolves and checks everything before the first solve: a typo is one
/// message, not one failure per case. `note` receives what a front end should
/// tell (factors derived for a file without them).
pub fn plan(req: &Request, note: &dyn Fn(String)) -> Result<Vec<Planned>, SuiteError> {
    // Each cycle's files are named by its spec's stem: two specs must not share one.
    for (i, c) in req.cycles.iter().enumerate() {
        let stem = report::file_stem(c);
        if let Some(other) = req.cycles[..i]
            .iter()
            .find(|o| report::file_stem(o) == stem)
        {
            return Err(refuse("--cycles", format!(
                "lists `{other}` and `{c}`, whose output files would share the name `{stem}`; list each cycle once (rename one file if two differ only in punctuation)"
            )));
        }
    }
    let registry = Registry::builtin();
    registry
        .check(&req.strategies)
        .map_err(context("--strategies"))?;
    let dp_settings = DpSettings {
        soc_step: req.soc_step,
        max_memory_bytes: req.max_memory_bytes,
        ..DpSettings::default()
    };
    let mut planned: Vec<Planned> = Vec::new();
    for arg in &req.vehicles {
        let what = format!("--vehicles: `{}`", arg.display());
        let vehicle = crate::vehicle::library::resolve(arg).map_err(context(what.clone()))?;
        let (vehicle, derived) =
            crate::analysis::complete_factors(vehicle).map_err(context(what.clone()))?;
        if let Some(n) = derived {
            note(format!("{}: {n}", arg.display()));
        }
        let mut model = Model::new(vehicle);
        // The start and ambient temperatures are the problem's: they edit the
        // thermal model, so the DP and every strategy start from them.
        match model.vehicle.engine.thermal.as_mut() {
            Some(th) => {
                if let Some(t) = req.engine_temp_start_k {
                    th.temp_start_k = t;
                }
                if let Some(t) = req.ambient_k {
                    th.ambient_k = t;
                }
            }
            None if req.engine_temp_start_k.is_some() || req.ambient_k.is_some() => note(format!(
                "{}: no engine thermal model, so --engine-temp-start and --ambient do not apply \
                 (its engine is warm throughout)",
                arg.display()
            )),
            None => {}
        }
        let b = &model.vehicle.config.battery;
        crate::limits::check_soc_step("--soc-step", req.soc_step, b.soc_min, b.soc_max)
            .map_err(context(what.clone()))?;
        let name = report::file_stem(
            &arg.file_stem()
                .map_or_else(|| arg.to_string_lossy(), |s| s.to_string_lossy()),
        );
        if planned.iter().any(|p| p.name == name) {
            return Err(refuse(
                "--vehicles",
                format!("lists `{name}` twice (or two files of that name)"),
            ));
        }
        for c in &req.cycles {
            let cycle = crate::cycle::resolve(c).map_err(context(format!("--cycles: `{c}`")))?;
            solver::dp::check_memory_for(c, cycle.steps(), b.soc_max - b.soc_min, &dp_settings)
                .map_err(context(format!("--cycles: `{c}`")))?;
        }
        let sustaining = b.soc_final >= b.soc_init;
        let mut notes = Vec::new();
        let mut own = req.strategies.clone();
        if sustaining
            && own.iter().any(|s| s == "ecms-blended")
            && own.iter().any(|s| s == "ecms-cdcs")
        {
            own.retain(|s| s != "ecms-blended");
            notes.push(
                "A charge-sustaining problem (SoC_final = SoC_init): ecms-blended's reference \
                 is SoC_final throughout, so it and ecms-cdcs are the same charge-sustaining \
                 ECMS; it is run once, as ecms-cdcs."
                    .to_string(),
            );
        }
        if sustaining {
            notes.push(
                "The trip-distance study (a blended plug-in's estimate) and the \
                 equivalence-factor sweep do not apply: a small hybrid battery fills or \
                 empties on NEDC under most constant s, so this car's factors are the DP's \
                 mean s on NEDC."
                    .to_string(),
            );
        }
        let spec = RunSpec {
            cycles: req.cycles.clone(),
            strategies: own,
            soc_step: req.soc_step,
            temperature_step_k: req.temperature_step_k,
            tolerance: req.tolerance,
            settings: req.settings.clone(),
            max_memory_bytes: req.max_memory_bytes,
            registry: registry.clone(),
            // A charge-sustaining car's factors come from the DP (its small
            // battery fills or empties under most constant s): no sweep.
            sweep: (req.experiments && !sustaining).then(|| "nedc".to_string()),
            pareto: if req.pareto {
                crate::analysis::Objective::Loss.default_weights()
            } else {
                Vec::new()
            },
            convex: req.experiments,
            estimate_errors_pct: if !req.experiments || sustaining {
                Vec::new()
            } else {
                crate::run::default_estimate_errors_pct()
            },
        };
        let dir = if req.single {
            req.out.clone()
        } else {
            req.out.join(&name)
        };
        let hot_start_k = req
            .experiments
            .then(|| crate::run::hot_start_for(&model))
            .flatten();
        planned.push(Planned {
            hot_start_k,
            name,
            model,
            spec,
            dir,
            notes,
        });
    }
    if !req.single && (req.out.join("run.json").exists() || req.out.join("summary.json").exists()) {
        return Err(SuiteError {
            what: "--out".into(),
            source: Box::new(results::ResultsError::Occupied {
                dir: req.out.clone(),
            }),
        });
    }
    for p in &planned {
        results::prepare_dir(&p.dir).map_err(context("--out"))?;
    }
    Ok(planned)
}

/// What a front end shows while a suite runs.
pub trait Progress: Sync {
    /// A case finished (`label`: the vehicle's prefix, empty for one vehicle).
    fn case(&self, label: &str, case: &Case);
    /// A point of the trip-distance study started.
    fn estimate(&self, label: &str, point: &EstimatePoint);
    /// A stage of the run (`summary, report and charts`).
    fn stage(&self, label: &str, what: &str);
    /// A warning of a vehicle's run.
    fn warning(&self, label: &str, text: &str);
}

/// A finished suite run.
#[derive(Debug)]
pub struct Finished {
    /// Each planned vehicle with its output and report.
    pub vehicles: Vec<(Planned, RunOutput, Report)>,
    /// Files that could not be written (trajectories, charts).
    pub write_errors: Vec<String>,
    /// Whether `stop` was raised.
    pub interrupted: bool,
}

impl Finished {
    /// The vehicles as the joint report takes them.
    pub fn suite_vehicles(&self) -> Vec<report::suite::SuiteVehicle<'_>> {
        self.vehicles
            .iter()
            .map(|(p, o, r)| report::suite::SuiteVehicle {
                name: &p.name,
                model: &p.model,
                output: o,
                report: r,
                notes: &p.notes,
            })
            .collect()
    }
}

/// Runs the planned vehicles one after another (cycles in parallel), writes
/// each one's files and report and, for several, the joint summary and report.
/// `stop` stops starting new cases (the finished ones are written).
pub fn execute(
    req: &Request,
    planned: Vec<Planned>,
    stop: &AtomicBool,
    progress: &dyn Progress,
) -> Result<Finished, SuiteError> {
    let started = std::time::Instant::now();
    let write_errors = std::sync::Mutex::new(Vec::<String>::new());
    let run_id = req
        .out
        .file_name()
        .map_or_else(|| req.stamp.clone(), |n| n.to_string_lossy().into_owned());
    let mut vehicles = Vec::new();
    for p in planned {
        let vehicle_started = std::time::Instant::now();
        let label = if req.single {
            String::new()
        } else {
            format!("{}: ", p.name)
        };
        let output = crate::run::run(
            &p.model,
            &p.spec,
            stop,
            &|case| {
                progress.case(&label, case);
                if let Err(e) = results::write_trajectory_as(&p.dir, case, req.trajectories) {
                    if let Ok(mut w) = write_errors.lock() {
                        w.push(e.to_string());
                    }
                }
            },
            &|e| progress.estimate(&label, e),
        );
        let mut output = output;
        if let (Some(k), false) = (p.hot_start_k, stop.load(Ordering::SeqCst)) {
            progress.stage(
                &label,
                &format!("the cold-start experiment: every case from {k} K"),
            );
            // Not written as trajectories: the run's files are the cold start's.
            output.hot =
                crate::run::hot_cases(&p.model, &p.spec, k, stop, &|c| progress.case(&label, c));
            output.hot_start_k = Some(k);
        }
        for w in &output.warnings {
            progress.warning(&label, w);
        }
        progress.stage(&label, "summary, report and charts");
        let meta = RunMeta {
            run_id: if req.single {
                run_id.clone()
            } else {
                format!("{run_id}/{}", p.name)
            },
            started_utc: req.stamp.clone(),
            command: req.command.clone(),
            cases_wall_s: vehicle_started.elapsed().as_secs_f64(),
            wall_s: vehicle_started.elapsed().as_secs_f64(),
            interrupted: stop.load(Ordering::SeqCst),
            experiments: req.experiments,
        };
        let report = results::write_results(&p.dir, &p.model, &p.spec, &output, &meta)
            .map_err(context(format!("writing {}", p.dir.display())))?;
        vehicles.push((p, output, report));
    }
    let finished = Finished {
        vehicles,
        write_errors: Vec::new(),
        interrupted: stop.load(Ordering::SeqCst),
    };
    if !req.single {
        let meta = RunMeta {
            run_id: run_id.clone(),
            started_utc: req.stamp.clone(),
            command: req.command.clone(),
            cases_wall_s: started.elapsed().as_secs_f64(),
            wall_s: started.elapsed().as_secs_f64(),
            interrupted: stop.load(Ordering::SeqCst),
            experiments: req.experiments,
        };
        let tagged: Vec<(&str, &RunOutput)> = finished
            .vehicles
            .iter()
            .map(|(p, o, _)| (p.name.as_str(), o))
            .collect();
        results::write_suite_summary(&req.out, &tagged, &meta)
            .map_err(context(format!("writing {}", req.out.display())))?;
        report::suite::write(
            &req.out,
            // The output directory's name, quoted: `--out run` reads "— `run`",
            // not "run run".
            &format!("`{run_id}`"),
            &finished.suite_vehicles(),
        )
        .map_err(context(format!(
            "writing {}",
            req.out.join("report.md").display()
        )))?;
    }
    let mut errors = write_errors.into_inner().unwrap_or_default();
    for (_, _, r) in &finished.vehicles {
        errors.extend(r.failed_charts.iter().cloned());
    }
    Ok(Finished {
        write_errors: errors,
        ..finished
    })
}

/// The default output directory of a run started at `stamp`: `results/<run-id>`.
pub fn default_out(stamp: &str) -> PathBuf {
    results::new_run_dir(Path::new("results"), stamp)
}
