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
        eprintln!("{}", note_line(&format!("{file}: {note}")));
    }
    Ok(v)
}

/// A note of the library as a terminal line: `note: …`, or `warning: …` when
/// the note is a warning (`FILE: warning: …`, e.g. factors derived for other
/// parameters).
pub fn note_line(n: &str) -> String {
    match n.split_once("warning: ") {
        Some((file, rest)) => format!("warning: {file}{rest}"),
        None => format!("note: {n}"),
    }
}

/// `--cycle NAME|FILE|COMPOSITION`.
pub fn load_cycle(spec: &str) -> Result<DriveCycle> {
    Ok(cycle::resolve(spec)?)
}

/// The cycle `model`'s car drives: the cycle itself, or where it cannot meet
/// the trace its achieved trace ([`Model::follow`]), said on stderr so that
/// every command shows it (`simulate` and `run` also put it in their results).
pub fn follow_cycle(model: &Model, cycle: &DriveCycle) -> Result<DriveCycle> {
    let achieved = model.follow(cycle)?;
    if let Some(line) = achieved.trace_miss_line() {
        eprintln!("{line}");
    }
    Ok(achieved)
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

/// The certified DP's flags, shared by every command that solves the DP.
#[derive(clap::Args, Debug, Clone)]
pub struct ToleranceArgs {
    /// Certify the DP: refine its grid (a finer grid in a band around its
    /// path, repeated) until its path's fuel is within PCT % of its proven
    /// lower bound on the optimum (or within --tolerance-g grams).
    #[arg(long, value_name = "PCT")]
    pub tolerance: Option<f64>,
    /// The tolerance's absolute floor [g], for trips where the optimum burns
    /// little (default 1 g, or the command's own).
    #[arg(long, value_name = "G", requires = "tolerance")]
    pub tolerance_g: Option<f64>,
}

impl ToleranceArgs {
    /// The tolerance asked for, or `default` without `--tolerance`; refused
    /// (with the figure and the way out) when not a valid figure.
    pub fn get(&self, default: Option<solver::Tolerance>) -> Result<Option<solver::Tolerance>> {
        let t = match self.tolerance {
            None => return Ok(default),
            Some(pct) => solver::Tolerance {
                pct,
                g: self
                    .tolerance_g
                    .unwrap_or(default.map_or(1.0, |d: solver::Tolerance| d.g)),
            },
        };
        t.check()
            .map_err(|e| anyhow::anyhow!("--tolerance {}: {e}", t.pct))?;
        Ok(Some(t))
    }
}

/// Warns when a DP path without a tolerance may lie more than 1 % above the
/// optimum (its measured bracket): every gap would inherit that much.
pub fn warn_bracket(sol: &solver::DpSolution) {
    let tolerance = sol.certificate.as_ref().and_then(|c| c.tolerance);
    if let (None, Some(b)) = (tolerance, sol.bracket_pct()) {
        if b > 100.0 * emsbench::limits::GRID_TOLERANCE_WARN && sol.slow_axes.is_empty() {
            eprintln!(
                "warning: the DP's path at --soc-step {} may lie up to {b:.1} % above the optimum \
                 (its bracket: fuel against the proven lower bound); `--tolerance 0.3` refines it \
                 to 0.3 %",
                sol.soc_step
            );
        } else if b > 100.0 * emsbench::limits::GRID_TOLERANCE_WARN {
            // The n-state DP: the bound is the warm engine's, so a cold
            // start's bracket holds the cold start's own cost, which no grid
            // refines away.
            eprintln!(
                "note: the bracket is {b:.1} %: the lower bound is the warm engine's (it holds, a \
                 cold engine only burns more), so the bracket includes what the cold start costs; \
                 its convergence in the grid is `--temp-step` and `--soc-step` \
                 (docs/multistate-dp.md)"
            );
        }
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
