//! `world-server sweep`: one scenario over controllers, seeds, faults and sensing ranges
//! (every combination, `lab/sweep_axes.rs`), in-process and lockstep, several runs at once;
//! `runs.csv` with one row per run, SVG plots (`lab/sweep_plots.rs`) and a table. A shard
//! (`lab/shard.rs`) runs a slice of the points; its rows merge back into the same outputs.

pub mod axes;
pub mod plots;
pub mod shard;

use crate::benchmark::run_in_process;
use crate::sweep::axes::{AxisDef, SweepSpec, swept_cells};
use crate::sweep::plots::{consensus_plot, share_by, share_plot};
use rendezvous_engine::scenario::{Scenario, ScenarioError};
use rendezvous_engine::sim::classify::Outcome;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;
use std::str::FromStr;

/// What stops a sweep or a merge: a scenario or point that cannot run, or shard folders
/// that do not make one sweep (both bad input, exit 2).
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("{0}")]
    Refused(String),
}

/// Parses `1..20` (inclusive) or `1,2,7`.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>, String> {
    if let Some((a, b)) = s.split_once("..") {
        let a: u64 = a
            .trim()
            .parse()
            .map_err(|_| format!("bad seed range {s:?}"))?;
        let b: u64 = b
            .trim_start_matches('=')
            .trim()
            .parse()
            .map_err(|_| format!("bad seed range {s:?}"))?;
        if b < a || b - a > 100_000 {
            return Err(format!(
                "seed range {s:?} must go up and hold at most 100000 seeds"
            ));
        }
        Ok((a..=b).collect())
    } else {
        s.split(',')
            .map(|x| x.trim().parse().map_err(|_| format!("bad seed {x:?}")))
            .collect()
    }
}

/// What the table and the plots read of a run, parsed from its `runs.csv` cells (so an
/// unsharded sweep and a merge of shards read the very same values).
#[derive(Debug, Clone, PartialEq)]
pub struct RowStats {
    /// The benchmark's success: every robot in and settled, no contact.
    pub success: bool,
    pub all_reached: bool,
    pub settled: bool,
    /// Robot-obstacle and robot-robot collision ticks.
    pub contacts: u64,
    pub times: RowTimes,
}

/// A run's times, in simulated seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct RowTimes {
    pub to_settle: Option<f64>,
    pub to_consensus: Option<f64>,
    /// How long the run went.
    pub run: f64,
}

impl RowStats {
    fn from_cells(cells: &BTreeMap<String, String>) -> Result<Self, String> {
        let text = |k: &str| {
            cells
                .get(k)
                .map(String::as_str)
                .ok_or_else(|| format!("no column {k}"))
        };
        fn parse<T: FromStr>(k: &str, s: &str) -> Result<T, String> {
            s.parse()
                .map_err(|_| format!("column {k}: bad value {s:?}"))
        }
        let num = |k: &str| text(k).and_then(|s| parse::<f64>(k, s));
        let opt = |k: &str| match text(k)? {
            "" => Ok(None),
            s => parse::<f64>(k, s).map(Some),
        };
        let flag = |k: &str| text(k).and_then(|s| parse::<bool>(k, s));
        let count = |k: &str| text(k).and_then(|s| parse::<u64>(k, s));
        Ok(Self {
            success: text("outcome")? == Outcome::Success.name(),
            all_reached: flag("all_reached")?,
            settled: flag("settled")?,
            contacts: count("collisions.robot_obstacle")? + count("collisions.robot_robot")?,
            times: RowTimes {
                to_settle: opt("time_to_settle")?,
                to_consensus: opt("time_to_consensus")?,
                run: num("sim_time")?,
            },
        })
    }
}

/// A finished run: its swept columns and every scalar of its summary, as `runs.csv` holds them.
#[derive(Debug, Clone)]
pub struct Row {
    /// The swept columns the sweep shows, in order (`controller` first), as written.
    pub swept: Vec<(String, String)>,
    /// Every scalar summary field, `dotted.name -> cell` (CSV-quoted where needed).
    pub cells: BTreeMap<String, String>,
    pub stats: RowStats,
}

impl Row {
    pub fn new(
        swept: Vec<(String, String)>,
        cells: BTreeMap<String, String>,
    ) -> Result<Self, String> {
        let stats = RowStats::from_cells(&cells)?;
        Ok(Self {
            swept,
            cells,
            stats,
        })
    }

    /// The controller variant's label.
    pub fn controller(&self) -> &str {
        self.value("controller").unwrap_or("")
    }

    /// A swept column's value.
    pub fn value(&self, column: &str) -> Option<&str> {
        self.swept
            .iter()
            .find(|(c, _)| c == column)
            .map(|(_, v)| v.as_str())
    }
}

/// Runs the points `points` (indices into the full expansion) of the sweep; every point is
/// checked first (bad values are refused before anything runs).
pub fn run_sweep(
    path: &Path,
    spec: &SweepSpec,
    points: &[usize],
    jobs: usize,
    progress: bool,
) -> Result<Vec<Row>, SweepError> {
    let scenarios = points
        .iter()
        .map(|&k| Scenario::load(path, &spec.overrides(k)))
        .collect::<Result<Vec<_>, _>>()?;
    let label = |sc: &Scenario| format!("{} seed {}", sc.controller.kind.name(), sc.seed);
    let summaries = crate::pool::parallel_map(&scenarios, jobs, progress, label, run_in_process);
    let axes = spec.axes();
    let columns = shown_columns(&axes);
    scenarios
        .iter()
        .zip(summaries)
        .map(|(sc, summary)| {
            let swept = swept_cells(sc)
                .into_iter()
                .filter(|(c, _)| columns.contains(c))
                .map(|(c, v)| (c.to_string(), v))
                .collect();
            let mut cells = BTreeMap::new();
            let json = serde_json::to_value(&summary).expect("summaries serialise");
            flatten("", &json, &mut cells);
            // Only a summary that lost a field the table reads (a bug) ends up here.
            Row::new(swept, cells).map_err(|e| SweepError::Refused(format!("summary: {e}")))
        })
        .collect()
}

/// Every scalar of a summary as `dotted.name -> value` (the per-robot list is left out).
fn flatten(prefix: &str, v: &Value, out: &mut BTreeMap<String, String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                if k == "per_robot" {
                    continue;
                }
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, x, out);
            }
        }
        Value::Array(_) => {
            out.insert(prefix.to_string(), csv_field(&v.to_string()));
        }
        Value::Null => {
            out.insert(prefix.to_string(), String::new());
        }
        Value::String(s) => {
            out.insert(prefix.to_string(), csv_field(s));
        }
        other => {
            out.insert(prefix.to_string(), other.to_string());
        }
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `runs.csv`: the swept columns the axes show, then every summary field (the union over the
/// rows, sorted).
pub fn csv(axes: &[AxisDef], rows: &[Row]) -> String {
    // The swept columns come first; the summary's own `controller` and `seed` say the same.
    let mut keys: Vec<&String> = rows
        .iter()
        .flat_map(|r| r.cells.keys())
        .filter(|k| *k != "controller" && *k != "seed")
        .collect();
    keys.sort();
    keys.dedup();
    let columns = shown_columns(axes);
    let mut s = columns.join(",");
    for k in &keys {
        let _ = write!(s, ",{k}");
    }
    s.push('\n');
    for r in rows {
        let values: Vec<&str> = columns.iter().map(|c| r.value(c).unwrap_or("")).collect();
        s.push_str(&values.join(","));
        for k in &keys {
            let _ = write!(s, ",{}", r.cells.get(*k).map_or("", String::as_str));
        }
        s.push('\n');
    }
    s
}

/// The swept columns of `runs.csv`, in order.
pub fn shown_columns(axes: &[AxisDef]) -> Vec<&str> {
    axes.iter()
        .filter(|a| a.has_column())
        .map(|a| a.column.as_str())
        .collect()
}

/// Writes `runs.csv` and the plots into `dir`; returns the files written.
pub fn write_outputs(dir: &Path, rows: &[Row], axes: &[AxisDef]) -> Result<Vec<String>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let mut files = vec!["runs.csv".to_string()];
    std::fs::write(dir.join("runs.csv"), csv(axes, rows)).map_err(|e| e.to_string())?;
    for a in axes.iter().filter(|a| a.has_plot()) {
        let file = format!("all-in-vs-{}.svg", a.column);
        share_plot(&share_by(rows, &a.column), &a.column, &dir.join(&file))?;
        files.push(file);
    }
    consensus_plot(rows, &dir.join("time-to-consensus.svg"))?;
    files.push("time-to-consensus.svg".into());
    Ok(files)
}

/// The table printed at the end, per controller: successful runs ([`RowStats::success`]), runs with
/// every robot in (settled or not), settled runs, contacts and the median settle time.
pub fn table(rows: &[Row]) -> String {
    /// Per controller: successes, runs, all in, settled, contacts, settle times.
    type Tally = (usize, usize, usize, usize, u64, Vec<f64>);
    let mut by: BTreeMap<&str, Tally> = BTreeMap::new();
    for r in rows {
        let e = by.entry(r.controller()).or_default();
        e.0 += r.stats.success as usize;
        e.1 += 1;
        e.2 += r.stats.all_reached as usize;
        e.3 += r.stats.settled as usize;
        e.4 += r.stats.contacts;
        e.5.extend(r.stats.times.to_settle);
    }
    let mut s = String::from(
        "| controller | runs | success (in, settled, no contact) | all robots in | settled | contacts | median time to settle |\n|---|---|---|---|---|---|---|\n",
    );
    for (c, (ok, n, all_in, settled, contacts, mut settle)) in by {
        settle.sort_by(f64::total_cmp);
        let median = settle
            .get(settle.len() / 2)
            .map_or("-".into(), |t| format!("{t:.1} s"));
        let _ = writeln!(
            s,
            "| {c} | {n} | {ok} ({:.0}%) | {all_in} | {settled} | {contacts} | {median} |",
            100.0 * ok as f64 / n as f64
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds() {
        assert_eq!(parse_seeds("1..4").unwrap(), vec![1, 2, 3, 4]);
        assert_eq!(parse_seeds("3,5").unwrap(), vec![3, 5]);
        assert!(parse_seeds("4..1").is_err());
    }
}
