//! `emsbench settings`: the default strategy settings.

use anyhow::Result;

/// Print the default strategy settings (TOML, every field with its unit and
/// meaning) for --settings FILE.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `emsbench settings`.
pub fn exec(_: &Args) -> Result<()> {
    print!("{}", emsbench::strategy::SETTINGS_TOML);
    Ok(())
}
