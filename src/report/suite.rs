//! The report of a run over several vehicles: a cross-vehicle table up front
//! (per vehicle and strategy, the headline gap to the DP on its scored cycles
//! — the rule of [`super::score`] — and the DP's fuel consumption), then each
//! vehicle's own report as a section.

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
    /// Cycles scored in % ([`super::score`]): those where the DP ends on the
    /// SoC target (beyond the electric range for a plug-in, all for a
    /// charge-sustaining problem) and burns at least the minimum.
    pub cycles: usize,
    /// Cycles within the electric range (the DP ends above the target): in
    /// grams.
    pub within_range: usize,
    /// Cycles beyond the electric range left to the grams table because the
    /// DP burns less than the minimum there.
    pub small_cycles: Vec<String>,
    /// The DP's fuel over those cycles [L/100 km].
    pub dp_l_per_100km: Option<f64>,
    /// Cycles without a DP result, with the DP's status (e.g. `cannot_follow`:
    /// the car cannot follow the cycle): in no table, said under it.
    pub dropped: Vec<(String, String)>,
    /// Per strategy, its score over them: the headline (gap of the total),
    /// the mean of the per-cycle gaps, and how many cycles it has a result on
    /// (fewer than `cycles` where a case was not ok).
    pub scores: Vec<(String, super::score::Score)>,
}

/// The cross-vehicle rows.
pub fn rows(vehicles: &[SuiteVehicle]) -> Vec<SuiteRow> {
    vehicles
        .iter()
        .map(|v| {
            let b = &v.model.vehicle.config.battery;
            let plug_in = b.soc_final < b.soc_init;
            let c = Cases::new(&v.output.cases, b.soc_final);
            let active = c.pct_cycles();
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
                dropped: c
                    .cycles()
                    .into_iter()
                    .filter(|cy| c.row(cy, "dp").is_none())
                    .map(|cy| {
                        let status = c
                            .all()
                            .iter()
                            .find(|k| k.row.cycle == cy && k.row.strategy == "dp")
                            .map_or("not run".to_string(), |k| k.row.status.to_string());
                        (cy.to_string(), status)
                    })
                    .collect(),
                within_range: c.inactive_cycles().len(),
                small_cycles: c
                    .small_active_cycles()
                    .into_iter()
                    .map(String::from)
                    .collect(),
                dp_l_per_100km: (km > 0.0).then(|| 100.0 * litres / km),
                scores: v
                    .report
                    .gap_averages
                    .iter()
                    .map(|g| (g.strategy.clone(), g.as_score()))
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
        for (s, _) in &r.scores {
            if !strategies.contains(s) {
                strategies.push(s.clone());
            }
        }
    }
    let mut md = String::new();
    let _ = writeln!(md, "# emsbench report — {title}\n");
    let _ = write!(
        md,
        "Every vehicle is scored on its own model: each strategy against the DP optimum on \
         the same candidate tables, with the vehicle's own equivalence factors and final-SoC \
         correction price. **The headline rule**: each cell is the gap of the strategy's \
         *total* corrected fuel to the DP's total over the vehicle's scored cycles (every \
         cycle weighs by its fuel, so one cycle cannot tip it), with the mean of the \
         per-cycle gaps beside it where the two differ. A cycle is scored where the DP ends \
         on the SoC target (beyond a plug-in's electric range; every cycle of a \
         charge-sustaining hybrid) and burns at least {min:.0} g; the others are given in \
         grams in the vehicle's section. \"(k of n)\": the strategy has a result on k of the \
         n scored cycles (on the others its case did not end `ok`; the section says which), \
         and both figures are over those k. Each vehicle's section below is its full \
         report; its files are in its folder.\n\n",
        min = super::score::MIN_DP_FUEL_G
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
            let cell = match r.scores.iter().find(|(n, _)| n == s) {
                Some((_, sc)) if sc.total_pct.is_some() && sc.cycles < r.cycles => {
                    format!("{} ({} of {})", super::score::cell(sc), sc.cycles, r.cycles)
                }
                Some((_, sc)) => super::score::cell(sc),
                // Not run on this vehicle (e.g. ecms-blended on a hybrid).
                None => "not run".into(),
            };
            cells.push(cell);
        }
        let _ = writeln!(md, "| {} |", cells.join(" | "));
    }
    md.push('\n');
    let small: Vec<String> = rows
        .iter()
        .filter(|r| !r.small_cycles.is_empty())
        .map(|r| format!("{}: {}", r.vehicle, r.small_cycles.join(", ")))
        .collect();
    for r in rows.iter().filter(|r| !r.dropped.is_empty()) {
        let list: Vec<String> = r
            .dropped
            .iter()
            .map(|(c, s)| format!("{c} ({s})"))
            .collect();
        let _ = writeln!(
            md,
            "{}: {} of its {} cycles have no DP result and are in no table: {}{}.\n",
            r.vehicle,
            r.dropped.len(),
            r.dropped.len() + r.cycles + r.small_cycles.len() + r.within_range,
            list.join(", "),
            if r.dropped.iter().any(|(_, s)| s == "cannot_follow") {
                " — cannot_follow: some step asks for more than the car's powertrain gives, whatever the control (the step and the shortfall are in its section's *Every case*)"
            } else {
                ""
            }
        );
    }
    if !small.is_empty() {
        let _ = writeln!(
            md,
            "Beyond the electric range but given in grams (the DP burns less than {:.0} g): {}.\n",
            super::score::MIN_DP_FUEL_G,
            small.join("; ")
        );
    }
    // Defects up front, as `study` reports them: a strategy below the DP's
    // proven lower bound.
    for v in vehicles {
        let b = &v.model.vehicle.config.battery;
        let c = Cases::new(&v.output.cases, b.soc_final);
        let d = super::sections::gap::defect_section(&c);
        if !d.is_empty() {
            let _ = writeln!(
                md,
                "#{}",
                d.replacen("## DEFECT", &format!("# DEFECT ({})", v.name), 1)
            );
        }
    }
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
