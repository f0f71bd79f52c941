//! The report of a run over several vehicles: a cross-vehicle table up front
//! (per vehicle and strategy, the mean gap to the DP on its scored cycles and
//! the DP's fuel consumption), then each vehicle's own report as a section.

use std::fmt::Write as _;
use std::path::Path;

use super::cases::Cases;
use super::{Report, ReportError};
use crate::model::Model;
use crate::run::RunOutput;

/// One vehicle of the run.
pub struct SuiteVehicle<'a> {
    /// Its library name or file stem: its results' folder.
    pub name: &'a str,
    /// Its model.
    pub model: &'a Model,
    /// Its cases.
    pub output: &'a RunOutput,
    /// Its own report (the gap averages).
    pub report: &'a Report,
    /// What the run changed for it (e.g. a strategy run once), said in its
    /// section.
    pub notes: &'a [String],
}

/// One line of the cross-vehicle table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SuiteRow {
    /// Vehicle (its folder).
    pub vehicle: String,
    /// Layout.
    pub kind: String,
    /// Plug-in (charge depleting) or charge-sustaining.
    pub problem: String,
    /// Cycles scored: beyond the electric range for a plug-in, all for a
    /// charge-sustaining problem.
    pub cycles: usize,
    /// The DP's fuel over those cycles [L/100 km].
    pub dp_l_per_100km: Option<f64>,
    /// Per strategy, its mean gap to the DP over them [%] and how many cycles it
    /// is the mean of (fewer than `cycles` where a case was not ok).
    pub mean_gap_pct: Vec<(String, Option<f64>, usize)>,
}

/// The cross-vehicle rows.
pub fn rows(vehicles: &[SuiteVehicle]) -> Vec<SuiteRow> {
    vehicles
        .iter()
        .map(|v| {
            let b = &v.model.vehicle.config.battery;
            let plug_in = b.soc_final < b.soc_init;
            let c = Cases::new(&v.output.cases, b.soc_final);
            let active = c.active_cycles();
            let (mut litres, mut km) = (0.0, 0.0);
            for cy in &active {
                if let Some(r) = c.row(cy, "dp") {
                    if let (Some(l), Some(d)) = (r.fuel_l_per_100km, r.distance_km) {
                        litres += l * d / 100.0;
                        km += d;
                    }
                }
            }
            SuiteRow {
                vehicle: v.name.to_string(),
                kind: v.model.powertrain.kind().to_string(),
                problem: if plug_in {
                    "plug-in".into()
                } else {
                    "charge-sustaining".into()
                },
                cycles: active.len(),
                dp_l_per_100km: (km > 0.0).then(|| 100.0 * litres / km),
                mean_gap_pct: v
                    .report
                    .gap_averages
                    .iter()
                    .map(|g| (g.strategy.clone(), g.mean_pct, g.cycles))
                    .collect(),
            }
        })
        .collect()
}

/// Writes `report.md` of the whole run into `dir`: the cross-vehicle table,
/// then each vehicle's report (read from its folder, headings one level down,
/// links into its folder).
pub fn write(dir: &Path, title: &str, vehicles: &[SuiteVehicle]) -> Result<(), ReportError> {
    let rows = rows(vehicles);
    let mut strategies: Vec<String> = Vec::new();
    for r in &rows {
        for (s, _, _) in &r.mean_gap_pct {
            if !strategies.contains(s) {
                strategies.push(s.clone());
            }
        }
    }
    let mut md = String::new();
    let _ = writeln!(md, "# emsbench report — {title}\n");
    md.push_str(
        "Every vehicle is scored on its own model: each strategy against the DP optimum on \
         the same candidate tables, with the vehicle's own equivalence factors and final-SoC \
         correction price. A plug-in's mean is over the cycles beyond its electric range \
         (where the DP ends on the SoC target); a charge-sustaining hybrid's over all \
         cycles. Each vehicle's section below is its full report; its files are in its \
         folder.\n\n",
    );
    let mut head = vec![
        "vehicle".to_string(),
        "layout".into(),
        "problem".into(),
        "cycles".into(),
        "DP L/100 km".into(),
    ];
    head.extend(strategies.iter().map(|s| format!("{s} gap")));
    let _ = writeln!(md, "| {} |", head.join(" | "));
    let _ = writeln!(md, "|{}", "---|".repeat(head.len()));
    for r in &rows {
        let mut cells = vec![
            format!("[{0}](#{0})", r.vehicle),
            r.kind.clone(),
            r.problem.clone(),
            r.cycles.to_string(),
            r.dp_l_per_100km.map_or("—".into(), |v| format!("{v:.2}")),
        ];
        for s in &strategies {
            let cell = match r.mean_gap_pct.iter().find(|(n, _, _)| n == s) {
                Some((_, Some(g), k)) if *k < r.cycles => {
                    format!("{g:+.2} % ({k} of {})", r.cycles)
                }
                Some((_, Some(g), _)) => format!("{g:+.2} %"),
                _ => "—".into(),
            };
            cells.push(cell);
        }
        let _ = writeln!(md, "| {} |", cells.join(" | "));
    }
    md.push('\n');
    for v in vehicles {
        let _ = writeln!(
            md,
            "<a id=\"{0}\"></a>\n\n# {0}: {1}\n",
            v.name, v.model.vehicle.config.name
        );
        for n in v.notes {
            let _ = writeln!(md, "> {n}\n");
        }
        let path = dir.join(v.name).join("report.md");
        let text = std::fs::read_to_string(&path).map_err(|source| ReportError::Io {
            path: path.display().to_string(),
            source,
        })?;
        for line in text.lines() {
            if line.starts_with('#') {
                md.push('#');
                md.push_str(line);
            } else {
                md.push_str(&line.replace("](charts/", &format!("]({}/charts/", v.name)));
            }
            md.push('\n');
        }
        md.push('\n');
    }
    let path = dir.join("report.md");
    crate::io::write_atomic(&path, md.as_bytes()).map_err(|source| ReportError::Io {
        path: path.display().to_string(),
        source,
    })
}
