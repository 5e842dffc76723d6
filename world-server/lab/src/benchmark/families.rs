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
    /// Medians over the maps every variant of the table brought in without contact.
    pub common_maps: usize,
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
            let on_common: Vec<&&FamilyRun> = mine
                .iter()
                .filter(|r| common.contains(&(r.family, r.map.as_str())))
                .collect();
            let count = |c: FailureClass| mine.iter().filter(|r| r.class == c).count();
            let success = count(FailureClass::Success);
            let arrived: Vec<&&FamilyRun> = mine.iter().filter(|r| r.class.arrived()).collect();
            Row {
                variant: label.clone(),
                maps: mine.len(),
                classes: FailureClass::ALL.iter().map(|&c| (c, count(c))).collect(),
                success_share: success as f64 / mine.len().max(1) as f64,
                arrived: arrived.len(),
                contacts: mine.iter().map(|r| r.contacts).sum(),
                common_maps: common.len(),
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
        "| variant | success | all in, no contact | {} | contacts | median time to consensus (common maps) | median time to settle (common maps) | path efficiency | chatter | closest robots, median / worst | closest obstacle, median / worst | robot-ticks in contact |",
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
            r.common_maps,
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

fn csv(runs: &[FamilyRun]) -> String {
    let mut s = String::from(
        "family,map,variant,class,reached,robots,contacts,time_to_consensus,time_to_settle,path_efficiency,chatter,min_robot_distance,min_obstacle_distance,contact_share,duration\n",
    );
    let o = |v: Option<f64>| v.map_or(String::new(), |t| t.to_string());
    for r in runs {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.family,
            r.map,
            r.variant,
            r.class.name(),
            r.reached,
            r.robots,
            r.contacts,
            o(r.time_to_consensus),
            o(r.time_to_settle),
            o(r.path_efficiency),
            o(r.chatter),
            o(r.min_robot_distance),
            o(r.min_obstacle_distance),
            r.contact_share,
            r.duration
        );
    }
    s
}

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
    w("families.csv", csv(runs))?;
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

/// Grouped bars: for each family (and overall), the success share of every variant.
pub fn success_chart(tables: &[Table], path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let variants: Vec<String> = tables
        .first()
        .map(|t| t.rows.iter().map(|r| r.variant.clone()).collect())
        .unwrap_or_default();
    let root = SVGBackend::new(path, (900, 420)).into_drawing_area();
    let e = |e: DrawingAreaErrorKind<_>| format!("{e:?}");
    root.fill(&WHITE).map_err(e)?;
    let titles: Vec<String> = tables.iter().map(|t| t.title.clone()).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Success (every robot in, no contact, settled) per family",
            ("sans-serif", 18),
        )
        .margin(15)
        .x_label_area_size(30)
        .y_label_area_size(45)
        .build_cartesian_2d(0.0..tables.len() as f64, 0.0..135.0)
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
    for (j, v) in variants.iter().enumerate() {
        let colour = Palette99::pick(j).to_rgba();
        let bars = tables.iter().enumerate().map(move |(i, t)| {
            let x0 = i as f64 + 0.1 + j as f64 * width;
            let share = t.rows.get(j).map_or(0.0, |r| 100.0 * r.success_share);
            Rectangle::new([(x0, 0.0), (x0 + width, share)], colour.filled())
        });
        chart
            .draw_series(bars)
            .map_err(e)?
            .label(v.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 10, y + 5)], colour.filled()));
    }
    for (i, title) in titles.iter().enumerate() {
        chart
            .draw_series(std::iter::once(Text::new(
                title.clone(),
                (i as f64 + 0.3, 108.0),
                ("sans-serif", 14),
            )))
            .map_err(e)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}
