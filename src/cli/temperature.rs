//! The engine-temperature flags of the commands that solve the DP on a car
//! with an `[engine.thermal]` model (`dp`, `run`): the start and ambient
//! temperatures (problem settings: they edit the car's thermal model, so the
//! DP and every strategy's simulation start from the same state) and the DP's
//! temperature grid.

use std::path::Path;

use anyhow::Result;

use emsbench::model::Model;
use emsbench::solver::Problem;
use emsbench::vehicle::thermal::EngineThermal;

/// Temperatures a thermal model takes \[K\]: from a polar winter to far
/// above any coolant.
const TEMP_RANGE_K: std::ops::RangeInclusive<f64> = 150.0..=1000.0;
/// The coarsest temperature grid the DP takes \[K\].
const TEMP_STEP_MAX_K: f64 = 50.0;

/// The engine-temperature flags.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct TemperatureArgs {
    /// Engine temperature at the start [K], for a car with an [engine.thermal]
    /// model (default: the file's `temp_start_k`, a cold start; 363 is a hot
    /// one). Every strategy and the DP start from it.
    #[arg(long, value_name = "K")]
    pub engine_temp_start: Option<f64>,
    /// Ambient temperature [K] of the thermal model (default: the file's
    /// `ambient_k`).
    #[arg(long, value_name = "K")]
    pub ambient: Option<f64>,
    /// Spacing of the DP's engine-temperature grid [K] (default 2): the
    /// temperature is a DP state beside SoC and the engine's on/off.
    #[arg(long, value_name = "K")]
    pub temp_step: Option<f64>,
    /// Solve the one-state DP instead: it optimises the warm engine's map and
    /// replays its path through the temperature (the suite's reference before
    /// the temperature was a state; for comparison).
    #[arg(long, conflicts_with = "temp_step")]
    pub no_temperature_state: bool,
}

impl TemperatureArgs {
    /// Applies the start and ambient temperatures to `model`'s thermal model,
    /// refused (naming the flag) for a car without one or a figure out of
    /// range.
    pub fn apply(&self, model: &mut Model) -> Result<()> {
        let name = model.vehicle.config.name.clone();
        self.set(model.vehicle.engine.thermal.as_mut(), || {
            format!("a vehicle with an [engine.thermal] model; `{name}` has none (its engine is warm throughout)")
        })
    }

    /// Applies them to an exported problem's thermal model (`dp --problem`),
    /// refused for a problem without one.
    pub fn apply_to_problem(&self, problem: &mut Problem, file: &Path) -> Result<()> {
        self.set(problem.engine_thermal.as_mut(), || {
            format!(
                "a problem with a `thermal` model; {} has none (exported from a car without \
                 [engine.thermal])",
                file.display()
            )
        })
    }

    /// Sets the start and ambient on `thermal`; `needs` says what a flag
    /// needs where there is no thermal model.
    fn set(&self, thermal: Option<&mut EngineThermal>, needs: impl Fn() -> String) -> Result<()> {
        self.check()?;
        let Some(th) = thermal else {
            for (flag, value) in [
                ("--engine-temp-start", self.engine_temp_start),
                ("--ambient", self.ambient),
            ] {
                anyhow::ensure!(value.is_none(), "{flag} needs {}", needs());
            }
            return Ok(());
        };
        if let Some(t) = self.engine_temp_start {
            th.temp_start_k = t;
        }
        if let Some(t) = self.ambient {
            th.ambient_k = t;
        }
        Ok(())
    }

    /// The start and ambient temperatures in range, or which flag is not.
    pub fn check(&self) -> Result<()> {
        for (flag, value) in [
            ("--engine-temp-start", self.engine_temp_start),
            ("--ambient", self.ambient),
        ] {
            let Some(t) = value else { continue };
            anyhow::ensure!(
                t.is_finite() && TEMP_RANGE_K.contains(&t),
                "{flag} is a temperature in kelvin between {} and {}, got {t}",
                TEMP_RANGE_K.start(),
                TEMP_RANGE_K.end()
            );
        }
        Ok(())
    }

    /// The DP's temperature spacing (`None`: the one-state DP), refused when
    /// not a spacing.
    pub fn step_k(&self) -> Result<Option<f64>> {
        if self.no_temperature_state {
            return Ok(None);
        }
        let step = self.temp_step.unwrap_or(emsbench::solver::dp::TEMP_STEP_K);
        anyhow::ensure!(
            step.is_finite() && step > 0.0 && step <= TEMP_STEP_MAX_K,
            "--temp-step is the DP's temperature spacing in kelvin, > 0 and at most \
             {TEMP_STEP_MAX_K}, got {step}"
        );
        Ok(Some(step))
    }
}
