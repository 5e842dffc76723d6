//! `world-server benchmark DIR`: every map with every controller variant, in-process, and a
//! table per variant of how often all robots arrive without contact, and how the others fail.

pub mod families;

use crate::csv::{self, Column};
use rendezvous_engine::run::summary::RunSummary;
use rendezvous_engine::run::{RunPlan, Silent, run};
use rendezvous_engine::scenario::{Overrides, Scenario};
use serde::Serialize;
use shared_types::{Circulation, ControllerKind};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A controller with its circulation rule, named `kind` or `kind:circulation`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Variant {
    pub kind: ControllerKind,
    pub circulation: Circulation,
}

impl Variant {
    pub fn parse(s: &str) -> Result<Self, String> {
        let (k, c) = s.split_once(':').unwrap_or((s, "paper"));
        let kind = ControllerKind::from_name(k)
            .ok_or_else(|| format!("unknown controller {k:?} in variant {s:?}"))?;
        let circulation = Circulation::from_name(c)
            .ok_or_else(|| format!("unknown circulation {c:?} in variant {s:?}"))?;
        Ok(Self { kind, circulation })
    }

    pub fn label(&self) -> String {
        match (self.kind, self.circulation) {
            (ControllerKind::ModifiedNsb, c) => format!("{}:{}", self.kind.name(), c.name()),
            // Its `paper` setting means the shared clockwise rule.
            (ControllerKind::RobustNsb, Circulation::Paper) => self.kind.name().to_string(),
            (ControllerKind::RobustNsb, c) => format!("{}:{}", self.kind.name(), c.name()),
            (k, _) => k.name().to_string(),
        }
    }
}

/// Serialised (and shown) by its label, as the benchmark's JSON and CSV always had it.
impl Serialize for Variant {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.label())
    }
}

impl std::fmt::Display for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.label())
    }
}

/// How a map's run went: decided from the run's last quarter (`rendezvous_engine::sim::classify`).
pub use rendezvous_engine::sim::classify::Outcome;

#[derive(Debug, Clone, Serialize)]
pub struct MapResult {
    pub map: String,
    pub variant: Variant,
    pub outcome: Outcome,
    pub reached: usize,
    pub robots: usize,
    pub contacts: u64,
    pub time_to_consensus: Option<f64>,
    pub min_robot_distance: Option<f64>,
    pub settled: bool,
    pub time_to_settle: Option<f64>,
    /// Pair-ticks and robot-ticks in touch; distinct pairs and robots that touched.
    pub contact_ticks: u64,
    pub contact_pairs: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct VariantRow {
    pub variant: Variant,
    pub maps: usize,
    pub success: usize,
    pub success_share: f64,
    pub contacts: u64,
    pub contact_ticks: u64,
    pub contact_pairs: u64,
    /// Maps with every robot in at the end and no contact (settled or not).
    pub in_no_contact: usize,
    /// Over this variant's own successes.
    pub median_time_to_consensus: Option<f64>,
    /// Over the maps where every variant brought every robot in without contact (the same
    /// set for every row).
    pub median_time_to_consensus_common: Option<f64>,
    pub common_maps: usize,
    /// `time_to_settle - time_to_consensus` over this variant's successes.
    pub median_settle_lag: Option<f64>,
    pub failures: Vec<(String, String)>,
}

/// The scenario files of a map folder, sorted.
pub fn map_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    Ok(v)
}

/// Runs every map with every variant on `jobs` threads.
pub fn run_benchmark(
    maps: &[Scenario],
    variants: &[Variant],
    duration: Option<f64>,
    jobs: usize,
    progress: bool,
) -> Vec<MapResult> {
    let tasks: Vec<(usize, usize)> = (0..variants.len())
        .flat_map(|v| (0..maps.len()).map(move |m| (v, m)))
        .collect();
    crate::pool::parallel_map(
        &tasks,
        jobs,
        progress,
        |&(v, m)| format!("{} {}", variants[v].label(), maps[m].name),
        |&(v, m)| {
            let mut sc = maps[m].clone();
            sc.controller.kind = variants[v].kind;
            sc.controller.circulation = variants[v].circulation;
            if let Some(d) = duration {
                sc.duration = d;
            }
            let s = run_in_process(&sc);
            MapResult {
                map: sc.name.clone(),
                variant: variants[v],
                outcome: s.outcome,
                reached: s.reached,
                robots: s.robots,
                contacts: s.collisions.robot_obstacle + s.collisions.robot_robot,
                time_to_consensus: s.time_to_consensus,
                min_robot_distance: s.min_robot_distance,
                settled: s.settling.settled,
                time_to_settle: s.settling.time_to_settle,
                contact_ticks: s.contacts.robot_robot_ticks + s.contacts.robot_obstacle_ticks,
                contact_pairs: s.contacts.robot_robot_pairs + s.contacts.robots_touching_obstacles,
            }
        },
    )
}

/// A lockstep in-process run without recording (the unit of benchmarks and sweeps).
pub fn run_in_process(sc: &Scenario) -> RunSummary {
    run(&RunPlan::in_process(sc.clone()), &mut Silent).expect("in-process runs cannot fail")
}

/// The median of `v` (the mean of the middle two for an even count); `None` when empty.
pub(crate) fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    })
}

/// The maps on which every variant brought every robot in without contact (settled or not:
/// only `robust-nsb` settles, so "every variant succeeded" would leave no maps at all).
fn common_successes(results: &[MapResult], variants: &[Variant]) -> Vec<String> {
    let mut maps: Vec<String> = results.iter().map(|r| r.map.clone()).collect();
    maps.sort();
    maps.dedup();
    maps.retain(|m| {
        variants.iter().all(|v| {
            results
                .iter()
                .any(|r| &r.map == m && r.variant == *v && r.reached == r.robots && r.contacts == 0)
        })
    });
    maps
}

pub fn rows(results: &[MapResult], variants: &[Variant]) -> Vec<VariantRow> {
    let common = common_successes(results, variants);
    variants
        .iter()
        .map(|v| {
            let mine: Vec<&MapResult> = results.iter().filter(|r| r.variant == *v).collect();
            let won: Vec<&&MapResult> = mine
                .iter()
                .filter(|r| r.outcome == Outcome::Success)
                .collect();
            let success = won.len();
            VariantRow {
                variant: *v,
                maps: mine.len(),
                success,
                success_share: if mine.is_empty() {
                    0.0
                } else {
                    success as f64 / mine.len() as f64
                },
                contacts: mine.iter().map(|r| r.contacts).sum(),
                contact_ticks: mine.iter().map(|r| r.contact_ticks).sum(),
                contact_pairs: mine.iter().map(|r| r.contact_pairs).sum(),
                in_no_contact: mine
                    .iter()
                    .filter(|r| r.reached == r.robots && r.contacts == 0)
                    .count(),
                median_time_to_consensus: median(
                    won.iter().filter_map(|r| r.time_to_consensus).collect(),
                ),
                median_time_to_consensus_common: median(
                    mine.iter()
                        .filter(|r| common.contains(&r.map))
                        .filter_map(|r| r.time_to_consensus)
                        .collect(),
                ),
                common_maps: common.len(),
                median_settle_lag: median(
                    won.iter()
                        .filter_map(|r| Some(r.time_to_settle? - r.time_to_consensus?))
                        .collect(),
                ),
                failures: mine
                    .iter()
                    .filter(|r| r.outcome != Outcome::Success)
                    .map(|r| (r.map.clone(), r.outcome.name().to_string()))
                    .collect(),
            }
        })
        .collect()
}

/// The table printed at the end (also README's benchmark table).
pub fn table(rows: &[VariantRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| variant | success (in, settled, no contact) | in, no contact | contacts: events / ticks / pairs | median time to consensus: own successes / maps every variant brought in | median settle - consensus | failures |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for r in rows {
        let fails = if r.failures.is_empty() {
            "-".to_string()
        } else {
            let mut by: std::collections::BTreeMap<&str, Vec<&str>> = Default::default();
            for (m, o) in &r.failures {
                by.entry(o.as_str()).or_default().push(m.as_str());
            }
            by.iter()
                .map(|(o, ms)| format!("{o} {}: {}", ms.len(), ms.join(" ")))
                .collect::<Vec<_>>()
                .join("; ")
        };
        let _ = writeln!(
            s,
            "| {} | {}/{} ({:.0}%) | {} | {} / {} / {} | {} / {} ({} maps) | {} | {} |",
            r.variant,
            r.success,
            r.maps,
            100.0 * r.success_share,
            r.in_no_contact,
            r.contacts,
            r.contact_ticks,
            r.contact_pairs,
            secs(r.median_time_to_consensus),
            secs(r.median_time_to_consensus_common),
            r.common_maps,
            secs(r.median_settle_lag),
            fails
        );
    }
    s
}

fn secs(v: Option<f64>) -> String {
    v.map_or("-".into(), |t| format!("{t:.1} s"))
}

/// A bar chart of success shares per variant.
pub fn bar_chart(rows: &[VariantRow], path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let root = SVGBackend::new(path, (720, 120 + 60 * rows.len() as u32)).into_drawing_area();
    let e = |e: DrawingAreaErrorKind<_>| format!("{e:?}");
    root.fill(&WHITE).map_err(e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Maps with every robot in, settled, no contact",
            ("sans-serif", 18),
        )
        .margin(15)
        .x_label_area_size(30)
        .y_label_area_size(230)
        .build_cartesian_2d(0.0..100.0, (0..rows.len()).into_segmented())
        .map_err(e)?;
    let labels: Vec<String> = rows.iter().map(|r| r.variant.label()).collect();
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("% of maps")
        .y_label_formatter(&|v| match v {
            SegmentValue::CenterOf(i) => labels.get(*i).cloned().unwrap_or_default(),
            _ => String::new(),
        })
        .draw()
        .map_err(e)?;
    chart
        .draw_series(rows.iter().enumerate().map(|(i, r)| {
            let mut bar = Rectangle::new(
                [
                    (0.0, SegmentValue::Exact(i)),
                    (100.0 * r.success_share, SegmentValue::Exact(i + 1)),
                ],
                RGBColor(70, 130, 180).filled(),
            );
            bar.set_margin(8, 8, 0, 0);
            bar
        }))
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// `benchmark.csv`'s columns: one line per map and variant.
const RESULT_COLUMNS: &[Column<MapResult>] = &[
    ("map", |r| r.map.clone()),
    ("variant", |r| r.variant.to_string()),
    ("outcome", |r| r.outcome.name().to_string()),
    ("reached", |r| r.reached.to_string()),
    ("robots", |r| r.robots.to_string()),
    ("contacts", |r| r.contacts.to_string()),
    ("time_to_consensus", |r| csv::opt(r.time_to_consensus)),
    ("min_robot_distance", |r| csv::opt(r.min_robot_distance)),
    ("settled", |r| r.settled.to_string()),
    ("time_to_settle", |r| csv::opt(r.time_to_settle)),
    ("contact_ticks", |r| r.contact_ticks.to_string()),
    ("contact_pairs", |r| r.contact_pairs.to_string()),
];

/// Writes `benchmark.csv`, `benchmark.json`, `benchmark.md` and `benchmark.svg` into `dir`.
pub fn write_outputs(dir: &Path, results: &[MapResult], rows: &[VariantRow]) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
    let csv = csv::table(RESULT_COLUMNS, results);
    let w = |name: &str, data: String| {
        std::fs::write(dir.join(name), data).map_err(|e| format!("{name}: {e}"))
    };
    w("benchmark.csv", csv)?;
    w(
        "benchmark.json",
        serde_json::to_string_pretty(&serde_json::json!({ "variants": rows, "runs": results }))
            .map_err(|e| e.to_string())?,
    )?;
    w("benchmark.md", table(rows))?;
    bar_chart(rows, &dir.join("benchmark.svg"))
}

/// Loads every map of a folder (the benchmark's input).
pub fn load_maps(dir: &Path) -> Result<Vec<Scenario>, String> {
    let files = map_files(dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
    if files.is_empty() {
        return Err(format!(
            "{} holds no scenario files (*.toml); make some with `world-server maps`",
            dir.display()
        ));
    }
    files
        .iter()
        .map(|f| Scenario::load(f, &Overrides::default()).map_err(|e| e.to_string()))
        .collect()
}
