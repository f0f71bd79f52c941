//! What several commands share: the loaders of `--vehicle`, `--cycle` and
//! `--settings`, the checks of `--soc-step`, `--max-memory` and the battery
//! weights, and writing a result file.

use std::path::Path;

use anyhow::{Context, Result};

use emsbench::analysis;
use emsbench::cycle::{self, DriveCycle};
use emsbench::io::write_atomic;
use emsbench::model::Model;
use emsbench::solver;
use emsbench::strategy::StrategySettings;
use emsbench::vehicle::{library, BatteryWeights, Vehicle};

/// The vehicle of `--vehicle` as its file gives it (factors only if it has a
/// `[factors]` section); the built-in car without it.
pub fn load_vehicle_file(path: Option<&Path>) -> Result<Vehicle> {
    Ok(match path {
        None => Vehicle::builtin(),
        Some(p) => library::resolve(p)?,
    })
}

/// The vehicle of `--vehicle` (a file, or a library name; the built-in car
/// without it), with its equivalence factors: a file without a `[factors]`
/// section gets them from its own sweep on NEDC, and the user is told.
pub fn load_vehicle(path: Option<&Path>) -> Result<Vehicle> {
    let (v, note) = analysis::complete_factors(load_vehicle_file(path)?)?;
    if let Some(note) = note {
        let file = path.map_or("the vehicle".to_string(), |p| p.display().to_string());
        eprintln!("note: {file}: {note}");
    }
    Ok(v)
}

/// `--cycle NAME|FILE|COMPOSITION`.
pub fn load_cycle(spec: &str) -> Result<DriveCycle> {
    Ok(cycle::resolve(spec)?)
}

/// `--settings FILE`, or the default strategy settings.
pub fn load_settings(path: Option<&Path>) -> Result<StrategySettings> {
    Ok(match path {
        Some(p) => {
            let text = emsbench::io::read_text(p, emsbench::limits::MAX_TEXT_INPUT_BYTES)
                .with_context(|| format!("cannot read {}", p.display()))?;
            StrategySettings::from_toml(&text, &p.display().to_string())
                .map_err(anyhow::Error::msg)?
        }
        None => StrategySettings::default(),
    })
}

/// `--soc-step` against the vehicle's SoC window (the one range every command
/// shares, [`emsbench::limits::check_soc_step`]).
pub fn check_soc_step(model: &Model, step: f64) -> Result<()> {
    let b = &model.vehicle.config.battery;
    emsbench::limits::check_soc_step("--soc-step", step, b.soc_min, b.soc_max)?;
    Ok(())
}

/// `--max-memory GB` in bytes, or the default.
pub fn max_memory(gb: Option<f64>) -> Result<u64> {
    Ok(match gb {
        Some(gb) => emsbench::limits::max_memory_bytes(gb)?,
        None => emsbench::limits::DEFAULT_MAX_MEMORY_BYTES,
    })
}

/// Warns when the DP's grid tolerance at `soc_step` exceeds 1 %: its optimum may
/// then lie that far above the true one, and every gap inherits the error.
pub fn warn_grid_tolerance(soc_step: f64) {
    let tol = solver::grid_tolerance(soc_step);
    if tol > emsbench::limits::GRID_TOLERANCE_WARN {
        eprintln!(
            "warning: at --soc-step {soc_step} the DP's grid tolerance is {:.1} % (the optimum on \
             this grid may lie that far above the true one); 0.001 (0.1 % SoC, tolerance 0.5 %) \
             is the default",
            100.0 * tol
        );
    }
}

/// `--loss-weight` and `--wear-weight` as checked weights.
pub fn battery_weights(loss: f64, wear: f64) -> Result<BatteryWeights> {
    let w = BatteryWeights {
        loss_g_per_kj: loss,
        wear_g_per_ah: wear,
    };
    w.check("--loss-weight / --wear-weight")
        .map_err(anyhow::Error::msg)?;
    Ok(w)
}

/// Writes `bytes` to `path` atomically, naming the file in the error.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, bytes).with_context(|| format!("cannot write {}", path.display()))
}

/// Writes `value` as pretty JSON to `path` atomically.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    write_file(path, serde_json::to_string_pretty(value)?.as_bytes())
}

/// Formats an optional figure with `p` decimals, `—` where there is none.
pub fn opt(x: Option<f64>, p: usize) -> String {
    x.map_or("—".to_string(), |v| format!("{v:.p$}"))
}
