//! The command line, one file per command (cargo's `commands/` is the model):
//! each holds its command's arguments (a clap `Args` struct whose doc comment
//! is the command's help) and its `exec`, which turns them into the library's
//! settings, calls the library and prints. The shared pieces: the loaders and
//! checks of the flags several commands take ([`common`]), progress bars and
//! Ctrl-C ([`progress`]), and the exit statuses ([`exit`]).

pub mod bench_history;
pub mod common;
pub mod convex;
pub mod cycles;
pub mod cycles_generate;
pub mod cycles_validate;
pub mod dp;
pub mod exit;
pub mod export;
pub mod pareto;
pub mod pmp;
pub mod progress;
pub mod run;
pub mod scaling;
pub mod score;
pub mod settings;
pub mod simulate;
pub mod study;
pub mod sweep;
pub mod temperature;
pub mod vehicle;
pub mod vehicles;

use clap::Subcommand;

/// Every command, in the order of `emsbench --help`.
#[derive(Subcommand)]
pub enum Command {
    Run(run::Args),
    Score(score::Args),
    Cycles(cycles::Args),
    Vehicle(vehicle::Args),
    Vehicles(vehicles::Args),
    Settings(settings::Args),
    Simulate(simulate::Args),
    Dp(dp::Args),
    Pmp(pmp::Args),
    Convex(convex::Args),
    Sweep(sweep::Args),
    Pareto(pareto::Args),
    Scaling(scaling::Args),
    BenchHistory(bench_history::Args),
    Study(study::Args),
    Export(export::Args),
}

/// Runs one command.
pub fn exec(command: Command) -> anyhow::Result<()> {
    // A forced DP kernel (`EMSBENCH_SIMD`) that is none, or one this CPU lacks,
    // is refused before any work, whatever the command.
    emsbench::solver::dp::Kernel::from_env()?;
    match command {
        Command::Run(a) => run::exec(&a),
        Command::Score(a) => score::exec(&a),
        Command::Cycles(a) => cycles::exec(&a),
        Command::Vehicle(a) => vehicle::exec(a),
        Command::Vehicles(a) => vehicles::exec(&a),
        Command::Settings(a) => settings::exec(&a),
        Command::Simulate(a) => simulate::exec(&a),
        Command::Dp(a) => dp::exec(&a),
        Command::Pmp(a) => pmp::exec(&a),
        Command::Convex(a) => convex::exec(&a),
        Command::Sweep(a) => sweep::exec(&a),
        Command::Pareto(a) => pareto::exec(&a),
        Command::Scaling(a) => scaling::exec(&a),
        Command::BenchHistory(a) => bench_history::exec(&a),
        Command::Study(a) => study::exec(a),
        Command::Export(a) => export::exec(&a),
    }
}
