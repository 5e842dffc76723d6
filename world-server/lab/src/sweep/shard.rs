//! Sweeps split over many hosts: `--shard I/N` runs a stable slice of a sweep's points and
//! records, beside its `runs.csv`, what the merge needs (`shard.json`: the sweep's
//! definition and its hash, the shard, the point indices of its rows); `sweep merge` checks
//! that the shards belong to one sweep and cover each point once, and rebuilds the rows in
//! the unsharded order.

use crate::sweep::axes::{AxisDef, SweepSpec};
use crate::sweep::{Execution, Row, SweepError, shown_columns};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// The metadata file a shard writes into its output folder.
pub const SHARD_FILE: &str = "shard.json";
const FORMAT: &str = "rendezvous-sweep-shard/1";

/// `I/N`: shard `index` (1-based, as Slurm array task ids `--array=1-N` count) of `count`.
/// Point `k` (0-based, in the unsharded sweep's order) belongs to shard `k mod N + 1`, so a
/// point's shard depends on its index alone and every shard gets a share of every axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let usage = || format!("expected I/N, shard I (from 1) of N, e.g. 2/8; got {s:?}");
        let (i, n) = s.split_once('/').ok_or_else(usage)?;
        let index: usize = i.trim().parse().map_err(|_| usage())?;
        let count: usize = n.trim().parse().map_err(|_| usage())?;
        if count == 0 {
            return Err(format!("{s:?}: the shard count N must be at least 1"));
        }
        if index == 0 || index > count {
            return Err(format!(
                "{s:?}: the shard index I must be 1 to {count} (shards count from 1)"
            ));
        }
        Ok(Self { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// The indices of this shard's points among `total`, in order.
    pub fn points(&self, total: usize) -> Vec<usize> {
        (self.index - 1..total).step_by(self.count).collect()
    }
}

/// What makes two shards parts of one sweep; its hash names the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepDefinition {
    /// FNV-1a 64 of the scenario file's bytes (a shard elsewhere reads its own copy).
    pub scenario_digest: String,
    /// The settings every run shares (`--duration`, ..., and `--mode`/`--agents` when not
    /// lockstep in-process), as the code prints them.
    pub fixed: String,
    /// Every axis in expansion order, with its values.
    pub axes: Vec<AxisDef>,
}

impl SweepDefinition {
    pub fn new(spec: &SweepSpec, exec: &Execution, scenario_bytes: &[u8]) -> Self {
        Self {
            scenario_digest: format!("fnv1a64:{:016x}", fnv1a64(scenario_bytes)),
            fixed: format!("{:?}{}", spec.base, exec.fixed()),
            axes: spec.axes(),
        }
    }

    /// `fnv1a64:` and 16 hex digits over the definition's JSON.
    pub fn hash(&self) -> String {
        let json = serde_json::to_string(self).expect("a definition serialises");
        format!("fnv1a64:{:016x}", fnv1a64(json.as_bytes()))
    }

    /// What differs from `other`, in words.
    fn difference(&self, other: &Self) -> String {
        if self.scenario_digest != other.scenario_digest {
            return "the scenario files differ".into();
        }
        if self.fixed != other.fixed {
            return format!(
                "the fixed settings differ: {} vs {}",
                self.fixed, other.fixed
            );
        }
        let axis = self.axes.iter().zip(&other.axes).find(|(a, b)| a != b);
        match axis {
            Some((a, b)) => format!(
                "axis {}: [{}] vs [{}]",
                a.column,
                a.values.join(","),
                b.values.join(",")
            ),
            None => "their axes differ".into(),
        }
    }
}

fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// `shard.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ShardMeta {
    pub format: String,
    /// The scenario file as given on the command line (for people; the hash covers its bytes).
    pub scenario: String,
    pub sweep_hash: String,
    pub definition: SweepDefinition,
    pub shard: Shard,
    /// Points of the whole sweep.
    pub total_points: usize,
    /// The points of this shard, in the order of its `runs.csv` rows.
    pub points: Vec<usize>,
}

impl ShardMeta {
    pub fn new(scenario: &Path, definition: SweepDefinition, shard: Shard, total: usize) -> Self {
        Self {
            format: FORMAT.into(),
            scenario: scenario.display().to_string(),
            sweep_hash: definition.hash(),
            definition,
            shard,
            total_points: total,
            points: shard.points(total),
        }
    }

    pub fn write(&self, dir: &Path) -> Result<(), String> {
        let path = dir.join(SHARD_FILE);
        let json = serde_json::to_string_pretty(self).expect("metadata serialises");
        std::fs::write(&path, json + "\n")
            .map_err(|e| format!("cannot write {}: {e}", path.display()))
    }
}

/// One shard folder as read back.
struct ShardDir {
    dir: PathBuf,
    meta: ShardMeta,
    /// `runs.csv`'s header and records, cells as written.
    header: Vec<String>,
    records: Vec<Vec<String>>,
}

impl ShardDir {
    fn read(dir: &Path) -> Result<Self, SweepError> {
        let bad = |what: String| SweepError::Refused(format!("{}: {what}", dir.display()));
        let meta_path = dir.join(SHARD_FILE);
        let text = std::fs::read_to_string(&meta_path).map_err(|e| {
            bad(format!(
                "no readable {SHARD_FILE} ({e}): not the output of `sweep --shard`"
            ))
        })?;
        let meta: ShardMeta = serde_json::from_str(&text)
            .map_err(|e| bad(format!("{SHARD_FILE} is not a shard's metadata: {e}")))?;
        if meta.format != FORMAT {
            return Err(bad(format!(
                "{SHARD_FILE} has format {:?}, this build reads {FORMAT:?}",
                meta.format
            )));
        }
        let csv = std::fs::read_to_string(dir.join("runs.csv"))
            .map_err(|e| bad(format!("cannot read runs.csv: {e}")))?;
        let mut records = records(&csv).into_iter();
        let header = records.next().unwrap_or_default();
        let records: Vec<Vec<String>> = records.collect();
        if records.len() != meta.points.len() {
            return Err(bad(format!(
                "runs.csv has {} rows but {SHARD_FILE} lists {} points",
                records.len(),
                meta.points.len()
            )));
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            meta,
            header,
            records,
        })
    }

    fn name(&self) -> String {
        format!("{} (shard {})", self.dir.display(), self.meta.shard)
    }

    /// The shard's rows with their point indices.
    fn rows(&self) -> Result<Vec<(usize, Row)>, SweepError> {
        let columns = shown_columns(&self.meta.definition.axes);
        let bad =
            |what: String| SweepError::Refused(format!("{}/runs.csv: {what}", self.dir.display()));
        if self.header.len() < columns.len() || self.header[..columns.len()] != columns[..] {
            return Err(bad(format!("its header does not start with {columns:?}")));
        }
        let mut out = Vec::new();
        for (n, (&k, rec)) in self.meta.points.iter().zip(&self.records).enumerate() {
            if rec.len() != self.header.len() {
                return Err(bad(format!(
                    "row {} has {} cells, the header {}",
                    n + 1,
                    rec.len(),
                    self.header.len()
                )));
            }
            let (swept, rest) = rec.split_at(columns.len());
            let swept = columns
                .iter()
                .map(|c| c.to_string())
                .zip(swept.iter().cloned());
            let cells: BTreeMap<String, String> = self.header[columns.len()..]
                .iter()
                .cloned()
                .zip(rest.iter().cloned())
                .collect();
            let row =
                Row::new(swept.collect(), cells).map_err(|e| bad(format!("row {}: {e}", n + 1)))?;
            out.push((k, row));
        }
        Ok(out)
    }
}

/// Splits CSV text into records of cells, kept as written (quotes and all), so that merged
/// rows are byte for byte the shards' rows.
fn records(text: &str) -> Vec<Vec<String>> {
    let (mut out, mut rec) = (Vec::new(), Vec::new());
    let (mut start, mut quoted) = (0, false);
    for (i, ch) in text.char_indices() {
        match ch {
            '"' => quoted = !quoted,
            ',' if !quoted => {
                rec.push(text[start..i].to_string());
                start = i + 1;
            }
            '\n' if !quoted => {
                rec.push(text[start..i].to_string());
                out.push(std::mem::take(&mut rec));
                start = i + 1;
            }
            _ => {}
        }
    }
    if start < text.len() {
        rec.push(text[start..].to_string());
        out.push(rec);
    }
    out
}

/// Shards merged back into one sweep.
pub struct Merged {
    pub definition: SweepDefinition,
    /// Rows in the unsharded sweep's order.
    pub rows: Vec<Row>,
    pub total_points: usize,
    /// Points no shard held (only with `allow_missing`).
    pub missing: Vec<usize>,
}

/// Reads shard folders and merges them; refuses shards of different sweeps, a point held by
/// two shards and (unless `allow_missing`) points no shard holds.
pub fn merge(dirs: &[PathBuf], allow_missing: bool) -> Result<Merged, SweepError> {
    let shards = dirs
        .iter()
        .map(|d| ShardDir::read(d))
        .collect::<Result<Vec<_>, _>>()?;
    let first = shards
        .first()
        .ok_or_else(|| SweepError::Refused("sweep merge needs at least one folder".into()))?;
    for s in &shards[1..] {
        if s.meta.sweep_hash != first.meta.sweep_hash {
            return Err(SweepError::Refused(format!(
                "{} is a shard of another sweep than {} ({}; sweep {} vs {})",
                s.name(),
                first.name(),
                first.meta.definition.difference(&s.meta.definition),
                s.meta.sweep_hash,
                first.meta.sweep_hash,
            )));
        }
    }
    let total = first.meta.total_points;
    let missing = check_cover(&shards, total)?;
    if !missing.is_empty() && !allow_missing {
        return Err(SweepError::Refused(missing_message(
            &shards, &missing, total,
        )));
    }
    let mut rows = Vec::new();
    for s in &shards {
        rows.extend(s.rows()?);
    }
    rows.sort_by_key(|(k, _)| *k);
    Ok(Merged {
        definition: first.meta.definition.clone(),
        rows: rows.into_iter().map(|(_, r)| r).collect(),
        total_points: total,
        missing,
    })
}

/// Every point at most once and inside the sweep; returns the points no shard holds.
fn check_cover(shards: &[ShardDir], total: usize) -> Result<Vec<usize>, SweepError> {
    let mut owner: Vec<Option<&ShardDir>> = vec![None; total];
    for s in shards {
        for &k in &s.meta.points {
            let slot = owner.get_mut(k).ok_or_else(|| {
                SweepError::Refused(format!(
                    "{} lists point {k}, but the sweep has {total} points",
                    s.name()
                ))
            })?;
            if let Some(other) = slot.replace(s) {
                return Err(SweepError::Refused(format!(
                    "point {k} is in two shards: {} and {} (each shard once, please)",
                    other.name(),
                    s.name()
                )));
            }
        }
    }
    Ok((0..total).filter(|&k| owner[k].is_none()).collect())
}

/// "3 of 12 points are missing (2, 5, 8, 11); not given: shard 3/3".
fn missing_message(shards: &[ShardDir], missing: &[usize], total: usize) -> String {
    let shown: Vec<String> = missing.iter().take(12).map(usize::to_string).collect();
    let more = if missing.len() > shown.len() {
        ", ..."
    } else {
        ""
    };
    let mut s = format!(
        "{} of {total} points are missing ({}{more})",
        missing.len(),
        shown.join(", ")
    );
    let count = shards[0].meta.shard.count;
    if shards.iter().all(|d| d.meta.shard.count == count) {
        let absent: Vec<String> = (1..=count)
            .filter(|i| shards.iter().all(|d| d.meta.shard.index != *i))
            .map(|i| format!("{i}/{count}"))
            .collect();
        if !absent.is_empty() {
            s += &format!("; not given: shard {}", absent.join(", "));
        }
    }
    s + " (--allow-missing merges what is there)"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_specs_parse_and_refuse() {
        assert_eq!("2/3".parse::<Shard>(), Ok(Shard { index: 2, count: 3 }));
        for bad in ["3/2", "0/0", "0/3", "x", "1/", "/2", "1/2/3", "-1/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        assert!("0/0".parse::<Shard>().unwrap_err().contains("at least 1"));
        assert!("3/2".parse::<Shard>().unwrap_err().contains("1 to 2"));
    }

    #[test]
    fn shards_partition_the_points_by_index() {
        let total = 10;
        let mut all: Vec<usize> = (1..=3)
            .flat_map(|i| Shard { index: i, count: 3 }.points(total))
            .collect();
        assert_eq!(Shard { index: 2, count: 3 }.points(total), [1, 4, 7]);
        all.sort();
        assert_eq!(all, (0..total).collect::<Vec<_>>());
        assert!(Shard { index: 5, count: 8 }.points(3).is_empty());
    }

    #[test]
    fn csv_records_keep_quoted_cells_whole() {
        let r = records("a,b\n\"x,\"\"y\"\"\n\",2\n");
        assert_eq!(r, [vec!["a", "b"], vec!["\"x,\"\"y\"\"\n\"", "2"]]);
    }
}
