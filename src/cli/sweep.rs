//! `emsbench sweep`: the equivalence factors from constant-s runs.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::common::*;
use emsbench::analysis::{self, SweepSettings};
use emsbench::model::Model;

/// The equivalence-factor sweep: constant-s ECMS runs give (battery energy,
/// fuel energy) points; the slopes of the charging and discharging lines give
/// s_dis and s_chg, and s_sustain = (s_dis + s_chg)/2 (thesis fig. 4.2).
#[derive(clap::Args)]
pub struct Args {
    /// Cycle (as for `simulate`); the thesis swept NEDC.
    #[arg(long, value_name = "NAME|FILE", default_value = "nedc")]
    cycle: String,
    /// Vehicle: a file or a library name (`emsbench vehicles`).
    #[arg(long, value_name = "FILE|NAME")]
    vehicle: Option<PathBuf>,
    /// Strategy settings file (the ECMS start penalty and minimum on-time apply).
    #[arg(long, value_name = "FILE")]
    settings: Option<PathBuf>,
    /// Smallest s.
    #[arg(long, default_value_t = 1.0)]
    s_min: f64,
    /// Largest s.
    #[arg(long, default_value_t = 4.5)]
    s_max: f64,
    /// Spacing of s.
    #[arg(long, default_value_t = 0.05)]
    s_step: f64,
    /// Initial SoC of every run (default SoC_final + 0.15).
    #[arg(long)]
    soc_start: Option<f64>,
    /// Write the factors, fits and points as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Draw the points and the two lines as PNG to FILE.
    #[arg(long, value_name = "FILE")]
    png: Option<PathBuf>,
}

pub fn exec(a: &Args) -> Result<()> {
    let model = Model::new(load_vehicle_file(a.vehicle.as_deref())?);
    let cycle = follow_cycle(&model, &load_cycle(&a.cycle)?)?;
    let settings = load_settings(a.settings.as_deref())?;
    let tables = model.tables(&cycle)?;
    let range = SweepSettings {
        s_min: a.s_min,
        s_max: a.s_max,
        s_step: a.s_step,
        soc_start: a.soc_start,
    };
    let r = analysis::sweep(&model, &cycle, &tables, &settings.ecms, &range)?;
    println!(
        "cycle            {}  ({} runs from SoC {:.2})",
        r.cycle,
        r.points.len(),
        r.soc_start
    );
    println!(
        "s_dis            {:.4}  (charging runs' line: {} points, RMS {:.4} MJ)",
        r.s_dis, r.charging.points, r.charging.rms_mj
    );
    println!(
        "s_chg            {:.4}  (discharging runs' line: {} points, RMS {:.4} MJ)",
        r.s_chg, r.discharging.points, r.discharging.rms_mj
    );
    println!("s_sustain        {:.4}  ((s_dis + s_chg)/2)", r.s_sustain);
    if let Some(s) = r.s_neutral {
        println!("s_neutral        {s:.4}  (charge-neutral run)");
    }
    if let Some(p) = &a.json {
        write_json(p, &r)?;
    }
    if let Some(p) = &a.png {
        emsbench::analysis::sweep_chart(&r, p)
            .with_context(|| format!("cannot draw {}", p.display()))?;
    }
    Ok(())
}
