//! `emsbench study`: design studies, run on all cores or sharded, and merged.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;

use super::exit::*;
use super::progress;

/// Design studies: a vehicle × parameter × cycle × strategy grid from a
/// study file (TOML; `--template` prints a documented one), run on all
/// cores or sharded over a Slurm job array, merged exactly.
///
/// `study run FILE --out DIR` runs every case and writes DIR/summary.csv,
/// summary.json and report.md (per axis, fuel and the gap to the DP against
/// the parameter, a heat map for two axes, the DP's sensitivity).
/// `--shard I/N` runs a deterministic, cost-balanced share of the cases
/// (0 ≤ I < N) and writes only their files; `study merge DIR… --out DIR`
/// checks every case is there exactly once, from the same study, and
/// writes the summary and report — byte for byte the unsharded summary.
/// Each finished case is written atomically as it finishes; `--resume`
/// skips those already in DIR (checked by their hash). See
/// scripts/slurm/ for the job array.
#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    action: Option<Action>,
    /// Print a documented study file (a battery-capacity study of the
    /// built-in car on the eight trips).
    #[arg(long)]
    template: bool,
}

/// `emsbench study` subcommands.
#[derive(Subcommand)]
pub enum Action {
    /// Run a study's cases (all, or one shard's) into a directory.
    Run {
        /// The study file (TOML).
        file: PathBuf,
        /// Output directory (shards of one study may share it).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Run shard I of N (0 ≤ I < N): on Slurm,
        /// `$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT` with `--array=0-(N−1)`.
        #[arg(long, value_name = "I/N")]
        shard: Option<String>,
        /// Skip the cases already finished in DIR (checked by hash).
        #[arg(long)]
        resume: bool,
    },
    /// Check a study file without running it: its cases, and the estimated
    /// balance of N shards.
    Check {
        /// The study file (TOML).
        file: PathBuf,
        /// Shards to plan for.
        #[arg(long, value_name = "N", default_value_t = 1)]
        shards: usize,
    },
    /// Merge the shards' directories of one study into its summary and report.
    Merge {
        /// The shards' output directories (one, if they shared it).
        #[arg(required = true, value_name = "DIR")]
        dirs: Vec<PathBuf>,
        /// Where the summary and report go.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// The study file (optional: orders the axes' values as written).
        #[arg(long, value_name = "FILE")]
        study: Option<PathBuf>,
    },
}

pub fn exec(a: Args) -> Result<()> {
    let Args { action, template } = a;
    use emsbench::study;
    use std::sync::atomic::Ordering;
    match (action, template) {
        (None, true) => {
            print!("{}", study::TEMPLATE);
            Ok(())
        }
        (None, false) => anyhow::bail!(
            "give `study run FILE --out DIR`, `study merge DIR… --out DIR` or `study --template` (see `emsbench study --help`)"
        ),
        (Some(_), true) => anyhow::bail!("--template prints a study file; give it alone"),
        (Some(Action::Run { file, out, shard, resume }), false) => {
            let s = study::Study::load(&file)?;
            let shard = shard.as_deref().map(study::parse_shard).transpose()?;
            let stop = progress::stop_on_ctrl_c(
                "interrupted: finishing the running cases (Ctrl-C again to quit now); --resume continues",
            );
            let total = match shard {
                Some((i, n)) => s.shard(i, n).len(),
                None => s.groups.len(),
            };
            let bar = progress::bar(
                total,
                "study [{bar:40}] {pos}/{len} vehicle × cycle groups ({elapsed}, eta {eta}) {msg}",
            );
            let r = study::run(&s, &out, shard, resume, &stop, &|g, _| {
                bar.inc(1);
                bar.set_message(format!("{} {}", g.vehicle, g.cycle));
            })?;
            bar.finish_and_clear();
            let label = shard.map_or("all".to_string(), |(i, n)| format!("shard {i}/{n}"));
            println!(
                "study `{}` {label}: {} of {} groups run ({} already finished, skipped), {} cases failed, {:.1} s → {}",
                s.name,
                r.written,
                r.groups,
                r.skipped,
                r.failed,
                r.wall_s,
                out.display()
            );
            if stop.load(Ordering::SeqCst) {
                return Err(Interrupted.into());
            }
            if shard.is_none() {
                let m = study::merge(std::slice::from_ref(&out))?;
                let charts = study::write_merged(&m, Some(&s), &out)?;
                println!(
                    "{} cases, {} chart{} → {}",
                    m.rows().count(),
                    charts.len(),
                    if charts.len() == 1 { "" } else { "s" },
                    out.join("report.md").display()
                );
            } else {
                println!(
                    "when every shard has run: emsbench study merge {} --out DIR",
                    out.display()
                );
            }
            // A shard's failed cases are results (written, merged, reported):
            // failing the task would block the merge of a Slurm array
            // (afterok). An unsharded run says them with its exit status.
            if r.failed > 0 && shard.is_none() {
                return Err(CasesFailed(r.failed).into());
            }
            if r.failed > 0 {
                eprintln!(
                    "note: {} failed case(s) in this shard: see their status and message in the merged summary",
                    r.failed
                );
            }
            Ok(())
        }
        (Some(Action::Check { file, shards }), false) => {
            let s = study::Study::load(&file)?;
            anyhow::ensure!(shards >= 1, "--shards must be at least 1, got {shards}");
            let cost = |g: &[&study::Group]| g.iter().map(|g| g.cost).sum::<f64>();
            let loads: Vec<f64> = (0..shards).map(|i| cost(&s.shard(i, shards))).collect();
            let mean = loads.iter().sum::<f64>() / shards as f64;
            let max = loads.iter().copied().fold(0.0, f64::max);
            println!(
                "study `{}` ({}): {} vehicle × cycle groups, {} cases ({} strategies); {shards} shard(s): {} groups each at most, estimated slowest/mean {:.3}",
                s.name,
                &s.hash[..12],
                s.groups.len(),
                s.groups.len() * s.strategies.len(),
                s.strategies.len(),
                (0..shards).map(|i| s.shard(i, shards).len()).max().unwrap_or(0),
                if mean > 0.0 { max / mean } else { 1.0 }
            );
            Ok(())
        }
        (Some(Action::Merge { dirs, out, study: file }), false) => {
            let s = file.as_deref().map(study::Study::load).transpose()?;
            let m = study::merge(&dirs)?;
            if let Some(s) = &s {
                anyhow::ensure!(
                    s.hash == m.index.hash,
                    "{} is not the study these directories hold (`{}`)",
                    file.as_deref().map_or(String::new(), |p| p.display().to_string()),
                    m.index.name
                );
            }
            let charts = study::write_merged(&m, s.as_ref(), &out)?;
            let (_, balance) = m.shard_balance();
            println!(
                "study `{}`: {} cases from {} directories, {} charts, slowest/mean shard {balance:.3} → {}",
                m.index.name,
                m.rows().count(),
                dirs.len(),
                charts.len(),
                out.join("report.md").display()
            );
            Ok(())
        }
    }
}
