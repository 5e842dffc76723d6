//! The study's cells (controller x family x delay x loss, and each over all families) and
//! its outputs: `cells.csv`, `study.json`, `runs.csv` and the heatmaps.

use super::{Manifest, StudyRun};
use crate::benchmark::median;
use crate::csv::{self, Column};
use crate::plots::heatmap::{Heatmap, percent};
use crate::sweep::plots::Metric;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// The family column of a cell over every family.
pub const ALL_FAMILIES: &str = "all";

/// One cell: the runs of one controller at one delay and loss, on one family or all.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    pub controller: String,
    pub family: String,
    pub sensing_delay_ms: f64,
    pub loss: f64,
    pub runs: usize,
    /// Share of runs with every robot in, settled and no contact.
    pub strict_success: f64,
    /// Share of runs with every robot in at the end (contact or not).
    pub all_in: f64,
    /// Share of runs with any contact.
    pub contact: f64,
    /// Contact events over the cell's runs.
    pub contacts: u64,
    /// Runs that reached consensus, and the median time they took (simulated seconds).
    pub consensus_runs: usize,
    pub median_time_to_consensus: Option<f64>,
}

fn cell(c: &str, family: &str, (d, l): (f64, f64), runs: &[&StudyRun]) -> Cell {
    let n = runs.len();
    let share =
        |f: fn(&StudyRun) -> bool| runs.iter().filter(|r| f(r)).count() as f64 / n.max(1) as f64;
    let times: Vec<f64> = runs.iter().filter_map(|r| r.time_to_consensus).collect();
    Cell {
        controller: c.to_string(),
        family: family.to_string(),
        sensing_delay_ms: d,
        loss: l,
        runs: n,
        strict_success: share(|r| r.strict_success),
        all_in: share(|r| r.all_in),
        contact: share(|r| r.contact),
        contacts: runs.iter().map(|r| r.contacts).sum(),
        consensus_runs: times.len(),
        median_time_to_consensus: median(times),
    }
}

/// Every cell, in order: controller, family (each, then [`ALL_FAMILIES`]), delay, loss.
pub fn cells(m: &Manifest, runs: &[StudyRun]) -> Vec<Cell> {
    let mut families: Vec<&str> = m.families.iter().map(|f| f.name()).collect();
    families.push(ALL_FAMILIES);
    let mut out = Vec::new();
    for c in &m.controllers {
        for f in &families {
            for &d in &m.sensing_delay_ms {
                for &l in &m.loss {
                    let mine: Vec<&StudyRun> = runs
                        .iter()
                        .filter(|r| {
                            &r.controller == c
                                && (*f == ALL_FAMILIES || r.family == *f)
                                && r.sensing_delay_ms == d
                                && r.loss == l
                        })
                        .collect();
                    out.push(cell(c, f, (d, l), &mine));
                }
            }
        }
    }
    out
}

/// `cells.csv`'s columns.
const CELL_COLUMNS: &[Column<Cell>] = &[
    ("controller", |c| c.controller.clone()),
    ("family", |c| c.family.clone()),
    ("sensing_delay_ms", |c| c.sensing_delay_ms.to_string()),
    ("loss", |c| c.loss.to_string()),
    ("runs", |c| c.runs.to_string()),
    ("strict_success", |c| c.strict_success.to_string()),
    ("all_in", |c| c.all_in.to_string()),
    ("contact", |c| c.contact.to_string()),
    ("contacts", |c| c.contacts.to_string()),
    ("consensus_runs", |c| c.consensus_runs.to_string()),
    ("median_time_to_consensus", |c| {
        csv::opt(c.median_time_to_consensus)
    }),
];

/// `runs.csv`'s columns.
const RUN_COLUMNS: &[Column<StudyRun>] = &[
    ("index", |r| r.index.to_string()),
    ("family", |r| r.family.clone()),
    ("map", |r| r.map.clone()),
    ("controller", |r| r.controller.clone()),
    ("sensing_delay_ms", |r| r.sensing_delay_ms.to_string()),
    ("loss", |r| r.loss.to_string()),
    ("class", |r| r.class.clone()),
    ("strict_success", |r| r.strict_success.to_string()),
    ("all_in", |r| r.all_in.to_string()),
    ("contact", |r| r.contact.to_string()),
    ("contacts", |r| r.contacts.to_string()),
    ("time_to_consensus", |r| csv::opt(r.time_to_consensus)),
    ("dropped_commands", |r| r.dropped_commands.to_string()),
    ("sim_time", |r| r.sim_time.to_string()),
];

/// `cells.csv`: one line per cell.
pub fn cells_csv(cells: &[Cell]) -> String {
    csv::table(CELL_COLUMNS, cells)
}

/// `runs.csv`: one line per run, in task order.
pub fn runs_csv(runs: &[StudyRun]) -> String {
    csv::table(RUN_COLUMNS, runs)
}

/// The file name of a controller's heatmap (`:` is not welcome in every file system).
pub fn heatmap_name(controller: &str) -> String {
    format!(
        "{}-{}.svg",
        Metric::StrictSuccess.stem(),
        controller.replace(':', "-")
    )
}

/// The conditions every heatmap states under its title.
fn conditions(m: &Manifest, runs: &[StudyRun], dt: f64) -> String {
    let lengths: Vec<String> = m
        .families
        .iter()
        .filter_map(|f| {
            runs.iter()
                .find(|r| r.family == f.name())
                .map(|r| format!("{} {} s", f.name(), r.sim_time))
        })
        .collect();
    let jitter = if m.jitter_ms > 0.0 {
        format!(" plus normal jitter {} ms", m.jitter_ms)
    } else {
        String::new()
    };
    format!(
        "{} maps per family ({}), seed {}; run length {}; dt {dt} s\nsensing delay fixed{jitter}; command loss {} (mean burst {} ticks), {} with a {} ms watchdog",
        m.count,
        m.families
            .iter()
            .map(|f| f.name())
            .collect::<Vec<_>>()
            .join(", "),
        m.seed,
        lengths.join(", "),
        m.loss_model.name(),
        m.burst_ticks,
        m.on_command_loss,
        m.command_timeout_ms
    )
}

/// The heatmap of one controller's strict success over all families.
pub fn heatmap(m: &Manifest, controller: &str, cells: &[Cell], subtitle: String) -> Heatmap {
    let value = |d: f64, l: f64| {
        cells
            .iter()
            .find(|c| {
                c.controller == controller
                    && c.family == ALL_FAMILIES
                    && c.sensing_delay_ms == d
                    && c.loss == l
            })
            .filter(|c| c.runs > 0)
            .map(|c| c.strict_success)
    };
    Heatmap {
        title: format!("{controller}: {}", Metric::StrictSuccess.title()),
        subtitle,
        x_label: "sensing delay (ms)".into(),
        columns: m.sensing_delay_ms.iter().map(|d| d.to_string()).collect(),
        y_label: "command loss".into(),
        rows: m.loss.iter().map(|l| l.to_string()).collect(),
        values: m
            .loss
            .iter()
            .map(|&l| m.sensing_delay_ms.iter().map(|&d| value(d, l)).collect())
            .collect(),
        range: (0.0, 1.0),
        format: percent,
    }
}

#[derive(Serialize)]
struct StudyJson<'a> {
    format: &'static str,
    manifest: &'a Manifest,
    loss_model: String,
    dt: f64,
    runs: usize,
    cells: &'a [Cell],
}

/// Writes `cells.csv`, `runs.csv`, `study.json` and one heatmap per controller into `out`.
pub fn write_outputs(
    m: &Manifest,
    out: &Path,
    runs: &[StudyRun],
    cells: &[Cell],
    dt: f64,
) -> Result<(), String> {
    let write = |name: &str, text: String| {
        let p = out.join(name);
        std::fs::write(&p, text).map_err(|e| format!("cannot write {}: {e}", p.display()))
    };
    write("cells.csv", cells_csv(cells))?;
    write("runs.csv", runs_csv(runs))?;
    let json = StudyJson {
        format: "rendezvous-study-robustness/1",
        manifest: m,
        loss_model: m.loss_model.meaning(m.burst_ticks),
        dt,
        runs: runs.len(),
        cells,
    };
    write(
        "study.json",
        serde_json::to_string_pretty(&json).expect("serialises") + "\n",
    )?;
    let subtitle = conditions(m, runs, dt);
    for c in &m.controllers {
        heatmap(m, c, cells, subtitle.clone()).write(&out.join(heatmap_name(c)))?;
    }
    Ok(())
}

/// The end table: one line per controller and cell over all families.
pub fn table(cells: &[Cell]) -> String {
    let mut s = String::from(
        "| controller | delay ms | loss | runs | strict success | all in | contact | median t consensus (s) |\n|---|---|---|---|---|---|---|---|\n",
    );
    for c in cells.iter().filter(|c| c.family == ALL_FAMILIES) {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            c.controller,
            c.sensing_delay_ms,
            c.loss,
            c.runs,
            percent(c.strict_success),
            percent(c.all_in),
            percent(c.contact),
            c.median_time_to_consensus
                .map_or("-".to_string(), |t| format!("{t:.1}"))
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The header names every column once, in order; a controller name with a comma stays in
    /// its column (quoted, as CSV requires); no median is an empty field.
    #[test]
    fn cells_csv_quotes_a_name_with_a_comma() {
        let c = Cell {
            controller: "kind:a,b".into(),
            family: ALL_FAMILIES.into(),
            sensing_delay_ms: 20.0,
            loss: 0.1,
            runs: 2,
            strict_success: 0.5,
            all_in: 1.0,
            contact: 0.0,
            contacts: 0,
            consensus_runs: 2,
            median_time_to_consensus: Some(12.5),
        };
        let none = Cell {
            median_time_to_consensus: None,
            ..c.clone()
        };
        let csv = cells_csv(&[c, none]);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines,
            [
                "controller,family,sensing_delay_ms,loss,runs,strict_success,all_in,contact,contacts,consensus_runs,median_time_to_consensus",
                "\"kind:a,b\",all,20,0.1,2,0.5,1,0,0,2,12.5",
                "\"kind:a,b\",all,20,0.1,2,0.5,1,0,0,2,",
            ]
        );
    }

    /// The heatmap is named and titled as the sweep's strict-success plots are.
    #[test]
    fn the_heatmap_takes_the_sweep_metric_name() {
        assert_eq!(
            heatmap_name("modified-nsb:paper"),
            "strict-success-modified-nsb-paper.svg"
        );
    }
}
