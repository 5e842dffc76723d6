//! The sweep's aggregate: one line per point of its axes other than the seed (a controller
//! and one value of every column that varies), over that point's seeds. `cells.csv` holds
//! the lines as numbers, the end table the same with every value in its unit; both name
//! the run conditions, and say when the runs were paced by the wall clock.

use crate::benchmark::median;
use crate::plots::heatmap::percent;
use crate::sweep::Row;
use crate::sweep::axes::{AxisDef, axis_title, value_label};
use crate::sweep::plots::Metric;
use std::fmt::Write as _;

/// What every run of a sweep shares, read from its rows (the summary's own fields).
#[derive(Debug, Clone, PartialEq)]
pub struct Conditions {
    pub scenario: String,
    /// Simulated seconds per tick (`None` for a sweep without rows).
    pub dt: Option<f64>,
    /// The longest run, simulated seconds.
    pub run_s: f64,
    /// The seeds, in order of first appearance.
    pub seeds: Vec<String>,
    /// `lockstep` or `realtime`, and `in-process` or `process`, as the summaries say.
    pub mode: String,
    pub agents: String,
}

impl Conditions {
    pub fn of(rows: &[Row]) -> Self {
        let first = |k: &str| {
            rows.first()
                .and_then(|r| r.cells.get(k))
                .cloned()
                .unwrap_or_default()
        };
        Self {
            scenario: first("scenario"),
            dt: first("dt").parse().ok(),
            run_s: rows.iter().map(|r| r.stats.times.run).fold(0.0, f64::max),
            seeds: distinct_values(rows, "seed"),
            mode: first("mode"),
            agents: first("agents"),
        }
    }

    /// Realtime runs follow the wall clock: their outcomes are not a function of the seed.
    pub fn wall_clock(&self) -> bool {
        self.mode == "realtime"
    }

    /// The mode in words, saying whether the results are reproducible.
    pub fn mode_words(&self) -> String {
        if self.wall_clock() {
            format!(
                "realtime ({} agents): paced by the wall clock, not reproducible from the seed",
                self.agents
            )
        } else {
            format!("{} ({} agents): deterministic", self.mode, self.agents)
        }
    }

    /// What a line chart's axis adds for realtime runs (nothing for deterministic ones).
    pub fn wall_clock_tag(&self) -> &'static str {
        if self.wall_clock() {
            "; realtime: wall clock, not reproducible"
        } else {
            ""
        }
    }

    /// One line: scenario, seeds, run length, dt, mode.
    pub fn describe(&self) -> String {
        format!("{}; {}", self.short(), self.mode_words())
    }

    /// The scenario, seeds, run length and dt.
    pub fn short(&self) -> String {
        let dt = self.dt.map_or("-".into(), |d| format!("{d} s"));
        format!(
            "{}, seed{} {}, {} s per run, dt {dt}",
            self.scenario,
            if self.seeds.len() == 1 { "" } else { "s" },
            seed_list(&self.seeds),
            self.run_s
        )
    }
}

/// `1..4` for a run of consecutive seeds, else `1,5,9`.
fn seed_list(seeds: &[String]) -> String {
    let n: Option<Vec<u64>> = seeds.iter().map(|s| s.parse().ok()).collect();
    match n.as_deref() {
        Some([a, .., b]) if seeds.len() > 2 && b - a + 1 == seeds.len() as u64 => {
            format!("{a}..{b}")
        }
        _ => seeds.join(","),
    }
}

/// The values of swept column `column` over `rows`, each once: in numeric order when all are
/// numbers, else in order of first appearance.
pub fn distinct_values(rows: &[Row], column: &str) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for r in rows {
        if let Some(x) = r.value(column)
            && !v.iter().any(|y| y == x)
        {
            v.push(x.to_string());
        }
    }
    let numbers: Option<Vec<f64>> = v.iter().map(|s| s.parse().ok()).collect();
    if let Some(n) = numbers {
        let mut pairs: Vec<(f64, String)> = n.into_iter().zip(v).collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        return pairs.into_iter().map(|(_, s)| s).collect();
    }
    v
}

/// The columns swept over more than one value, seed and controller aside. (Read from the
/// axes, not the rows: a delay swept in ms also moves its column in ticks.)
pub fn varying(axes: &[AxisDef]) -> Vec<String> {
    axes.iter()
        .filter(|a| a.has_column() && a.values.len() > 1)
        .map(|a| a.column.clone())
        .filter(|c| c != "controller" && c != "seed")
        .collect()
}

/// One point over its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub controller: String,
    /// The varying columns' values at this point, as written.
    pub values: Vec<(String, String)>,
    pub runs: usize,
    /// Shares of runs, per [`Metric`].
    pub strict_success: f64,
    pub all_in: f64,
    pub contact: f64,
    /// Contact events over the point's runs (`collisions.*`).
    pub contacts: u64,
    pub median_time_to_settle: Option<f64>,
    pub median_time_to_consensus: Option<f64>,
}

/// A point: its controller and the varying columns' values.
type PointKey = (String, Vec<(String, String)>);

/// Every point, in the order of the rows (the sweep's expansion order).
pub fn points(rows: &[Row], axes: &[AxisDef]) -> Vec<Point> {
    let columns = varying(axes);
    let key = |r: &Row| -> PointKey {
        let values = columns
            .iter()
            .map(|c| (c.clone(), r.value(c).unwrap_or("").to_string()))
            .collect();
        (r.controller().to_string(), values)
    };
    let mut groups: Vec<(PointKey, Vec<&Row>)> = Vec::new();
    for r in rows {
        let k = key(r);
        match groups.iter_mut().find(|(g, _)| *g == k) {
            Some((_, v)) => v.push(r),
            None => groups.push((k, vec![r])),
        }
    }
    groups
        .into_iter()
        .map(|((controller, values), rs)| {
            let n = rs.len();
            let share = |m: Metric| super::plots::share(m, rs.iter().copied()).unwrap_or(0.0);
            Point {
                controller,
                values,
                runs: n,
                strict_success: share(Metric::StrictSuccess),
                all_in: share(Metric::AllIn),
                contact: share(Metric::Contact),
                contacts: rs.iter().map(|r| r.stats.contacts).sum(),
                median_time_to_settle: median(
                    rs.iter().filter_map(|r| r.stats.times.to_settle).collect(),
                ),
                median_time_to_consensus: median(
                    rs.iter()
                        .filter_map(|r| r.stats.times.to_consensus)
                        .collect(),
                ),
            }
        })
        .collect()
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| v.to_string())
}

/// `cells.csv`: one line per point; the varying columns as `runs.csv` names and writes them,
/// `mode` (`realtime`: paced by the wall clock, not reproducible), then the shares.
pub fn cells_csv(points: &[Point], cond: &Conditions) -> String {
    let mut s = String::from("controller");
    for (c, _) in points.first().map_or(&[][..], |p| &p.values[..]) {
        let _ = write!(s, ",{c}");
    }
    s.push_str(",mode,runs,strict_success,all_in,contact,contacts,median_time_to_settle,median_time_to_consensus\n");
    for p in points {
        s.push_str(&p.controller);
        for (_, v) in &p.values {
            let _ = write!(s, ",{v}");
        }
        let _ = writeln!(
            s,
            ",{},{},{},{},{},{},{},{}",
            cond.mode,
            p.runs,
            p.strict_success,
            p.all_in,
            p.contact,
            p.contacts,
            opt(p.median_time_to_settle),
            opt(p.median_time_to_consensus)
        );
    }
    s
}

/// The end table: the conditions, then one line per point with every axis value in its unit.
pub fn table(points: &[Point], cond: &Conditions) -> String {
    let mut s = format!("{}\n", cond.describe());
    if cond.wall_clock() {
        s.push_str(
            "wall clock: every column below (and in runs.csv: outcome, times, trajectory_digest, staleness) depends on the machine's timing; a rerun of the same point may differ\n",
        );
    }
    s.push('\n');
    let names: Vec<&str> = points.first().map_or(Vec::new(), |p| {
        p.values.iter().map(|(c, _)| c.as_str()).collect()
    });
    s.push_str("| controller |");
    for c in &names {
        let _ = write!(s, " {} |", axis_title(c, cond.dt));
    }
    s.push_str(" runs | strict success (in, settled, no contact) | all in | contact | contact events | median time to settle |\n|---|");
    s.push_str(&"---|".repeat(names.len() + 6));
    s.push('\n');
    let count =
        |share: f64, n: usize| format!("{} ({})", (share * n as f64).round(), percent(share));
    for p in points {
        let _ = write!(s, "| {} |", p.controller);
        for (c, v) in &p.values {
            let _ = write!(s, " {} |", value_label(c, v, cond.dt));
        }
        let _ = writeln!(
            s,
            " {} | {} | {} | {} | {} | {} |",
            p.runs,
            count(p.strict_success, p.runs),
            count(p.all_in, p.runs),
            count(p.contact, p.runs),
            p.contacts,
            p.median_time_to_settle
                .map_or("-".into(), |t| format!("{t:.1} s"))
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::tests::{axes, row};

    fn rows() -> Vec<Row> {
        vec![
            row("robust-nsb", 1, "0", "success"),
            row("robust-nsb", 2, "0", "contact"),
            row("robust-nsb", 1, "0.1", "not-settled"),
            row("robust-nsb", 2, "0.1", "success"),
        ]
    }

    /// One point per value of the swept noise over its two seeds, with the outcomes' shares.
    #[test]
    fn points_group_the_seeds() {
        let p = points(&rows(), &axes());
        assert_eq!(p.len(), 2);
        assert_eq!(p[0].values, [("noise".to_string(), "0".to_string())]);
        assert_eq!(
            (p[0].runs, p[0].strict_success, p[0].all_in, p[0].contact),
            (2, 0.5, 1.0, 0.5)
        );
        assert_eq!(p[0].contacts, 3);
        assert_eq!(p[1].median_time_to_settle, Some(15.0));
        let cond = Conditions::of(&rows());
        assert_eq!(cond.seeds, ["1", "2"]);
        let csv = cells_csv(&p, &cond);
        assert!(csv.starts_with("controller,noise,mode,runs,strict_success,all_in,contact,"));
        assert!(
            csv.contains("\nrobust-nsb,0,lockstep,2,0.5,1,0.5,3,15,12.5\n"),
            "{csv}"
        );
        let t = table(&p, &cond);
        assert!(t.contains("| controller | noise (m) | runs |"), "{t}");
        assert!(
            t.contains("| robust-nsb | 0.1 m | 2 | 1 (50%) | 2 (100%) | 0 (0%) | 0 | 15.0 s |"),
            "{t}"
        );
        assert!(
            t.contains("deterministic") && !t.contains("wall clock"),
            "{t}"
        );
    }

    /// Realtime rows make a table that says its columns follow the wall clock.
    #[test]
    fn realtime_tables_say_so() {
        let mut rs = rows();
        for r in &mut rs {
            r.cells.insert("mode".into(), "realtime".into());
            r.cells.insert("agents".into(), "process".into());
        }
        let cond = Conditions::of(&rs);
        assert!(cond.wall_clock());
        let t = table(&points(&rs, &axes()), &cond);
        assert!(
            t.contains("realtime (process agents): paced by the wall clock"),
            "{t}"
        );
        assert!(t.contains("wall clock: every column below"), "{t}");
        assert!(cells_csv(&points(&rs, &axes()), &cond).contains(",realtime,"));
    }
}
