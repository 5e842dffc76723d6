//! `sweep`'s SVG plots, chosen by what the sweep varies ([`select`]) so that no swept axis
//! is averaged away unseen: with one plotted axis, each outcome's share against it, one line
//! per controller; with two or more, one heatmap per controller and outcome for each pair
//! of axes (the axes outside a pair, and any other varying column, are named in the
//! subtitle as averaged over). Both are drawn through the lab's shared plots
//! (`plots/lines.rs`, `plots/heatmap.rs`), the heatmap the robustness study draws. They
//! read [`Row`]s only, so a merged sweep draws the same plots as an unsharded one.

use crate::plots::file_safe;
use crate::plots::heatmap::{Heatmap, percent};
use crate::plots::lines::{Lines, Series};
use crate::sweep::axes::{AxisDef, When, axis_title, value_label};
use crate::sweep::points::{Conditions, distinct_values, varying};
use crate::sweep::{Row, RowStats};
use std::collections::BTreeMap;
use std::path::Path;

/// What a plot counts: the three outcomes, each a column of `runs.csv` and `cells.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    StrictSuccess,
    AllIn,
    Contact,
}

impl Metric {
    pub const ALL: [Metric; 3] = [Metric::StrictSuccess, Metric::AllIn, Metric::Contact];

    /// Its column in `runs.csv` and `cells.csv`.
    pub fn column(self) -> &'static str {
        match self {
            Metric::StrictSuccess => "strict_success",
            Metric::AllIn => "all_in",
            Metric::Contact => "contact",
        }
    }

    /// How its plot files begin.
    pub fn stem(self) -> &'static str {
        match self {
            Metric::StrictSuccess => "strict-success",
            Metric::AllIn => "all-in",
            Metric::Contact => "contact",
        }
    }

    /// Its name and meaning, as titles and README say it.
    pub fn title(self) -> &'static str {
        match self {
            Metric::StrictSuccess => "strict success (every robot in, settled, no contact)",
            Metric::AllIn => "all in (every robot in at the end, contact or not)",
            Metric::Contact => "contact (any robot-robot or robot-obstacle contact)",
        }
    }

    pub fn of(self, s: &RowStats) -> bool {
        match self {
            Metric::StrictSuccess => s.strict_success,
            Metric::AllIn => s.all_reached,
            Metric::Contact => s.contact(),
        }
    }
}

/// One plot a sweep draws.
#[derive(Debug, Clone, PartialEq)]
pub enum Plot {
    /// `metric`'s share against `axis`, one line per controller.
    Lines { metric: Metric, axis: String },
    /// `controller`'s share of `metric`, `across` as columns and `down` as rows.
    Heatmap {
        metric: Metric,
        controller: String,
        across: String,
        down: String,
    },
}

impl Plot {
    /// Its file name in the sweep's folder.
    pub fn file(&self) -> String {
        match self {
            Plot::Lines { metric, axis } => format!("{}-vs-{axis}.svg", metric.stem()),
            Plot::Heatmap {
                metric,
                controller,
                across,
                down,
            } => format!(
                "{}-{}-{across}-x-{down}.svg",
                metric.stem(),
                file_safe(controller)
            ),
        }
    }
}

/// The axes the plots are drawn against: every plottable axis swept over more than one
/// value, or, when none is, those always plotted (`sensing_delay_ticks`).
pub fn plotted_axes(axes: &[AxisDef]) -> Vec<&AxisDef> {
    let swept: Vec<&AxisDef> = axes
        .iter()
        .filter(|a| a.plot_when != When::Never && a.values.len() > 1)
        .collect();
    if swept.is_empty() {
        axes.iter().filter(|a| a.has_plot()).collect()
    } else {
        swept
    }
}

/// The plots of a sweep over `axes` with these controllers: lines for one plotted axis, a
/// heatmap per controller, metric and pair of axes for more.
pub fn select(axes: &[AxisDef], controllers: &[String]) -> Vec<Plot> {
    let plotted: Vec<&str> = plotted_axes(axes)
        .into_iter()
        .map(|a| a.column.as_str())
        .collect();
    let mut out = Vec::new();
    if let [axis] = plotted[..] {
        for metric in Metric::ALL {
            out.push(Plot::Lines {
                metric,
                axis: axis.to_string(),
            });
        }
        return out;
    }
    for (i, across) in plotted.iter().enumerate() {
        for down in &plotted[i + 1..] {
            for c in controllers {
                for metric in Metric::ALL {
                    out.push(Plot::Heatmap {
                        metric,
                        controller: c.clone(),
                        across: across.to_string(),
                        down: down.to_string(),
                    });
                }
            }
        }
    }
    out
}

/// Draws `plot` from `rows` into `dir`.
pub fn draw(
    plot: &Plot,
    rows: &[Row],
    axes: &[AxisDef],
    cond: &Conditions,
    dir: &Path,
) -> Result<(), String> {
    let path = dir.join(plot.file());
    match plot {
        Plot::Lines { metric, axis } => lines(*metric, axis, rows, cond).write(&path),
        Plot::Heatmap {
            metric,
            controller,
            across,
            down,
        } => {
            let (across, down) = (across.as_str(), down.as_str());
            let mine: Vec<&Row> = rows
                .iter()
                .filter(|r| r.controller() == controller)
                .collect();
            let averaged: Vec<String> = varying(axes)
                .into_iter()
                .filter(|c| c != across && c != down)
                .collect();
            let map = heatmap(*metric, controller, (across, down), &mine, cond, rows);
            averaged_over(map, &averaged).write(&path)
        }
    }
}

/// The share of `metric` over `rows`, `None` without rows.
pub(super) fn share<'a>(metric: Metric, rows: impl IntoIterator<Item = &'a Row>) -> Option<f64> {
    let (ok, n) = rows.into_iter().fold((0usize, 0usize), |(ok, n), r| {
        (ok + metric.of(&r.stats) as usize, n + 1)
    });
    (n > 0).then(|| ok as f64 / n as f64)
}

/// The line chart of `metric` against `axis`, one line per controller (rows without a
/// number on the axis are left out).
fn lines(metric: Metric, axis: &str, rows: &[Row], cond: &Conditions) -> Lines {
    let mut by: BTreeMap<&str, BTreeMap<u64, (f64, Vec<&Row>)>> = BTreeMap::new();
    for r in rows {
        let Some(v) = r.value(axis).and_then(|s| s.parse::<f64>().ok()) else {
            continue;
        };
        by.entry(r.controller())
            .or_default()
            .entry(v.to_bits())
            .or_insert((v, Vec::new()))
            .1
            .push(r);
    }
    let series: Vec<Series> = by
        .into_iter()
        .map(|(c, m)| {
            let mut points: Vec<(f64, f64)> = m
                .into_values()
                .filter_map(|(v, rs)| share(metric, rs).map(|s| (v, s)))
                .collect();
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            Series {
                name: c.to_string(),
                points,
            }
        })
        .collect();
    Lines {
        title: format!("{} vs {axis}", metric.title()),
        x_label: format!(
            "{}; {}{}",
            axis_title(axis, cond.dt),
            cond.short(),
            cond.wall_clock_tag()
        ),
        x: Lines::fit_x(&series),
        series,
        markers: true,
    }
}

/// One controller's heatmap of `metric` over two axes.
fn heatmap(
    metric: Metric,
    controller: &str,
    (across, down): (&str, &str),
    mine: &[&Row],
    cond: &Conditions,
    all: &[Row],
) -> Heatmap {
    let columns = distinct_values(all, across);
    let row_values = distinct_values(all, down);
    let cell = |x: &str, y: &str| {
        share(
            metric,
            mine.iter()
                .copied()
                .filter(|r| r.value(across) == Some(x) && r.value(down) == Some(y)),
        )
    };
    let subtitle = format!(
        "{}\nshare of the runs in each cell ({} seeds)",
        cond.describe(),
        cond.seeds.len()
    );
    Heatmap {
        title: format!("{controller}: {}", metric.title()),
        subtitle,
        x_label: axis_title(across, cond.dt),
        columns: columns
            .iter()
            .map(|v| value_label(across, v, cond.dt))
            .collect(),
        y_label: axis_title(down, cond.dt),
        rows: row_values
            .iter()
            .map(|v| value_label(down, v, cond.dt))
            .collect(),
        values: row_values
            .iter()
            .map(|y| columns.iter().map(|x| cell(x, y)).collect())
            .collect(),
        range: (0.0, 1.0),
        format: percent,
    }
}

/// `map` with its subtitle naming the swept columns its cells average over.
fn averaged_over(mut map: Heatmap, columns: &[String]) -> Heatmap {
    if !columns.is_empty() {
        map.subtitle
            .push_str(&format!("; averaged over {}", columns.join(", ")));
    }
    map
}

/// The distribution of time to consensus per controller (runs that reached it), as
/// cumulative curves.
pub fn consensus_plot(rows: &[Row], cond: &Conditions, path: &Path) -> Result<(), String> {
    let mut by: BTreeMap<String, (Vec<f64>, usize)> = BTreeMap::new();
    for r in rows {
        let entry = by.entry(r.controller().to_string()).or_default();
        entry.1 += 1;
        if let Some(t) = r.stats.times.to_consensus {
            entry.0.push(t);
        }
    }
    let t_max = rows.iter().map(|r| r.stats.times.run).fold(1.0, f64::max);
    let series: Vec<Series> = by
        .into_iter()
        .map(|(name, (mut ts, n))| {
            ts.sort_by(f64::total_cmp);
            let mut points = vec![(0.0, 0.0)];
            for (i, t) in ts.iter().enumerate() {
                points.push((*t, i as f64 / n as f64));
                points.push((*t, (i + 1) as f64 / n as f64));
            }
            points.push((t_max, ts.len() as f64 / n as f64));
            Series { name, points }
        })
        .collect();
    Lines {
        title: "Time to consensus (share of runs done by then)".into(),
        x_label: format!(
            "simulated seconds; {}{}",
            cond.short(),
            cond.wall_clock_tag()
        ),
        x: (0.0, t_max),
        series,
        markers: false,
    }
    .write(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::axes::{FaultAxes, SweepSpec};

    fn spec(delays: &[u32], noise: &[f64], drop: &[f64]) -> SweepSpec {
        SweepSpec {
            faults: FaultAxes {
                sensing_delay_ticks: delays.to_vec(),
                noise: noise.to_vec(),
                drop: drop.to_vec(),
                ..FaultAxes::default()
            },
            ..SweepSpec::default()
        }
    }

    fn controllers() -> Vec<String> {
        vec!["nsb".into(), "modified-nsb:clockwise".into()]
    }

    fn files(spec: &SweepSpec) -> Vec<String> {
        select(&spec.axes(), &controllers())
            .iter()
            .map(Plot::file)
            .collect()
    }

    /// One swept axis: a line chart per outcome, one line per controller in each.
    #[test]
    fn one_axis_gives_lines_per_metric() {
        assert_eq!(
            files(&spec(&[0, 5, 20], &[], &[])),
            [
                "strict-success-vs-sensing_delay_ticks.svg",
                "all-in-vs-sensing_delay_ticks.svg",
                "contact-vs-sensing_delay_ticks.svg"
            ]
        );
        // The always-plotted delay with one value steps aside for the swept axis.
        assert_eq!(
            files(&spec(&[5], &[], &[0.0, 0.2]))[0],
            "strict-success-vs-drop.svg"
        );
        // Nothing swept: against the delay, as always.
        assert_eq!(
            files(&spec(&[], &[], &[]))[0],
            "strict-success-vs-sensing_delay_ticks.svg"
        );
    }

    /// Two swept axes: a heatmap per controller and outcome, no line averaging one away.
    #[test]
    fn two_axes_give_a_heatmap_per_controller() {
        let f = files(&spec(&[0, 5], &[0.0, 0.1], &[]));
        assert_eq!(f.len(), 2 * 3);
        assert!(f.contains(&"strict-success-nsb-sensing_delay_ticks-x-noise.svg".into()));
        assert!(f.contains(
            &"strict-success-modified-nsb-clockwise-sensing_delay_ticks-x-noise.svg".into()
        ));
        assert!(f.contains(&"contact-nsb-sensing_delay_ticks-x-noise.svg".into()));
        assert!(!f.iter().any(|n| n.contains("-vs-")), "{f:?}");
        // Three axes: every pair.
        let f = files(&spec(&[0, 5], &[0.0, 0.1], &[0.0, 0.5]));
        assert_eq!(f.len(), 3 * 2 * 3);
        assert!(f.contains(&"all-in-nsb-drop-x-noise.svg".into()));
    }

    /// A plot never shows a choice (a distribution's name) as a number.
    #[test]
    fn axes_without_plots_are_left_out() {
        let s = SweepSpec {
            faults: FaultAxes {
                reorder: vec![
                    rendezvous_engine::scenario::Reorder::DropStale,
                    rendezvous_engine::scenario::Reorder::Deliver,
                ],
                ..FaultAxes::default()
            },
            ..SweepSpec::default()
        };
        let axes = s.axes();
        let plotted: Vec<&str> = plotted_axes(&axes)
            .iter()
            .map(|a| a.column.as_str())
            .collect();
        assert_eq!(plotted, ["sensing_delay_ticks"]);
    }
}
