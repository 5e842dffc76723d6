//! `world-server sweep`: one scenario over controllers, seeds, faults and sensing ranges
//! (every combination, `axes.rs`), in-process and lockstep by default, or realtime and with
//! agent processes ([`Execution`]), several runs at once; `runs.csv` with one row per run,
//! `cells.csv` and the end table with one line per point over its seeds (`points.rs`), and
//! SVG plots chosen by what varies (`plots.rs`). A shard (`shard.rs`) runs a slice of the
//! points; its rows merge back into the same outputs.

pub mod axes;
pub mod execution;
pub mod plots;
pub mod points;
pub mod shard;

use crate::sweep::axes::{AxisDef, SweepSpec, swept_cells};
pub use crate::sweep::execution::Execution;
use crate::sweep::plots::{Metric, consensus_plot};
use crate::sweep::points::{Conditions, cells_csv, points};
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
    /// A run that could not be made (agents that did not start): exit 1.
    #[error("{0}")]
    Run(String),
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
    /// Strict success, the benchmarks' and the study's one definition: the run's outcome is
    /// [`Outcome::Success`] (every robot in and settled, no contact).
    pub strict_success: bool,
    pub all_reached: bool,
    pub settled: bool,
    /// Robot-obstacle and robot-robot contact events (`collisions.*`).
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
    /// Any contact, robot-robot or robot-obstacle (the study's `contact`).
    pub fn contact(&self) -> bool {
        self.contacts > 0
    }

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
            strict_success: text("outcome")? == Outcome::Success.name(),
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
    exec: &Execution,
    points: &[usize],
    jobs: usize,
    progress: bool,
) -> Result<Vec<Row>, SweepError> {
    let scenarios = points
        .iter()
        .map(|&k| Scenario::load(path, &spec.overrides(k)).map(|sc| (k, sc)))
        .collect::<Result<Vec<_>, _>>()?;
    let label =
        |(_, sc): &(usize, Scenario)| format!("{} seed {}", sc.controller.kind.name(), sc.seed);
    let results = crate::pool::parallel_map(&scenarios, jobs, progress, label, |(k, sc)| {
        exec.run(sc, *k)
    });
    let axes = spec.axes();
    let columns = shown_columns(&axes);
    scenarios
        .iter()
        .zip(results)
        .map(|((k, sc), summary)| {
            let summary = summary.map_err(|e| {
                SweepError::Run(format!(
                    "point {k} ({} seed {}): {e}",
                    sc.controller.kind.name(),
                    sc.seed
                ))
            })?;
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
            out.insert(prefix.to_string(), crate::csv::field(&v.to_string()));
        }
        Value::Null => {
            out.insert(prefix.to_string(), String::new());
        }
        Value::String(s) => {
            out.insert(prefix.to_string(), crate::csv::field(s));
        }
        other => {
            out.insert(prefix.to_string(), other.to_string());
        }
    }
}

/// `runs.csv`: the swept columns the axes show, the outcomes the plots count ([`Metric`]:
/// `strict_success`, `all_in`, `contact`), then every summary field (the union over the rows,
/// sorted).
pub fn csv(axes: &[AxisDef], rows: &[Row]) -> String {
    // The swept columns come first; the summary's own `controller` and `seed` say the same.
    // The outcome columns are written from each row's stats (a merge reads them back in
    // its cells, and writes them again from the stats).
    let judged: Vec<&str> = Metric::ALL.iter().map(|m| m.column()).collect();
    let mut keys: Vec<&String> = rows
        .iter()
        .flat_map(|r| r.cells.keys())
        .filter(|k| *k != "controller" && *k != "seed" && !judged.contains(&k.as_str()))
        .collect();
    keys.sort();
    keys.dedup();
    let columns = shown_columns(axes);
    let mut s = columns.join(",");
    for k in &judged {
        let _ = write!(s, ",{k}");
    }
    for k in &keys {
        let _ = write!(s, ",{k}");
    }
    s.push('\n');
    for r in rows {
        let values: Vec<&str> = columns.iter().map(|c| r.value(c).unwrap_or("")).collect();
        s.push_str(&values.join(","));
        for m in Metric::ALL {
            let _ = write!(s, ",{}", m.of(&r.stats));
        }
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

/// The controllers of `rows`, in order of first appearance.
fn controllers(rows: &[Row]) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for r in rows {
        if !v.iter().any(|c| c == r.controller()) {
            v.push(r.controller().to_string());
        }
    }
    v
}

/// Writes `runs.csv`, `cells.csv` and the plots into `dir`; returns the files written.
pub fn write_outputs(dir: &Path, rows: &[Row], axes: &[AxisDef]) -> Result<Vec<String>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let write = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(|e| format!("cannot write {}: {e}", p.display()))
    };
    let cond = Conditions::of(rows);
    write("runs.csv", csv(axes, rows))?;
    write("cells.csv", cells_csv(&points(rows, axes), &cond))?;
    let mut files = vec!["runs.csv".to_string(), "cells.csv".to_string()];
    for plot in plots::select(axes, &controllers(rows)) {
        plots::draw(&plot, rows, axes, &cond, dir)?;
        files.push(plot.file());
    }
    consensus_plot(rows, &cond, &dir.join("time-to-consensus.svg"))?;
    files.push("time-to-consensus.svg".into());
    Ok(files)
}

/// The table printed at the end: the run conditions, then one line per point (controller
/// and the values of the varying axes, in their units) over its seeds: strict success
/// ([`RowStats::strict_success`]), every robot in, contact, contact events and the median
/// settle time; every run is a row of `runs.csv`.
pub fn table(rows: &[Row], axes: &[AxisDef]) -> String {
    points::table(&points(rows, axes), &Conditions::of(rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row as `runs.csv` would hold it: swept `controller`, `seed`, `noise`.
    pub(crate) fn row(controller: &str, seed: u64, noise: &str, outcome: &str) -> Row {
        let mut cells: BTreeMap<String, String> = [
            ("scenario", "fig7"),
            ("dt", "0.01"),
            ("mode", "lockstep"),
            ("agents", "in-process"),
            ("outcome", outcome),
            ("settled", "false"),
            ("time_to_settle", ""),
            ("time_to_consensus", "12.5"),
            ("sim_time", "20"),
            ("collisions.robot_robot", "0"),
            ("collisions.robot_obstacle", "0"),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        let arrived = outcome == "success" || outcome == "not-settled" || outcome == "contact";
        cells.insert("all_reached".into(), arrived.to_string());
        if outcome == "contact" {
            cells.insert("collisions.robot_robot".into(), "3".into());
        }
        if outcome == "success" {
            cells.insert("settled".into(), "true".into());
            cells.insert("time_to_settle".into(), "15".into());
        }
        let swept = [
            ("controller", controller.to_string()),
            ("seed", seed.to_string()),
            ("noise", noise.to_string()),
        ]
        .into_iter()
        .map(|(c, v)| (c.to_string(), v))
        .collect();
        Row::new(swept, cells).unwrap()
    }

    pub(crate) fn axes() -> Vec<AxisDef> {
        let spec = SweepSpec {
            seeds: vec![1, 2],
            faults: crate::sweep::axes::FaultAxes {
                noise: vec![0.0, 0.1],
                ..Default::default()
            },
            ..SweepSpec::default()
        };
        spec.axes()
            .into_iter()
            .filter(|a| ["controller", "seed", "noise"].contains(&a.column.as_str()))
            .collect()
    }

    /// `strict_success`, `all_in` and `contact` are columns of their own after the swept
    /// ones: strict success is the outcome `success` only, a run in with contact is all in
    /// and contact but no strict success; a merge reading the file back writes it the same.
    #[test]
    fn runs_csv_has_the_outcome_columns() {
        let rows = vec![
            row("robust-nsb", 1, "0", "success"),
            row("robust-nsb", 2, "0", "contact"),
            row("robust-nsb", 1, "0.1", "not-settled"),
            row("robust-nsb", 2, "0.1", "deadlock"),
        ];
        let text = csv(&axes(), &rows);
        let lines: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
        assert_eq!(
            lines[0][..6],
            [
                "controller",
                "seed",
                "noise",
                "strict_success",
                "all_in",
                "contact"
            ]
        );
        assert_eq!(lines[0].iter().filter(|c| **c == "all_in").count(), 1);
        let judged: Vec<&[&str]> = lines[1..].iter().map(|l| &l[3..6]).collect();
        assert_eq!(
            judged,
            [
                ["true", "true", "false"],
                ["false", "true", "true"],
                ["false", "true", "false"],
                ["false", "false", "false"],
            ]
        );
        // Read back as a merge does: every cell after the swept columns, outcomes included.
        let header = &lines[0];
        let again: Vec<Row> = lines[1..]
            .iter()
            .map(|l| {
                let swept = header[..3]
                    .iter()
                    .zip(&l[..3])
                    .map(|(c, v)| (c.to_string(), v.to_string()))
                    .collect();
                let cells = header[3..]
                    .iter()
                    .zip(&l[3..])
                    .map(|(c, v)| (c.to_string(), v.to_string()))
                    .collect();
                Row::new(swept, cells).unwrap()
            })
            .collect();
        assert_eq!(csv(&axes(), &again), text);
    }

    #[test]
    fn seeds() {
        assert_eq!(parse_seeds("1..4").unwrap(), vec![1, 2, 3, 4]);
        assert_eq!(parse_seeds("3,5").unwrap(), vec![3, 5]);
        assert!(parse_seeds("4..1").is_err());
    }
}
