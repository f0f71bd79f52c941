//! `emsbench score`: a controller on a held-out test set against the optimum.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Result;

use super::common::*;
use super::exit::Exit2;
use super::progress;
use super::temperature::TemperatureArgs;
use emsbench::model::Model;
use emsbench::score::{self, Controller, ScoreSpec, TestSetSpec};
use emsbench::strategy::ExternalSettings;

/// Score a controller on cycles it has never seen, against the certified optimum.
///
/// The test set is drawn from --seed: the standard cycles not named in --train
/// and --generated cycles made for the occasion (`cycles generate`, each like two
/// standard cycles drawn from the seed). On each the DP (with its proven lower
/// bound) and the controller run on the same model; the score card (report.md
/// and score.json in --out, the generated cycles in --out/cycles/) gives per
/// cycle and overall the gap to the optimum with its bracket, corrected fuel,
/// final SoC and constraint violations.
///
/// The controller: a strategy by name (--strategy), or a process in any
/// language (--controller-cmd) speaking JSON lines over stdin/stdout
/// (docs/score-protocol.md; examples/ecms_controller.py). A controller that
/// crashes, hangs beyond --step-timeout, or answers what is not a feasible
/// candidate fails that cycle with the reason; the others go on, and the exit
/// status is 2.
#[derive(clap::Args)]
pub struct Args {
    /// A strategy of the registry: ecms-blended, ecms-cdcs, aecms,
    /// ecms-battery, rule-cdcs, ecms-const (with --s).
    #[arg(
        long,
        required_unless_present = "controller_cmd",
        conflicts_with = "controller_cmd"
    )]
    strategy: Option<String>,
    /// The factor of `--strategy ecms-const`.
    #[arg(long, requires = "strategy")]
    s: Option<f64>,
    /// An external controller's command line (run by `sh -c`), e.g.
    /// 'python3 examples/ecms_controller.py --s 2.6'.
    #[arg(long, value_name = "CMD")]
    controller_cmd: Option<String>,
    /// Longest wait for one answer of the external controller [s] (the first
    /// includes its start).
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    step_timeout: f64,
    /// The test set's seed (the scorer's pick).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Standard cycles the controller was trained or tuned on, comma-separated:
    /// left out of the test set.
    #[arg(long, value_delimiter = ',', value_name = "CYCLES")]
    train: Vec<String>,
    /// Generated cycles in the test set.
    #[arg(long, default_value_t = 3)]
    generated: usize,
    /// Each generated cycle's duration before its final stop [min].
    #[arg(long, default_value_t = 20.0)]
    minutes: f64,
    /// Only generated cycles (no standard ones).
    #[arg(long)]
    generated_only: bool,
    /// Start SoC of every cycle (default: the vehicle's, 0.90 for the
    /// built-in car, where short cycles stay inside the electric range and
    /// score in grams; 0.25 scores charge-sustaining driving).
    #[arg(long)]
    soc_init: Option<f64>,
    /// Vehicle: a file or a library name (`emsbench vehicles`).
    #[arg(long, value_name = "FILE|NAME")]
    vehicle: Option<PathBuf>,
    /// The DP's SoC grid spacing.
    #[arg(long, default_value_t = 0.001)]
    soc_step: f64,
    #[command(flatten)]
    tolerance: ToleranceArgs,
    #[command(flatten)]
    temperature: TemperatureArgs,
    /// Largest allocation of one DP solve [GB].
    #[arg(long, value_name = "GB")]
    max_memory: Option<f64>,
    /// Strategy settings (TOML, as `emsbench settings` prints).
    #[arg(long, value_name = "FILE")]
    settings: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "score")]
    out: PathBuf,
}

/// Runs `emsbench score`.
pub fn exec(a: &Args) -> Result<()> {
    let mut vehicle = load_vehicle(a.vehicle.as_deref())?;
    if let Some(soc) = a.soc_init {
        let b = &vehicle.config.battery;
        emsbench::limits::check_soc("--soc-init", soc, b.soc_min, b.soc_max)?;
        vehicle.config.battery.soc_init = soc;
    }
    let mut model = Model::new(vehicle);
    a.temperature.apply(&mut model)?;
    check_soc_step(&model, a.soc_step)?;
    anyhow::ensure!(
        a.step_timeout.is_finite() && a.step_timeout > 0.0 && a.step_timeout <= 3600.0,
        "--step-timeout {}: give seconds above 0 and at most 3600",
        a.step_timeout
    );
    let controller = match (&a.strategy, &a.controller_cmd) {
        (Some(name), _) => Controller::Strategy {
            name: name.clone(),
            s_const: a.s,
        },
        (None, Some(cmd)) => Controller::External(ExternalSettings {
            command: cmd.clone(),
            step_timeout: Duration::from_secs_f64(a.step_timeout),
        }),
        (None, None) => anyhow::bail!("give --strategy NAME or --controller-cmd CMD"),
    };
    let spec = ScoreSpec {
        test_set: TestSetSpec {
            seed: a.seed,
            train: a.train.clone(),
            generated: a.generated,
            minutes: a.minutes,
            standard: !a.generated_only,
        },
        controller,
        soc_step: a.soc_step,
        temperature_step_k: a.temperature.step_k()?,
        tolerance: a.tolerance.get(None)?,
        max_memory_bytes: max_memory(a.max_memory)?,
        settings: load_settings(a.settings.as_deref())?,
    };
    let stop = progress::stop_on_ctrl_c("interrupted: finishing the running cycles");
    // The draw is cheap and deterministic: drawn here for the bar's length.
    let cases = 2 * score::draw(&spec.test_set)?.len();
    let bar = progress::bar(cases, "{msg} [{bar:40}] {pos}/{len} cases ({elapsed})");
    bar.set_message("score");
    let card = score::score(&model, &spec, &a.out.join("cycles"), &stop, &|c| {
        bar.inc(1);
        bar.set_message(format!("{} {}", c.row.strategy, c.row.status));
    })?;
    bar.finish_and_clear();
    write_json(&a.out.join("score.json"), &card)?;
    let md = card.markdown();
    write_file(&a.out.join("report.md"), md.as_bytes())?;
    let o = &card.overall;
    println!(
        "{}: gap to the optimum {} over {} cycle(s) scored in % (bracket {} … {} %); {:+.1} g on the \
         cycles inside the electric range; finished {}/{}; violations {}",
        card.controller,
        emsbench::report::score::cell(&o.score),
        o.score.cycles,
        opt(o.score.total_pct, 2),
        opt(o.total_max_pct, 2),
        o.gap_g_unscored,
        o.ok,
        o.cycles,
        o.violations
    );
    println!(
        "wrote {} and {}",
        a.out.join("report.md").display(),
        a.out.join("score.json").display()
    );
    if !o.failed.is_empty() {
        return Err(Exit2(format!(
            "the controller failed on {} of {} cycles ({}): see report.md",
            o.failed.len(),
            o.cycles,
            o.failed.join(", ")
        ))
        .into());
    }
    Ok(())
}
