//! Shards: the longest-processing-time assignment of a study's groups to `N`
//! shards over their estimated costs, the same on every machine; `--shard I/N`.

use super::file::{Group, Study};
use super::{err, StudyError};

impl Study {
    /// The groups of shard `index` of `count`: the longest-processing-time
    /// assignment (costliest group first, to the least-loaded shard; ties to the
    /// lower index), in study order.
    pub fn shard(&self, index: usize, count: usize) -> Vec<&Group> {
        let mut order: Vec<&Group> = self.groups.iter().collect();
        order.sort_by(|a, b| b.cost.total_cmp(&a.cost).then(a.index.cmp(&b.index)));
        let mut load = vec![0.0f64; count];
        let mut mine = Vec::new();
        for g in order {
            let (best, _) = load
                .iter()
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(b.1).then(a.0.cmp(&b.0)))
                .expect("count ≥ 1");
            load[best] += g.cost;
            if best == index {
                mine.push(g);
            }
        }
        mine.sort_by_key(|g| g.index);
        mine
    }
}

/// The most shards a study is split into.
pub const MAX_SHARDS: usize = 100_000;

/// `I/N` of `--shard`: `0 ≤ I < N ≤` [`MAX_SHARDS`].
pub fn parse_shard(text: &str) -> Result<(usize, usize), StudyError> {
    let bad = || {
        err(format!(
            "--shard `{text}`: give I/N with 0 ≤ I < N (e.g. 0/4 … 3/4; Slurm: $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT with --array=0-(N−1))"
        ))
    };
    let (i, n) = text.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad());
    }
    if n > MAX_SHARDS {
        return Err(err(format!(
            "--shard `{text}`: at most {MAX_SHARDS} shards (a shard is at least one vehicle × cycle group)"
        )));
    }
    Ok((i, n))
}
