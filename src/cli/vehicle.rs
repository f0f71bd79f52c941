//! `emsbench vehicle`: print a vehicle file or a layout's template, and
//! `vehicle import`: a FASTSim 3 hybrid as a vehicle file.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Subcommand;

use super::common::{load_vehicle_file, write_file};
use emsbench::powertrain::Kind;
use emsbench::vehicle::{library, DEFAULT_VEHICLE_TOML};

/// Print a vehicle file (TOML, with the source of every number): the
/// built-in car, a template of a layout (--kind), or a library vehicle.
///
/// Save it, edit a copy and pass it to other commands with --vehicle FILE.
/// `--kind p2` prints the library's P2 plug-in (BMW 330e-like), `--kind
/// series` its range extender (BMW i3 REx-like), `--kind power-split` the
/// Toyota Prius-like hybrid, `--kind through-the-road` the built-in car: each
/// documents every section and field of its layout.
///
/// `emsbench vehicle import --fastsim FILE.yaml` converts a FASTSim 3
/// hybrid into a vehicle file (docs/fastsim-import.md).
#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    action: Option<Action>,
    /// Also write out the generated maps (fuel, machine losses) as tables,
    /// ready to be replaced with measured data.
    #[arg(long)]
    with_maps: bool,
    /// The template of this layout: through-the-road, p2, series or
    /// power-split (each a library car that documents every field of it).
    #[arg(long, value_name = "KIND", conflicts_with = "vehicle")]
    kind: Option<String>,
    /// Print this vehicle instead (a file, validated; or a library name).
    #[arg(long, value_name = "FILE|NAME")]
    vehicle: Option<PathBuf>,
}

/// `emsbench vehicle` subcommands.
#[derive(Subcommand)]
pub enum Action {
    /// Convert a FASTSim 3 vehicle file (YAML, an HEV or PHEV) into an
    /// emsbench vehicle file.
    ///
    /// Reads the chassis, the engine's efficiency against output power, the
    /// motor's, the battery (energy, SoC window, power limit, efficiency as an
    /// equivalent resistance), the driveline efficiency and the auxiliary load,
    /// each named in the written file by its YAML path; what FASTSim does not
    /// describe (engine speeds, gear ratios, the power-split's planetary and
    /// MG1) is marked ASSUMED there, ready to edit. docs/fastsim-import.md
    /// documents every mapping. Without --out the file goes to standard output.
    Import {
        /// The FASTSim vehicle file (`fastsim.Vehicle.to_yaml()`).
        #[arg(long, value_name = "FILE.yaml")]
        fastsim: PathBuf,
        /// The layout to write (required: FASTSim's file does not say which
        /// gearing the car has, and the choice changes its fuel). Without it
        /// the command lists the kinds and what each means: fastsim
        /// (FASTSim 3's own power-based HEV model, for parity with FASTSim and
        /// its controller `fastsim-rgwdb`), p2 (FASTSim's parallel topology
        /// with an assumed six-speed gearbox) or power-split (THS-II, the
        /// planetary and MG1 from the 2016 Prius).
        #[arg(long, value_name = "KIND")]
        kind: Option<String>,
        /// Write the vehicle file here (atomically) instead of printing it.
        #[arg(short, long, value_name = "FILE.toml")]
        out: Option<PathBuf>,
    },
}

/// Runs `emsbench vehicle`.
pub fn exec(a: Args) -> Result<()> {
    if let Some(Action::Import { fastsim, kind, out }) = a.action {
        return import(&fastsim, kind.as_deref(), out.as_deref());
    }
    let kind_template = match a.kind.as_deref() {
        None => None,
        Some(k) => {
            let kind = Kind::ALL
                .into_iter()
                .find(|x| x.as_str() == k)
                .with_context(|| {
                    format!(
                        "unknown --kind `{k}`; the layouts are {}",
                        Kind::ALL.map(Kind::as_str).join(", ")
                    )
                })?;
            Some(template(kind))
        }
    };
    let library_entry = a
        .vehicle
        .as_deref()
        .filter(|p| !p.exists())
        .and_then(|p| library::entry(&p.to_string_lossy()));
    match (kind_template.or(library_entry), a.vehicle, a.with_maps) {
        (Some(e), _, false) => print!("{}", e.toml),
        (Some(e), _, true) => print!("{}", e.vehicle()?.config_with_maps().to_toml()),
        (None, None, false) => print!("{DEFAULT_VEHICLE_TOML}"),
        (None, path, with_maps) => {
            let v = load_vehicle_file(path.as_deref())?;
            if with_maps {
                print!("{}", v.config_with_maps().to_toml());
            } else if let Some(p) = path.as_deref() {
                // Validated above; printed as written, with its comments.
                print!("{}", std::fs::read_to_string(p)?);
            } else {
                print!("{}", v.config.to_toml());
            }
        }
    }
    Ok(())
}

/// The library file that documents a layout.
fn template(kind: Kind) -> &'static library::Entry {
    let name = match kind {
        Kind::ThroughTheRoad => "v60-phev-like",
        Kind::P2 => "bmw-330e-like",
        Kind::Series => "bmw-i3-rex-like",
        Kind::PowerSplit => "toyota-prius-like",
        // No library car of its own: the imports (`vehicle import --kind
        // fastsim`) are its files; the Prius import documents FASTSim's fields.
        Kind::Fastsim => "toyota-prius-fastsim",
    };
    library::entry(name).expect("every layout has a library template")
}

/// `emsbench vehicle import`.
fn import(fastsim: &Path, kind: Option<&str>, out: Option<&Path>) -> Result<()> {
    use emsbench::vehicle::fastsim::{FastsimFile, ImportKind};
    // The file first: its own errors (not a hybrid, a bad field) come before
    // the choice of layout.
    let file = FastsimFile::load(fastsim)?;
    let kind = match kind {
        None => anyhow::bail!(
            "choose the layout with --kind: FASTSim's file does not say how the car's \
             machines are geared, and the choice changes its fuel (the 2016 Prius on UDDS: \
             324.4 g as p2, 333.7 g as power-split). The kinds:\n{}\ne.g. `emsbench vehicle \
             import --fastsim {} --kind {}`",
            ImportKind::list(),
            fastsim.display(),
            ImportKind::ALL[0].name()
        ),
        Some(k) => ImportKind::from_name(k)
            .with_context(|| format!("unknown --kind `{k}`; the kinds:\n{}", ImportKind::list()))?,
    };
    let (text, import) = file.import(kind)?;
    for (path, why) in import.left_out_of(kind) {
        eprintln!("note: not imported: `{path}`: {why}");
    }
    match out {
        None => print!("{text}"),
        Some(path) => {
            write_file(path, text.as_bytes())?;
            eprintln!(
                "wrote {} ({} vehicle; check the ASSUMED values)",
                path.display(),
                kind.kind()
            );
        }
    }
    Ok(())
}
