//! The `emsbench` command line: parses and dispatches; each command lives in
//! its own file under `src/cli/`.

use std::process::ExitCode;

use clap::Parser;

mod cli;

/// emsbench: how far is a PHEV energy-management strategy from the optimum?
///
/// Every command runs on one shared vehicle model (the built-in V60-PHEV-like car
/// unless --vehicle is given) and one control discretisation, so results of
/// different strategies are directly comparable.
#[derive(Parser)]
#[command(name = "emsbench", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: cli::Command,
}

fn main() -> ExitCode {
    // A closed pipe (`emsbench vehicle | head`) ends the process quietly, as it
    // does a Unix tool, instead of a panic in print!: Rust ignores SIGPIPE by
    // default; restore its default action.
    #[cfg(unix)]
    #[allow(unsafe_code)]
    // SAFETY: called first thing, before any thread exists; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // `--soc-step -1` is a value (refused with its range), not an unknown flag.
    let command = <Cli as clap::CommandFactory>::command()
        .mut_subcommands(|c| c.allow_negative_numbers(true));
    let cli = match <Cli as clap::FromArgMatches>::from_arg_matches(&command.get_matches()) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    cli::exit::code(cli::exec(cli.command))
}
