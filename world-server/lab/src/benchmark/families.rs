//! `world-server benchmark --families ...`: every controller variant on seeded maps of
//! several families at once (in-process, all cores), one table per family and one overall.
//!
//! Columns: success (every robot in, no contact, settled), each failure class, contacts,
//! median time to consensus and to settle on the maps every variant solves, path efficiency
//! (path length over the straight start-goal distance) and chatter.
//!
//! How a run is judged sits behind [`Judge`]; [`SummaryJudge`] reads the window-based outcome
//! (`sim/classify.rs`) and the settling metrics (`sim/settling.rs`) from the run's summary.

use crate::benchmark::{Variant, median, run_in_process};
use crate::csv::{self, Column};
use crate::maps::families::{self, Family};
use rendezvous_engine::run::summary::RunSummary;
use rendezvous_engine::scenario::{Overrides, Scenario};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How a run ended: the classes of `sim/classify.rs` ([`Outcome`]).
pub use rendezvous_engine::sim::classify::Outcome as FailureClass;

/// Judges one run from its summary: the seam where the settling and classification work
/// plugs in.
pub trait Judge: Sync {
    fn class(&self, s: &RunSummary) -> FailureClass;
    /// Seconds until every robot settled, if it did.
    fn time_to_settle(&self, s: &RunSummary) -> Option<f64>;
    /// Mean command change per tick over `max_speed`, averaged over robots, if known.
    fn chatter(&self, s: &RunSummary) -> Option<f64>;
}

/// Judges a run by what its summary measured: the window-based outcome of
/// `sim/classify.rs` and the settling metrics of `sim/settling.rs`.
#[derive(Debug, Clone, Copy, Default)]
pub struct SummaryJudge;

impl Judge for SummaryJudge {
    fn class(&self, s: &RunSummary) -> FailureClass {
        s.outcome
    }

    fn time_to_settle(&self, s: &RunSummary) -> Option<f64> {
        s.settling.time_to_settle
    }

    /// Mean over robots of the per-robot chatter (mean |u_k - u_(k-1)| per tick over
    /// `max_speed`).
    fn chatter(&self, s: &RunSummary) -> Option<f64> {
        let robots = &s.per_robot;
        (!robots.is_empty())
            .then(|| robots.iter().map(|r| r.settling.chatter).sum::<f64>() / robots.len() as f64)
    }
}

/// One map run with one variant.
#[derive(Debug, Clone, Serialize)]
pub struct FamilyRun {
    pub family: &'static str,
    pub map: String,
    pub variant: String,
    pub class: FailureClass,
    pub reached: usize,
    pub robots: usize,
    pub contacts: u64,
    pub time_to_consensus: Option<f64>,
    pub time_to_settle: Option<f64>,
    /// Mean over robots of path length / straight start-goal distance.
    pub path_efficiency: Option<f64>,
    pub chatter: Option<f64>,
    /// Closest robot centres and robot centre to obstacle over the run (`None`: never
    /// measured, as for one robot or no obstacle).
    pub min_robot_distance: Option<f64>,
    pub min_obstacle_distance: Option<f64>,
    /// Robot-ticks in contact over all robot-ticks: `(2 pair-ticks + obstacle ticks) /
    /// (robots ticks)`, a robot counted once per contact it is in.
    pub contact_share: f64,
    /// The run's simulated seconds.
    pub duration: f64,
}

/// Share of robot-ticks in contact (see [`FamilyRun::contact_share`]).
fn contact_share(s: &RunSummary) -> f64 {
    let c = &s.contacts;
    let robot_ticks = (s.robots as u64 * s.ticks).max(1);
    (2 * c.robot_robot_ticks + c.robot_obstacle_ticks) as f64 / robot_ticks as f64
}

/// What to run.
#[derive(Debug, Clone)]
pub struct FamilyRequest {
    pub families: Vec<Family>,
    pub count: u64,
    pub seed: u64,
    pub variants: Vec<Variant>,
    pub duration: Option<f64>,
    pub jobs: usize,
    pub progress: bool,
}

/// The maps of one family as scenarios (the values `maps --family` writes as files).
pub fn family_scenarios(family: Family, count: u64, seed: u64) -> Result<Vec<Scenario>, String> {
    (0..count)
        .map(|i| {
            let m = families::generate(family, seed, i);
            let path = PathBuf::from(format!("{}.toml", m.map.name));
            Scenario::from_raw(families::to_raw(&m, seed), &path, &Overrides::default())
                .map_err(|e| format!("{} map {}: {e}", family.name(), m.map.name))
        })
        .collect()
}

/// Mean over robots of path length over the straight distance from start to the goal.
pub fn path_efficiency(s: &RunSummary) -> Option<f64> {
    let goal = s.rendezvous;
    let ratios: Vec<f64> = s
        .per_robot
        .iter()
        .filter_map(|r| {
            let straight = (r.start[0] - goal[0]).hypot(r.start[1] - goal[1]);
            (straight > 1e-9).then(|| r.path_length / straight)
        })
        .collect();
    (!ratios.is_empty()).then(|| ratios.iter().sum::<f64>() / ratios.len() as f64)
}

/// Runs one family's maps with every variant; returns the runs and the wall seconds taken.
pub fn run_family(
    family: Family,
    req: &FamilyRequest,
    judge: &dyn Judge,
) -> Result<(Vec<FamilyRun>, f64), String> {
    let maps = family_scenarios(family, req.count, req.seed)?;
    let tasks: Vec<(usize, usize)> = (0..maps.len())
        .flat_map(|m| (0..req.variants.len()).map(move |v| (m, v)))
        .collect();
    let started = Instant::now();
    let runs = crate::pool::parallel_map(
        &tasks,
        req.jobs,
        req.progress,
        |&(m, v)| format!("{} {}", req.variants[v].label(), maps[m].name),
        |&(m, v)| {
            let mut sc = maps[m].clone();
            sc.controller.kind = req.variants[v].kind;
            sc.controller.circulation = req.variants[v].circulation;
            if let Some(d) = req.duration {
                sc.duration = d;
            }
            let s = run_in_process(&sc);
            FamilyRun {
                family: family.name(),
                map: sc.name.clone(),
                variant: req.variants[v].label(),
                class: judge.class(&s),
                reached: s.reached,
                robots: s.robots,
                contacts: s.collisions.robot_obstacle + s.collisions.robot_robot,
                time_to_consensus: s.time_to_consensus,
                time_to_settle: judge.time_to_settle(&s),
                path_efficiency: path_efficiency(&s),
                chatter: judge.chatter(&s),
                min_robot_distance: s.min_robot_distance,
                min_obstacle_distance: s.min_obstacle_distance,
                contact_share: contact_share(&s),
                duration: sc.duration,
            }
        },
    );
    Ok((runs, started.elapsed().as_secs_f64()))
}

/// One variant's line of a table.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub variant: String,
    pub maps: usize,
    /// Runs per class, in [`FailureClass::ALL`] order.
    pub classes: Vec<(FailureClass, usize)>,
    pub success_share: f64,
    /// Runs with every robot in and no contact, settled or not (the map benchmark's success).
    pub arrived: usize,
    pub contacts: u64,
    /// Maps every variant of the table brought in without contact.
    pub common_maps: usize,
    /// What the two time medians are taken over: the common maps, or, when no map is
    /// common, the maps this variant brought in itself (so a row still says something).
    pub median_over: MedianOver,
    /// How many maps that is.
    pub median_maps: usize,
    pub median_time_to_consensus: Option<f64>,
    pub median_time_to_settle: Option<f64>,
    /// Median over the runs with every robot in and no contact.
    pub median_path_efficiency: Option<f64>,
    pub median_chatter: Option<f64>,
    /// Closest robot-robot centre distance of a run: median and worst (least) over the maps.
    pub closest_robot: Spread,
    /// Closest robot centre to obstacle distance of a run: median and worst over the maps.
    pub closest_obstacle: Spread,
    /// Robot-ticks in contact over all robot-ticks of the variant's runs.
    pub contact_share: f64,
}

/// Median and worst (least) of a per-run distance over the maps that measured it.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Spread {
    pub median: Option<f64>,
    pub worst: Option<f64>,
}

impl Spread {
    fn of(values: Vec<f64>) -> Self {
        let worst = values.iter().copied().reduce(f64::min);
        Self {
            median: median(values),
            worst,
        }
    }
}

/// The maps a row's time medians are taken over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MedianOver {
    /// Maps every variant brought in: the medians compare across rows.
    Common,
    /// No map is common: the maps this variant brought in; rows do not compare.
    OwnSolved,
}

/// A titled table: one family, or all of them.
#[derive(Debug, Clone, Serialize)]
pub struct Table {
    pub title: String,
    pub wall_s: f64,
    /// The simulated seconds of its runs (one value per family; several for "all").
    pub durations: Vec<f64>,
    pub rows: Vec<Row>,
}

/// The (family, map) pairs on which every variant brought every robot in without contact
/// (settled or not: until settling is measured, the strict success is too rare to compare).
fn common_maps<'a>(runs: &'a [FamilyRun], variants: &[String]) -> Vec<(&'a str, &'a str)> {
    let mut maps: Vec<(&str, &str)> = runs.iter().map(|r| (r.family, r.map.as_str())).collect();
    maps.sort_unstable();
    maps.dedup();
    maps.retain(|&(f, m)| {
        variants.iter().all(|v| {
            runs.iter()
                .any(|r| r.family == f && r.map == m && &r.variant == v && r.class.arrived())
        })
    });
    maps
}

/// The table of `runs` (one family's, or all).
pub fn table(title: &str, wall_s: f64, runs: &[FamilyRun], variants: &[Variant]) -> Table {
    let labels: Vec<String> = variants.iter().map(Variant::label).collect();
    let common = common_maps(runs, &labels);
    let rows = labels
        .iter()
        .map(|label| {
            let mine: Vec<&FamilyRun> = runs.iter().filter(|r| &r.variant == label).collect();
            let count = |c: FailureClass| mine.iter().filter(|r| r.class == c).count();
            let success = count(FailureClass::Success);
            let arrived: Vec<&&FamilyRun> = mine.iter().filter(|r| r.class.arrived()).collect();
            let (median_over, on_common): (MedianOver, Vec<&&FamilyRun>) = if common.is_empty() {
                (MedianOver::OwnSolved, arrived.clone())
            } else {
                let on = mine
                    .iter()
                    .filter(|r| common.contains(&(r.family, r.map.as_str())))
                    .collect();
                (MedianOver::Common, on)
            };
            Row {
                variant: label.clone(),
                maps: mine.len(),
                classes: FailureClass::ALL.iter().map(|&c| (c, count(c))).collect(),
                success_share: success as f64 / mine.len().max(1) as f64,
                arrived: arrived.len(),
                contacts: mine.iter().map(|r| r.contacts).sum(),
                common_maps: common.len(),
                median_over,
                median_maps: on_common.len(),
                median_time_to_consensus: median(
                    on_common
                        .iter()
                        .filter_map(|r| r.time_to_consensus)
                        .collect(),
                ),
                median_time_to_settle: median(
                    on_common.iter().filter_map(|r| r.time_to_settle).collect(),
                ),
                median_path_efficiency: median(
                    arrived.iter().filter_map(|r| r.path_efficiency).collect(),
                ),
                median_chatter: median(mine.iter().filter_map(|r| r.chatter).collect()),
                closest_robot: Spread::of(
                    mine.iter().filter_map(|r| r.min_robot_distance).collect(),
                ),
                closest_obstacle: Spread::of(
                    mine.iter()
                        .filter_map(|r| r.min_obstacle_distance)
                        .collect(),
                ),
                contact_share: share(&mine),
            }
        })
        .collect();
    let mut durations: Vec<f64> = runs.iter().map(|r| r.duration).collect();
    durations.sort_by(f64::total_cmp);
    durations.dedup();
    Table {
        title: title.to_string(),
        wall_s,
        durations,
        rows,
    }
}

/// Robot-ticks in contact over robot-ticks, over `runs` (weighted by their robot-ticks).
fn share(runs: &[&FamilyRun]) -> f64 {
    let weight = |r: &FamilyRun| r.robots as f64 * r.duration;
    let total: f64 = runs.iter().map(|r| weight(r)).sum();
    if total <= 0.0 {
        return 0.0;
    }
    runs.iter()
        .map(|r| r.contact_share * weight(r))
        .sum::<f64>()
        / total
}

fn opt(v: Option<f64>, unit: &str) -> String {
    v.map_or("-".into(), |t| format!("{t:.2}{unit}"))
}

/// Which maps a row's medians are over, in its cell: `12 common` or `7 own, none common`.
fn median_maps(r: &Row) -> String {
    match r.median_over {
        MedianOver::Common => format!("{} common", r.median_maps),
        MedianOver::OwnSolved => format!("{} own, none common", r.median_maps),
    }
}

/// A table as Markdown.
pub fn markdown(t: &Table) -> String {
    let mut s = String::new();
    let classes: Vec<&str> = FailureClass::ALL[1..].iter().map(|c| c.name()).collect();
    let durations: Vec<String> = t.durations.iter().map(|d| format!("{d}")).collect();
    let _ = writeln!(
        s,
        "### {} ({} s simulated per map, {:.1} s wall)\n",
        t.title,
        durations.join("/"),
        t.wall_s
    );
    let _ = writeln!(
        s,
        "| variant | success | all in, no contact | {} | contacts | median time to consensus (maps: common, or own when none is common) | median time to settle (same maps) | path efficiency | chatter | closest robots, median / worst | closest obstacle, median / worst | robot-ticks in contact |",
        classes.join(" | ")
    );
    let _ = writeln!(
        s,
        "|---|---|---|{}---|---|---|---|---|---|---|---|",
        "---|".repeat(classes.len())
    );
    for r in &t.rows {
        let fails: Vec<String> = r.classes[1..].iter().map(|(_, n)| n.to_string()).collect();
        let _ = writeln!(
            s,
            "| {} | {}/{} ({:.0}%) | {} | {} | {} | {} ({}) | {} | {} | {} | {} | {} | {:.2e} |",
            r.variant,
            r.classes[0].1,
            r.maps,
            100.0 * r.success_share,
            r.arrived,
            fails.join(" | "),
            r.contacts,
            opt(r.median_time_to_consensus, " s"),
            median_maps(r),
            opt(r.median_time_to_settle, " s"),
            opt(r.median_path_efficiency, ""),
            opt(r.median_chatter, ""),
            spread(r.closest_robot),
            spread(r.closest_obstacle),
            r.contact_share,
        );
    }
    s
}

fn spread(s: Spread) -> String {
    format!("{} / {}", opt(s.median, ""), opt(s.worst, ""))
}

/// Runs every family, then writes `families.md`, `.csv`, `.json` and `.svg` into `out`.
/// Returns the tables (per family, then overall).
pub fn run_all(req: &FamilyRequest, judge: &dyn Judge, out: &Path) -> Result<Vec<Table>, String> {
    let mut all = Vec::new();
    let mut tables = Vec::new();
    let mut wall = 0.0;
    for &family in &req.families {
        let (runs, w) = run_family(family, req, judge)?;
        tables.push(table(family.name(), w, &runs, &req.variants));
        wall += w;
        all.extend(runs);
    }
    tables.push(table("all families", wall, &all, &req.variants));
    write_outputs(out, &all, &tables, req)?;
    Ok(tables)
}

/// `families.csv`'s columns: one line per run.
const RUN_COLUMNS: &[Column<FamilyRun>] = &[
    ("family", |r| r.family.to_string()),
    ("map", |r| r.map.clone()),
    ("variant", |r| r.variant.clone()),
    ("class", |r| r.class.name().to_string()),
    ("reached", |r| r.reached.to_string()),
    ("robots", |r| r.robots.to_string()),
    ("contacts", |r| r.contacts.to_string()),
    ("time_to_consensus", |r| csv::opt(r.time_to_consensus)),
    ("time_to_settle", |r| csv::opt(r.time_to_settle)),
    ("path_efficiency", |r| csv::opt(r.path_efficiency)),
    ("chatter", |r| csv::opt(r.chatter)),
    ("min_robot_distance", |r| csv::opt(r.min_robot_distance)),
    ("min_obstacle_distance", |r| {
        csv::opt(r.min_obstacle_distance)
    }),
    ("contact_share", |r| r.contact_share.to_string()),
    ("duration", |r| r.duration.to_string()),
];

/// Writes `families.csv` (one line per run), `families.json`, `families.md` and
/// `families.svg` (success share per family and variant) into `out`.
pub fn write_outputs(
    out: &Path,
    runs: &[FamilyRun],
    tables: &[Table],
    req: &FamilyRequest,
) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let w = |name: &str, data: String| {
        std::fs::write(out.join(name), data).map_err(|e| format!("{name}: {e}"))
    };
    w("families.csv", csv::table(RUN_COLUMNS, runs))?;
    let json =
        serde_json::json!({ "seed": req.seed, "count": req.count, "tables": tables, "runs": runs });
    w(
        "families.json",
        serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?,
    )?;
    w(
        "families.md",
        tables.iter().map(markdown).collect::<Vec<_>>().join("\n"),
    )?;
    success_chart(tables, &out.join("families.svg"))
}

/// Width of the chart's SVG, and of the strip on its right that holds the legend: the
/// legend sits beside the plot, so it covers no bar and no family's label.
const CHART_WIDTH: u32 = 900;
const LEGEND_WIDTH: u32 = 170;

/// A bar of 0 % is drawn this tall (in % of maps) and labelled `0`, so it is seen as a zero,
/// not taken for a missing variant.
const ZERO_BAR: f64 = 1.5;

/// Grouped bars: for each family (and overall), the success share of every variant.
pub fn success_chart(tables: &[Table], path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let variants: Vec<String> = tables
        .first()
        .map(|t| t.rows.iter().map(|r| r.variant.clone()).collect())
        .unwrap_or_default();
    let root = SVGBackend::new(path, (CHART_WIDTH, 420)).into_drawing_area();
    let e = |e: DrawingAreaErrorKind<_>| format!("{e:?}");
    root.fill(&WHITE).map_err(e)?;
    let (plot, legend) = root.split_horizontally((CHART_WIDTH - LEGEND_WIDTH) as i32);
    let mut chart = ChartBuilder::on(&plot)
        .caption(
            "Success (every robot in, no contact, settled) per family",
            ("sans-serif", 18),
        )
        .margin(15)
        .x_label_area_size(30)
        .y_label_area_size(45)
        .build_cartesian_2d(0.0..tables.len() as f64, 0.0..112.0)
        .map_err(e)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc("% of maps")
        .y_label_formatter(&|y| {
            if *y <= 100.0 {
                format!("{y:.0}")
            } else {
                String::new()
            }
        })
        .draw()
        .map_err(e)?;
    let width = 0.8 / variants.len().max(1) as f64;
    for j in 0..variants.len() {
        let colour = Palette99::pick(j).to_rgba();
        let shares: Vec<(f64, f64)> = tables
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let x0 = i as f64 + 0.1 + j as f64 * width;
                (x0, t.rows.get(j).map_or(0.0, |r| 100.0 * r.success_share))
            })
            .collect();
        let bars = shares.iter().map(|&(x0, share)| {
            Rectangle::new(
                [(x0, 0.0), (x0 + width, share.max(ZERO_BAR))],
                colour.filled(),
            )
        });
        chart.draw_series(bars).map_err(e)?;
        let zeros = shares
            .iter()
            .filter(|(_, share)| *share == 0.0)
            .map(|&(x0, _)| Text::new("0", (x0 + width * 0.3, ZERO_BAR + 4.0), ("sans-serif", 12)));
        chart.draw_series(zeros).map_err(e)?;
    }
    for (i, t) in tables.iter().enumerate() {
        chart
            .draw_series(std::iter::once(Text::new(
                t.title.clone(),
                (i as f64 + 0.3, 108.0),
                ("sans-serif", 14),
            )))
            .map_err(e)?;
    }
    for (j, v) in variants.iter().enumerate() {
        let colour = Palette99::pick(j).to_rgba();
        let y = 60 + 24 * j as i32;
        legend
            .draw(&Rectangle::new([(10, y - 6), (22, y + 6)], colour.filled()))
            .map_err(e)?;
        legend
            .draw(&Text::new(v.clone(), (30, y - 7), ("sans-serif", 14)))
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

#[cfg(test)]
mod chart_tests {
    use super::*;
    use plotters::prelude::{Color, Palette, Palette99};

    fn row(variant: &str, share: f64) -> Row {
        Row {
            variant: variant.into(),
            maps: 10,
            classes: Vec::new(),
            success_share: share,
            arrived: 0,
            contacts: 0,
            common_maps: 0,
            median_over: MedianOver::OwnSolved,
            median_maps: 0,
            median_time_to_consensus: None,
            median_time_to_settle: None,
            median_path_efficiency: None,
            median_chatter: None,
            closest_robot: Spread::of(Vec::new()),
            closest_obstacle: Spread::of(Vec::new()),
            contact_share: 0.0,
        }
    }

    /// `(x, text)` of every `<text>` element of an SVG.
    fn texts(svg: &str) -> Vec<(f64, String)> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                let x = t.split("x=\"").nth(1)?.split('"').next()?.parse().ok()?;
                let body = t.split('>').nth(1)?.split('<').next()?.trim().to_string();
                Some((x, body))
            })
            .collect()
    }

    fn run(map: &str, variant: &str, class: FailureClass, t: f64) -> FamilyRun {
        FamilyRun {
            family: "open",
            map: map.into(),
            variant: variant.into(),
            class,
            reached: 1,
            robots: 1,
            contacts: 0,
            time_to_consensus: Some(t),
            time_to_settle: None,
            path_efficiency: None,
            chatter: None,
            min_robot_distance: None,
            min_obstacle_distance: None,
            contact_share: 0.0,
            duration: 100.0,
        }
    }

    #[test]
    fn without_a_common_map_each_variant_gets_the_median_of_its_own_maps_and_says_so() {
        let variants = [
            Variant::parse("robust-nsb").unwrap(),
            Variant::parse("orca").unwrap(),
        ];
        let (a, b) = (variants[0].label(), variants[1].label());
        let runs = vec![
            run("m1", &a, FailureClass::Success, 10.0),
            run("m2", &a, FailureClass::Success, 30.0),
            run("m3", &a, FailureClass::Deadlock, 99.0),
            run("m1", &b, FailureClass::Deadlock, 99.0),
            run("m3", &b, FailureClass::Success, 7.0),
        ];
        let t = table("open", 1.0, &runs, &variants);
        assert_eq!(t.rows[0].common_maps, 0);
        assert_eq!(t.rows[0].median_over, MedianOver::OwnSolved);
        assert_eq!(
            (t.rows[0].median_maps, t.rows[0].median_time_to_consensus),
            (2, Some(20.0))
        );
        assert_eq!(
            (t.rows[1].median_maps, t.rows[1].median_time_to_consensus),
            (1, Some(7.0))
        );
        assert!(
            markdown(&t).contains("(2 own, none common)"),
            "{}",
            markdown(&t)
        );
        // A map both bring in makes the medians common again.
        let mut runs = runs;
        runs.push(run("m2", &b, FailureClass::Success, 12.0));
        let t = table("open", 1.0, &runs, &variants);
        assert_eq!(t.rows[1].median_over, MedianOver::Common);
        assert_eq!(
            (t.rows[1].median_maps, t.rows[1].median_time_to_consensus),
            (1, Some(12.0))
        );
    }

    #[test]
    fn the_legend_sits_beside_the_bars_and_a_zero_bar_is_drawn_and_labelled() {
        let tables: Vec<Table> = ["open", "all families"]
            .iter()
            .map(|t| Table {
                title: t.to_string(),
                wall_s: 1.0,
                durations: vec![100.0],
                rows: vec![
                    row("robust-nsb", 0.8),
                    row("modified-nsb", 0.0),
                    row("orca", 0.5),
                ],
            })
            .collect();
        let path = std::env::temp_dir().join(format!("rdv-chart-{}.svg", std::process::id()));
        success_chart(&tables, &path).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        let texts = texts(&svg);
        let plot_right = f64::from(CHART_WIDTH - LEGEND_WIDTH);
        for v in ["robust-nsb", "modified-nsb", "orca"] {
            let (x, _) = texts.iter().find(|(_, t)| t == v).expect("a legend entry");
            assert!(
                *x >= plot_right,
                "legend entry {v} at x {x} is inside the plot"
            );
        }
        for title in ["open", "all families"] {
            let (x, _) = texts
                .iter()
                .find(|(_, t)| t == title)
                .expect("a family label");
            assert!(*x < plot_right, "{title} at {x}");
        }
        let zeros = texts.iter().filter(|(_, t)| t == "0").count();
        // The y axis' 0 and one per zero bar (modified-nsb in both tables).
        assert!(zeros >= 3, "zero bars labelled: {zeros}");
        let colour = Palette99::pick(1).to_rgba();
        let hex = format!("#{:02X}{:02X}{:02X}", colour.0, colour.1, colour.2);
        let bars = svg.to_uppercase().matches(&hex).count();
        assert!(
            bars >= 3,
            "two zero bars and a legend swatch in {hex}: {bars}"
        );
    }
}
