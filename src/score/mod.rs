//! `emsbench score`: a controller scored on a held-out test set against the
//! certified optimum, as the E-COSM'12 PHEV benchmark kept its test cycles
//! from the entrants (Sciarretta et al., Control Eng. Practice 29, 2014).
//!
//! The test set is drawn from a seed the scorer picks: the standard cycles the
//! controller did not name as training, and cycles generated for the occasion
//! ([`crate::cycle::synth`]) like pairs of standard cycles drawn from the same
//! seed. Every cycle is a case of an ordinary benchmark run
//! ([`crate::run::run`]: the DP with its lower bound, the controller on the
//! same candidate tables, gaps and the bracket computed once there), and the
//! headline is the suite's ([`crate::report::score`]). A controller that
//! fails on a cycle (crashes, hangs, answers garbage: [`crate::strategy::External`])
//! fails that case with its reason; the others go on.
//!
//! The files: `testset.rs` (the draw), `card.rs` (the score card and its
//! Markdown); this one runs it.

mod card;
mod testset;

use std::sync::atomic::AtomicBool;

pub use card::{CycleScore, Overall, ScoreCard};
pub use testset::{draw, TestCycle, TestSetSpec};

use crate::model::Model;
use crate::run::{Registry, RunSpec};
use crate::strategy::{self, External, ExternalSettings, StrategySettings};

/// The controller scored.
#[derive(Debug, Clone, PartialEq)]
pub enum Controller {
    /// A strategy of the registry by name (`ecms-const` with its factor).
    Strategy {
        /// Its name.
        name: String,
        /// The factor of `ecms-const`.
        s_const: Option<f64>,
    },
    /// A process speaking docs/score-protocol.md.
    External(ExternalSettings),
}

/// The name an external controller's rows carry.
pub const EXTERNAL_NAME: &str = "external";

impl Controller {
    /// The name in the card.
    pub fn name(&self) -> &str {
        match self {
            Controller::Strategy { name, .. } => name,
            Controller::External(_) => EXTERNAL_NAME,
        }
    }
}

/// What a score runs.
#[derive(Debug, Clone)]
pub struct ScoreSpec {
    /// The test set.
    pub test_set: TestSetSpec,
    /// The controller.
    pub controller: Controller,
    /// The DP's SoC step (of its first pass).
    pub soc_step: f64,
    /// The DP's engine-temperature spacing \[K\] on a car with an engine
    /// thermal model (`None`: the one-state DP).
    pub temperature_step_k: Option<f64>,
    /// The tolerance the DP is certified to (`None`: its uniform grid's bracket).
    pub tolerance: Option<crate::solver::Tolerance>,
    /// Largest allocation of one DP solve \[bytes\].
    pub max_memory_bytes: u64,
    /// The strategies' settings.
    pub settings: StrategySettings,
}

/// Why a score did not run (each cycle's own failures are in the card).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScoreError {
    /// The controller is not one the registry knows, or cannot be built.
    #[error(transparent)]
    Strategy(#[from] crate::error::StrategyError),
    /// The test set cannot be drawn (a training name that is no cycle, a
    /// generator error).
    #[error(transparent)]
    Cycle(#[from] crate::error::CycleError),
    /// The test set's cycle files cannot be written.
    #[error("cannot write the test cycle {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

/// Scores the controller on the test set. The generated cycles are written
/// to `cycles_dir` (CSV, so the test set can be rerun and inspected) and run
/// from there; `on_case` is called as each case finishes.
pub fn score(
    model: &Model,
    spec: &ScoreSpec,
    cycles_dir: &std::path::Path,
    stop: &AtomicBool,
    on_case: &(dyn Fn(&crate::run::Case) + Sync),
) -> Result<ScoreCard, ScoreError> {
    score_with(model, spec, Registry::builtin(), cycles_dir, stop, on_case)
}

/// [`score`] with the strategies of `registry`: a [`Controller::Strategy`]
/// may name one registered there by user code (the Python package registers
/// a Python policy so, and the whole score runs as for a Rust strategy).
pub fn score_with(
    model: &Model,
    spec: &ScoreSpec,
    mut registry: Registry,
    cycles_dir: &std::path::Path,
    stop: &AtomicBool,
    on_case: &(dyn Fn(&crate::run::Case) + Sync),
) -> Result<ScoreCard, ScoreError> {
    let test = draw(&spec.test_set)?;
    let name = spec.controller.name().to_string();
    match &spec.controller {
        Controller::Strategy { name, s_const } => {
            if name == "ecms-const" {
                let s = *s_const;
                strategy::build(name, &spec.settings, s)?;
                registry.register("ecms-const", move |st| strategy::build("ecms-const", st, s))?;
            }
            registry.check(std::slice::from_ref(name))?;
            if !matches!(registry.get(name), Some(crate::run::Method::Causal(_))) {
                return Err(crate::error::StrategyError::Unknown {
                    name: name.clone(),
                    available: "a causal strategy (the DP is the reference)".into(),
                }
                .into());
            }
        }
        Controller::External(settings) => {
            let settings = settings.clone();
            registry.register(EXTERNAL_NAME, move |_| {
                Ok(Box::new(External::new(EXTERNAL_NAME, settings.clone()))
                    as Box<dyn crate::sim::Strategy>)
            })?;
        }
    }
    std::fs::create_dir_all(cycles_dir).map_err(|source| ScoreError::Io {
        path: cycles_dir.to_path_buf(),
        source,
    })?;
    let mut specs = Vec::with_capacity(test.len());
    for t in &test {
        match &t.generated {
            None => specs.push(t.name.clone()),
            Some(_) => {
                let path = cycles_dir.join(format!("{}.csv", t.name));
                crate::io::write_atomic(&path, t.csv().as_bytes()).map_err(|source| {
                    ScoreError::Io {
                        path: path.clone(),
                        source,
                    }
                })?;
                specs.push(path.display().to_string());
            }
        }
    }
    let run_spec = RunSpec {
        cycles: specs,
        strategies: vec!["dp".into(), name.clone()],
        soc_step: spec.soc_step,
        temperature_step_k: spec.temperature_step_k,
        tolerance: spec.tolerance,
        settings: spec.settings.clone(),
        estimate_errors_pct: Vec::new(),
        convex: false,
        max_memory_bytes: spec.max_memory_bytes,
        registry,
        sweep: None,
        pareto: Vec::new(),
    };
    let out = crate::run::run(model, &run_spec, stop, on_case, &|_| {});
    Ok(ScoreCard::new(model, spec, &test, &out.cases))
}
