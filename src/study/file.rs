//! The study file: its TOML form, the axes and explicit cases, and the study
//! it resolves to (every variant built and validated, every cycle loaded, each
//! group with its hash and estimated cost).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::model::Model;
use crate::run::Registry;
use crate::strategy::StrategySettings;
use crate::vehicle::{Vehicle, VehicleConfig};

use super::edit::{is_settings_path, set_path, value_text};
use super::hash::{case_hash, cycle_digest, group_hash, study_hash};
use super::records::StudyIndex;
use super::{err, StudyError, FORMAT};

/// A study file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    name: String,
    vehicles: Vec<String>,
    cycles: Vec<String>,
    #[serde(default)]
    strategies: Option<Vec<String>>,
    #[serde(default = "default_soc_step")]
    soc_step: f64,
    /// The certified DP's tolerance [%] (default: none, the bracket of the
    /// uniform grid reported).
    #[serde(default)]
    tolerance_pct: Option<f64>,
    /// Its absolute floor \[g\] (default 2).
    #[serde(default)]
    tolerance_g: Option<f64>,
    #[serde(default)]
    settings: Option<String>,
    #[serde(default)]
    axis: Vec<AxisFile>,
    #[serde(default)]
    case: Vec<toml::Table>,
}

fn default_soc_step() -> f64 {
    0.001
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFile {
    path: String,
    values: Vec<toml::Value>,
}

/// One parameter axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Axis {
    /// Dotted path (`battery.capacity_ah`).
    pub path: String,
    /// Its values, as the study file gives them (TOML text).
    pub values: Vec<String>,
}

/// One work unit: a vehicle variant on a cycle.
#[derive(Debug, Clone)]
pub struct Group {
    /// Position in the study (the summary's order).
    pub index: usize,
    /// Hash of its resolved inputs.
    pub hash: String,
    /// The base vehicle's name as the study file gives it.
    pub vehicle: String,
    /// The parameter values of the variant (path, TOML text), in axis order.
    pub params: Vec<(String, String)>,
    /// From a `[[case]]` table, not the axes' product.
    pub explicit: bool,
    /// The cycle as the study file gives it.
    pub cycle: String,
    /// Estimated cost (arbitrary units) for the shard balance.
    pub cost: f64,
    pub(super) model: std::sync::Arc<Model>,
    pub(super) settings: std::sync::Arc<StrategySettings>,
    /// The cycle spec `run::run` resolves (a file found beside the study
    /// file, with its path).
    pub(super) cycle_spec: String,
}

/// A resolved study: its groups in order.
#[derive(Debug, Clone)]
pub struct Study {
    /// The study's name.
    pub name: String,
    /// Hash of the study (its name and every case's hash).
    pub hash: String,
    /// The axes.
    pub axes: Vec<Axis>,
    /// Every path a variant sets: the axes', then those only explicit cases set.
    pub params: Vec<String>,
    /// Strategies, the DP first.
    pub strategies: Vec<String>,
    /// The DP's grid spacing.
    pub soc_step: f64,
    /// The tolerance the DP is certified to (`None`: its bracket reported).
    pub tolerance: Option<crate::solver::Tolerance>,
    /// Groups in the summary's order.
    pub groups: Vec<Group>,
}

/// A path as the study file means it: relative to the study file's folder when
/// a file exists there.
fn beside(dir: &Path, spec: &str) -> PathBuf {
    let p = Path::new(spec);
    if p.is_relative() && dir.join(p).exists() {
        dir.join(p)
    } else {
        p.to_path_buf()
    }
}

impl Study {
    /// Reads, validates and resolves a study file: every variant is built and
    /// validated, every cycle loaded, before anything runs.
    pub fn load(path: &Path) -> Result<Study, StudyError> {
        let text =
            crate::io::read_text(path, crate::limits::MAX_TEXT_INPUT_BYTES).map_err(|e| {
                err(format!(
                    "{}: cannot read the study file: {e}",
                    path.display()
                ))
            })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Study::parse(&text, &path.display().to_string(), dir)
    }

    /// [`Study::load`] of a text; `file` names it in messages, `dir` is where
    /// its relative paths start.
    pub fn parse(text: &str, file: &str, dir: &Path) -> Result<Study, StudyError> {
        let f: StudyFile = toml::from_str(text).map_err(|e| {
            let location = e.span().map_or(String::new(), |span| {
                let before = &text[..span.start.min(text.len())];
                format!(":{}", before.matches('\n').count() + 1)
            });
            err(format!(
                "{file}{location}: {}",
                e.message().trim().replace('\n', " ")
            ))
        })?;
        let at = |what: &str, why: String| err(format!("{file}: {what}: {why}"));
        if f.name.trim().is_empty() {
            return Err(at("name", "give the study a name".into()));
        }
        if f.vehicles.is_empty() {
            return Err(at("vehicles", "empty: give at least one vehicle".into()));
        }
        if f.cycles.is_empty() {
            return Err(at("cycles", "empty: give at least one cycle".into()));
        }
        let tolerance = match (f.tolerance_pct, f.tolerance_g) {
            (None, None) => None,
            (None, Some(_)) => {
                return Err(at(
                    "tolerance_g",
                    "the floor of a tolerance: give tolerance_pct too".into(),
                ))
            }
            (Some(pct), g) => {
                let t = crate::solver::Tolerance {
                    pct,
                    g: g.unwrap_or(crate::solver::Tolerance::RUN.g),
                };
                t.check().map_err(|why| at("tolerance_pct", why))?;
                Some(t)
            }
        };
        let mut strategies = f.strategies.clone().unwrap_or_else(|| {
            crate::run::DEFAULT_STRATEGIES
                .iter()
                .map(|s| s.to_string())
                .collect()
        });
        if strategies.is_empty() {
            return Err(at("strategies", "empty: give at least one strategy".into()));
        }
        Registry::builtin()
            .check(&strategies)
            .map_err(|e| at("strategies", e.to_string()))?;
        strategies.retain(|s| s != "dp");
        strategies.insert(0, "dp".to_string());
        for (i, s) in strategies.iter().enumerate() {
            if strategies[..i].contains(s) {
                return Err(at("strategies", format!("`{s}` is listed twice")));
            }
        }
        // Base settings.
        let base_settings = match &f.settings {
            Some(s) => {
                let p = beside(dir, s);
                let t = crate::io::read_text(&p, crate::limits::MAX_TEXT_INPUT_BYTES)
                    .map_err(|e| at("settings", format!("cannot read {}: {e}", p.display())))?;
                StrategySettings::from_toml(&t, &p.display().to_string())
                    .map_err(|e| at("settings", e.to_string()))?
            }
            None => StrategySettings::default(),
        };
        let settings_table: toml::Table = toml::from_str(
            &toml::to_string(&base_settings).map_err(|e| at("settings", e.to_string()))?,
        )
        .map_err(|e| at("settings", e.to_string()))?;
        // Axes and explicit cases: the variants, as (path, value) lists.
        let mut axes = Vec::new();
        for (i, a) in f.axis.iter().enumerate() {
            let what = format!("axis {} (`{}`)", i + 1, a.path);
            if a.values.is_empty() {
                return Err(at(&what, "no values: give at least one".into()));
            }
            if axes.iter().any(|x: &AxisFile| x.path == a.path) {
                return Err(at(&what, "the path has an axis already".into()));
            }
            axes.push(a.clone());
        }
        let mut variants: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
        for a in &axes {
            variants = variants
                .into_iter()
                .flat_map(|v| {
                    a.values.iter().map(move |x| {
                        let mut v = v.clone();
                        v.push((a.path.clone(), x.clone()));
                        v
                    })
                })
                .collect();
        }
        if axes.is_empty() && !f.case.is_empty() {
            variants.clear();
        }
        // The product's variants, then the explicit ones.
        let product = variants.len();
        let mut params: Vec<String> = axes.iter().map(|a| a.path.clone()).collect();
        for (i, c) in f.case.iter().enumerate() {
            let what = format!("case {}", i + 1);
            if c.is_empty() {
                return Err(at(&what, "sets no path".into()));
            }
            for (k, v) in c {
                if v.is_table() {
                    return Err(at(
                        &what,
                        format!("`{k}` is a section: write dotted paths in quotes, \"{k}.field\" = value"),
                    ));
                }
                if !params.contains(k) {
                    params.push(k.clone());
                }
            }
            variants.push(c.iter().map(|(k, v)| (k.clone(), v.clone())).collect());
        }
        // Vehicles, cycles.
        let mut bases = Vec::new();
        for spec in &f.vehicles {
            let what = format!("vehicles: `{spec}`");
            let (text, origin) = match crate::vehicle::library::entry(spec) {
                Some(e) if !beside(dir, spec).exists() => (e.toml.to_string(), e.path.to_string()),
                _ => {
                    let p = beside(dir, spec);
                    let t = crate::io::read_text(&p, crate::limits::MAX_TEXT_INPUT_BYTES).map_err(
                        |e| {
                            at(
                                &what,
                                format!(
                                    "{e} (neither a readable file nor a library vehicle: {})",
                                    crate::vehicle::library::names()
                                ),
                            )
                        },
                    )?;
                    (t, p.display().to_string())
                }
            };
            let base = Vehicle::from_config(
                VehicleConfig::from_toml(&text, &origin).map_err(|e| at(&what, e.to_string()))?,
            )
            .map_err(|e| at(&what, e.to_string()))?;
            let (base, _) =
                crate::analysis::complete_factors(base).map_err(|e| at(&what, e.to_string()))?;
            let table: toml::Table = toml::from_str(&text).map_err(|e| at(&what, e.to_string()))?;
            bases.push((spec.clone(), table, base.factors));
        }
        let mut cycles = Vec::new();
        for c in &f.cycles {
            let p = beside(dir, c);
            let spec = if p.exists() {
                p.display().to_string()
            } else {
                c.clone()
            };
            let data = crate::cycle::resolve(&spec)
                .map_err(|e| at(&format!("cycles: `{c}`"), e.to_string()))?;
            let digest = cycle_digest(&data);
            cycles.push((c.clone(), spec, data.steps(), digest));
        }
        let mut groups = Vec::new();
        let mut case_hashes = Vec::new();
        for (vname, table, factors) in &bases {
            for (vi, variant) in variants.iter().enumerate() {
                let explicit = vi >= product;
                let mut vt = table.clone();
                let mut st = settings_table.clone();
                for (path, value) in variant {
                    let target = if is_settings_path(path) {
                        &mut st
                    } else {
                        &mut vt
                    };
                    set_path(target, path, value)
                        .map_err(|why| at(&format!("vehicle `{vname}`, {path} = {value}"), why))?;
                }
                let label = variant
                    .iter()
                    .map(|(p, v)| format!("{p} = {v}"))
                    .collect::<Vec<_>>()
                    .join(", ");
                let origin = format!("{file}: vehicle `{vname}` with {label}");
                let vtext = toml::to_string(&vt).map_err(|e| at(&origin, e.to_string()))?;
                let stext = toml::to_string(&st).map_err(|e| at(&origin, e.to_string()))?;
                let mut vehicle = Vehicle::from_config(
                    VehicleConfig::from_toml(&vtext, &origin).map_err(|e| err(e.to_string()))?,
                )
                .map_err(|e| err(e.to_string()))?;
                // A file without [factors] keeps its base's derived factors.
                vehicle.factors = vehicle.factors.or(*factors);
                let settings =
                    StrategySettings::from_toml(&stext, &origin).map_err(|e| err(e.to_string()))?;
                let model = std::sync::Arc::new(Model::new(vehicle));
                let settings = std::sync::Arc::new(settings);
                let b = &model.vehicle.config.battery;
                crate::limits::check_soc_step("soc_step", f.soc_step, b.soc_min, b.soc_max)
                    .map_err(|e| at("soc_step", e.to_string()))?;
                let grid_points = (b.soc_max - b.soc_min) / f.soc_step + 1.0;
                let params: Vec<(String, String)> = variant
                    .iter()
                    .map(|(p, v)| (p.clone(), v.to_string()))
                    .collect();
                for (cname, cycle_spec, steps, digest) in &cycles {
                    let steps = *steps as f64;
                    let runs = strategies
                        .iter()
                        .map(|s| match s.as_str() {
                            "dp" => grid_points,
                            "pmp" => 40.0,
                            _ => 1.0,
                        })
                        .sum::<f64>();
                    let hash = group_hash(
                        &vtext,
                        model.vehicle.factors,
                        &stext,
                        digest,
                        f.soc_step,
                        tolerance,
                        &strategies,
                    );
                    for s in &strategies {
                        case_hashes.push(case_hash(&hash, s));
                    }
                    if let Some(dup) = groups.iter().find(|g: &&Group| g.hash == hash) {
                        return Err(err(format!(
                            "{file}: vehicle `{vname}` with {label} on `{cname}` is the same case as group {} (a value listed twice, or a [[case]] that repeats the product)",
                            dup.index + 1
                        )));
                    }
                    groups.push(Group {
                        index: groups.len(),
                        hash,
                        vehicle: vname.clone(),
                        params: params.clone(),
                        explicit,
                        cycle: cname.clone(),
                        cost: steps * runs,
                        model: std::sync::Arc::clone(&model),
                        settings: std::sync::Arc::clone(&settings),
                        cycle_spec: cycle_spec.clone(),
                    });
                }
            }
        }
        Ok(Study {
            hash: study_hash(&f.name, &case_hashes),
            name: f.name,
            params,
            axes: axes
                .iter()
                .map(|a| Axis {
                    path: a.path.clone(),
                    values: a.values.iter().map(value_text).collect(),
                })
                .collect(),
            strategies,
            soc_step: f.soc_step,
            tolerance,
            groups,
        })
    }

    /// The index file of the study.
    pub fn index(&self) -> StudyIndex {
        StudyIndex {
            format: FORMAT.into(),
            name: self.name.clone(),
            hash: self.hash.clone(),
            axes: self.axes.iter().map(|a| a.path.clone()).collect(),
            params: self.params.clone(),
            soc_step: self.soc_step,
            groups: self.groups.iter().map(|g| g.hash.clone()).collect(),
        }
    }
}
