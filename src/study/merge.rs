//! Merging a study's shards: every group of the index present exactly once,
//! from the same study; the summary CSV (byte for byte an unsharded run's) and
//! the shards' balance.

use std::path::PathBuf;

use super::records::{read_group, read_index, GroupFile, StudyIndex, StudyRow};
use super::{err, StudyError};

/// A merged study: every group's file, in study order.
#[derive(Debug, Clone)]
pub struct Merged {
    /// The index.
    pub index: StudyIndex,
    /// Group files in the index's order.
    pub groups: Vec<GroupFile>,
}

/// Collects the group files of `dirs` (one study's shards): every group of the
/// index present exactly once, every file of the same study.
pub fn merge(dirs: &[PathBuf]) -> Result<Merged, StudyError> {
    if dirs.is_empty() {
        return Err(err("give at least one study directory"));
    }
    let mut index: Option<(StudyIndex, &PathBuf)> = None;
    for d in dirs {
        let i = read_index(&d.join("study.json"))?;
        match &index {
            None => index = Some((i, d)),
            Some((first, at)) if first.hash != i.hash => {
                return Err(err(format!(
                "{} holds study `{}` ({}) but {} holds `{}` ({}): shards of two different studies",
                at.display(),
                first.name,
                &first.hash[..12],
                d.display(),
                i.name,
                &i.hash[..12]
            )))
            }
            _ => {}
        }
    }
    let (index, _) = index.expect("dirs is not empty");
    let mut found: std::collections::HashMap<String, (GroupFile, PathBuf)> = Default::default();
    let mut seen_dirs = std::collections::HashSet::new();
    for d in dirs {
        let canonical = d.canonicalize().unwrap_or_else(|_| d.clone());
        if !seen_dirs.insert(canonical) {
            continue;
        }
        let cases = d.join("cases");
        let entries =
            std::fs::read_dir(&cases).map_err(|e| err(format!("{}: {e}", cases.display())))?;
        let mut paths: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .collect();
        paths.sort();
        for p in paths {
            let g = read_group(&p)?;
            if g.study != index.hash {
                return Err(err(format!(
                    "{}: a case of another study ({}, this one is {})",
                    p.display(),
                    &g.study[..12],
                    &index.hash[..12]
                )));
            }
            if let Some((_, other)) = found.get(&g.group) {
                return Err(err(format!(
                    "case {} is in {} and in {}: each case must be present exactly once",
                    &g.group[..12],
                    other.display(),
                    p.display()
                )));
            }
            found.insert(g.group.clone(), (g, p));
        }
    }
    let shards: std::collections::BTreeSet<String> =
        found.values().map(|(g, _)| g.shard.clone()).collect();
    let missing: Vec<&String> = index
        .groups
        .iter()
        .filter(|h| !found.contains_key(*h))
        .collect();
    if !missing.is_empty() {
        return Err(err(format!(
            "{} of {} cases are missing (first: {}; the shards present: {}): run the missing shard(s) with `emsbench study run … --shard I/N --resume` into one of the directories",
            missing.len(),
            index.groups.len(),
            missing.iter().take(3).map(|h| &h[..12]).collect::<Vec<_>>().join(", "),
            shards.into_iter().collect::<Vec<_>>().join(", ")
        )));
    }
    let groups = index
        .groups
        .iter()
        .map(|h| found.remove(h).expect("checked").0)
        .collect();
    Ok(Merged { index, groups })
}

impl Merged {
    /// Every case row, in study order.
    pub fn rows(&self) -> impl Iterator<Item = &StudyRow> {
        self.groups.iter().flat_map(|g| g.rows.iter())
    }

    /// The summary CSV: one row per case, in study order, no wall times (so a
    /// sharded run's merge equals an unsharded run's byte for byte).
    pub fn summary_csv(&self) -> String {
        let mut w = csv::Writer::from_writer(Vec::new());
        let mut header = vec!["vehicle".to_string()];
        header.extend(self.index.params.iter().cloned());
        header.extend(
            [
                "cycle",
                "strategy",
                "status",
                "fuel_g",
                "fuel_l_per_100km",
                "fuel_corrected_g",
                "gap_pct",
                "gap_g",
                "dp_lower_g",
                "gap_max_pct",
                "below_bound",
                "soc_final",
                "battery_loss_kj",
                "ah_throughput",
                "engine_starts",
                "s_mean",
                "s0",
                "distance_km",
                "case",
                "message",
            ]
            .map(String::from),
        );
        let _ = w.write_record(&header);
        let f = |x: Option<f64>| x.map_or(String::new(), |v| v.to_string());
        for r in self.rows() {
            let mut rec = vec![r.vehicle.clone()];
            for a in &self.index.params {
                rec.push(
                    r.params
                        .iter()
                        .find(|(p, _)| p == a)
                        .map_or(String::new(), |(_, v)| v.clone()),
                );
            }
            rec.extend([
                r.cycle.clone(),
                r.strategy.clone(),
                r.status.clone(),
                f(r.fuel_g),
                f(r.fuel_l_per_100km),
                f(r.fuel_corrected_g),
                f(r.gap_pct),
                f(r.gap_g),
                f(r.dp_lower_g),
                f(r.gap_max_pct),
                r.below_bound.to_string(),
                f(r.soc_final),
                f(r.battery_loss_kj),
                f(r.ah_throughput),
                r.engine_starts.map_or(String::new(), |n| n.to_string()),
                f(r.s_mean),
                f(r.s0),
                f(r.distance_km),
                r.case.clone(),
                r.message.clone().unwrap_or_default(),
            ]);
            let _ = w.write_record(&rec);
        }
        String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
    }

    /// Per shard, the groups' summed wall time \[s\], and slowest / mean.
    pub fn shard_balance(&self) -> (Vec<(String, f64, usize)>, f64) {
        let mut by: std::collections::BTreeMap<String, (f64, usize)> = Default::default();
        for g in &self.groups {
            let e = by.entry(g.shard.clone()).or_default();
            e.0 += g.wall_s;
            e.1 += 1;
        }
        let v: Vec<(String, f64, usize)> = by.into_iter().map(|(k, (t, n))| (k, t, n)).collect();
        let mean = v.iter().map(|x| x.1).sum::<f64>() / v.len().max(1) as f64;
        let max = v.iter().map(|x| x.1).fold(0.0, f64::max);
        (v, if mean > 0.0 { max / mean } else { 1.0 })
    }
}
