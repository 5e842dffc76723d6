//! The soak's checks, each a figure against its tolerance, and the table that shows them.

use super::salvage::Salvaged;
use super::series::{Level, Sample, level};
use super::{SoakReport, SoakSpec, Watched};
use rendezvous_engine::scenario::Scenario;
use serde::Serialize;
use serde_json::Value;
use std::path::PathBuf;

/// Resident memory may grow this much (a share) from the start window to the end window.
pub const RSS_GROWTH: f64 = 0.10;
/// Open files may grow by this many: two agents joining at the sample (a joining agent
/// holds five more than a joined one, `process.rs`), and none more.
pub const SERVER_FILES_GROWTH: i64 = 10;
pub const RECORDER_FILES_GROWTH: i64 = 4;
/// The run's shared memory may grow this much (a share): restarted agents' objects are
/// made before their dead predecessors' are cleaned up.
pub const SHM_GROWTH: f64 = 0.05;
/// The burst's drops may differ this much (a share) from `robots x window ticks x drop`:
/// robots whose agent was down in a window have no command to drop, and it is a draw.
pub const BURST_TOLERANCE: f64 = 0.10;
/// The salvaged recording may end at most this long (simulated s) before the recorder died.
pub const MAX_LOST_S: f64 = 1.0;

/// One check: what it says, whether it held, and the figures behind it.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    pub name: String,
    pub ok: bool,
    pub detail: String,
}

fn check(name: &str, ok: bool, detail: String) -> Check {
    Check {
        name: name.into(),
        ok,
        detail,
    }
}

/// What was known once the server had exited.
pub struct After<'a> {
    pub summary: &'a Value,
    pub scenario: &'a Scenario,
    pub exit: Option<i32>,
    /// The run's `/dev/shm` objects and folders still there.
    pub leftovers: Vec<PathBuf>,
    /// Processes that still name the run.
    pub stragglers: Vec<u32>,
    /// Wall seconds from the recorder's kill to the server saying it died.
    pub recorder_notice_s: Option<f64>,
    /// `recorder salvage` on the partial file (`None`: no recorder death to salvage).
    pub salvaged: Option<Result<Salvaged, String>>,
}

/// The figures the checks read.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Figures {
    pub server_rss: Option<Level>,
    pub recorder_rss: Option<Level>,
    pub server_files: Option<Level>,
    pub recorder_files: Option<Level>,
    pub shm_bytes: Option<Level>,
    pub shm_files: Option<Level>,
    pub samples: usize,
    pub ticks: u64,
    pub planned_ticks: u64,
    pub overrun_share: f64,
    pub kills: usize,
    pub agent_down: u64,
    pub agent_restarts: u64,
    pub dropped_commands: u64,
    /// `robots x ticks inside the burst windows x drop`.
    pub burst_expected: f64,
    /// Simulated s at which the server noticed the recorder's death (its frames x dt).
    pub recorder_noticed_s: Option<f64>,
    /// Simulated s of the kill: the notice less the wall time from the kill to the notice.
    pub recorder_killed_s: Option<f64>,
    pub salvaged: Option<Salvaged>,
    /// Simulated s between the kill and the salvaged file's last message.
    pub lost_s: Option<f64>,
}

fn sum(summary: &Value, key: &str) -> u64 {
    robots(summary, key).iter().sum()
}

fn robots(summary: &Value, key: &str) -> Vec<u64> {
    summary["per_robot"].as_array().map_or(Vec::new(), |a| {
        a.iter().map(|r| r[key].as_u64().unwrap_or(0)).collect()
    })
}

/// Every check of the soak, in the order of the table.
pub fn all(spec: &SoakSpec, w: &Watched, a: &After<'_>) -> (Vec<Check>, Figures) {
    let mut f = Figures {
        samples: w.samples.len(),
        ..Figures::default()
    };
    let mut out = vec![];
    out.push(ran_to_the_end(a, &mut f));
    out.extend(memory_and_files(spec, w, &mut f));
    out.extend(kills(w, a, &mut f));
    out.push(burst(a, &mut f));
    out.extend(recorder(w, a, &mut f));
    out.push(nothing_left(a));
    (out, f)
}

fn ran_to_the_end(a: &After<'_>, f: &mut Figures) -> Check {
    let s = a.summary;
    f.ticks = s["ticks"].as_u64().unwrap_or(0);
    f.planned_ticks = a.scenario.ticks();
    f.overrun_share = s["overrun_share"].as_f64().unwrap_or(0.0);
    let died = s["recorder"]["died"].as_bool() == Some(true);
    // A run whose recorder died exits 1 once it is over (docs/run-contract.md).
    let expected = if died { 1 } else { 0 };
    let interrupted = s["interrupted"].as_bool() != Some(false);
    check(
        "the run went on to its end",
        f.ticks == f.planned_ticks && !interrupted && a.exit == Some(expected),
        format!(
            "{} of {} ticks, interrupted {interrupted}, server exit {:?} (expected {expected})",
            f.ticks, f.planned_ticks, a.exit
        ),
    )
}

/// A check on a level: passed when `ok` of it; its detail the base and end (`moved`: how
/// far, against the limit) and the range, each figure written by `unit`. No level (a window
/// without samples) fails.
fn level_check(
    name: &str,
    l: Option<Level>,
    ok: impl Fn(&Level) -> bool,
    moved: impl Fn(&Level) -> String,
    unit: &dyn Fn(u64) -> String,
) -> Check {
    match l {
        Some(l) => check(
            name,
            ok(&l),
            format!(
                "{} -> {} ({}), range {} to {}",
                unit(l.base),
                unit(l.end),
                moved(&l),
                unit(l.min),
                unit(l.max)
            ),
        ),
        None => check(name, false, "no samples in the start or end window".into()),
    }
}

/// At most `max` growth, as a share of the base.
fn growth_check(name: &str, l: Option<Level>, max: f64, unit: &dyn Fn(u64) -> String) -> Check {
    let moved = |l: &Level| format!("{:+.1}%, at most {:+.0}%", 100.0 * l.growth(), 100.0 * max);
    level_check(name, l, |l| l.growth() <= max, moved, unit)
}

/// At most `max` more than the base.
fn change_check(name: &str, l: Option<Level>, max: i64) -> Check {
    let moved = |l: &Level| format!("{:+}, at most +{max}", l.change());
    level_check(name, l, |l| l.change() <= max, moved, &|v| v.to_string())
}

fn memory_and_files(spec: &SoakSpec, w: &Watched, f: &mut Figures) -> Vec<Check> {
    let s = &w.samples;
    let base = spec.base_window();
    let end = spec.end_window(spec.duration_s);
    // The recorder's end is the moment before its death.
    let rec_end = spec.end_window(w.recorder_kill.map_or(spec.duration_s, |k| k.0));
    f.server_rss = level(s, |s| s.server_rss, base, end);
    f.recorder_rss = level(s, |s| s.recorder_rss, base, rec_end);
    f.server_files = level(s, |s| s.server_files, base, end);
    f.recorder_files = level(s, |s| s.recorder_files, base, rec_end);
    f.shm_bytes = level(s, |s| Some(s.shm_bytes), base, end);
    f.shm_files = level(s, |s| Some(s.shm_files), base, end);
    let mb = |b: u64| format!("{:.1} MB", b as f64 / 1e6);
    vec![
        growth_check("server RSS flat", f.server_rss, RSS_GROWTH, &mb),
        growth_check("recorder RSS flat", f.recorder_rss, RSS_GROWTH, &mb),
        change_check(
            "server open files flat",
            f.server_files,
            SERVER_FILES_GROWTH,
        ),
        change_check(
            "recorder open files flat",
            f.recorder_files,
            RECORDER_FILES_GROWTH,
        ),
        growth_check("/dev/shm bytes flat", f.shm_bytes, SHM_GROWTH, &mb),
    ]
}

fn kills(w: &Watched, a: &After<'_>, f: &mut Figures) -> Vec<Check> {
    let s = a.summary;
    f.kills = w.chaos.kills.len();
    f.agent_down = sum(s, "agent_down");
    f.agent_restarts = sum(s, "agent_restarts");
    let made = w.chaos.per_robot(a.scenario.robot_count());
    let differ = |key: &str| -> Vec<usize> {
        let got = robots(s, key);
        (0..made.len())
            .filter(|&i| got.get(i).copied().unwrap_or(0) != made[i])
            .collect()
    };
    let (down, up) = (differ("agent_down"), differ("agent_restarts"));
    let robots_differ = |v: &[usize]| {
        if v.is_empty() {
            String::new()
        } else {
            format!("; robots that differ: {v:?}")
        }
    };
    vec![
        check(
            "every agent kill in the summary",
            f.kills > 0 && f.agent_down == f.kills as u64 && down.is_empty(),
            format!(
                "{} kills made, {} agent_down in per_robot{}",
                f.kills,
                f.agent_down,
                robots_differ(&down)
            ),
        ),
        check(
            "every killed agent restarted",
            f.agent_restarts == f.kills as u64 && up.is_empty(),
            format!(
                "{} kills made, {} agent_restarts in per_robot{}",
                f.kills,
                f.agent_restarts,
                robots_differ(&up)
            ),
        ),
    ]
}

fn burst(a: &After<'_>, f: &mut Figures) -> Check {
    let sc = a.scenario;
    let ticks = f.ticks;
    let expected: f64 = (0..ticks)
        .map(|t| sc.fault_schedule.drop_at(t))
        .sum::<f64>()
        * sc.robot_count() as f64;
    f.burst_expected = expected;
    f.dropped_commands = a.summary["dropped_commands"].as_u64().unwrap_or(0);
    let ratio = f.dropped_commands as f64 / expected;
    check(
        "the bursts dropped at their rate",
        expected > 0.0 && (ratio - 1.0).abs() <= BURST_TOLERANCE,
        format!(
            "{} commands dropped, {expected:.0} expected ({:.3} of it, within ±{:.0}%)",
            f.dropped_commands,
            ratio,
            100.0 * BURST_TOLERANCE
        ),
    )
}

fn recorder(w: &Watched, a: &After<'_>, f: &mut Figures) -> Vec<Check> {
    let r = &a.summary["recorder"];
    let died = r["died"].as_bool() == Some(true);
    let reported = check(
        "the recorder's death reported",
        w.recorder_kill.is_some() && died,
        format!(
            "killed at {}, summary recorder.died {died}, partial {}",
            w.recorder_kill
                .map_or("never (no recorder found)".into(), |k| format!(
                    "{:.1} s",
                    k.0
                )),
            r["path"].as_str().unwrap_or("-")
        ),
    );
    let dt = a.scenario.dt;
    f.recorder_noticed_s = r["frames"].as_u64().filter(|_| died).map(|n| n as f64 * dt);
    f.recorder_killed_s = f
        .recorder_noticed_s
        .zip(a.recorder_notice_s)
        .map(|(n, wall)| (n - wall).max(0.0));
    let salvaged = match &a.salvaged {
        Some(Ok(s)) => {
            f.salvaged = Some(s.clone());
            let killed = f.recorder_killed_s.or(f.recorder_noticed_s).unwrap_or(0.0);
            let lost = killed - s.last_message_s;
            f.lost_s = Some(lost);
            check(
                "the partial recording salvaged, <= 1 s lost",
                lost <= MAX_LOST_S,
                format!(
                    "{} messages, the last at {:.2} s; recorder killed at {killed:.2} s (noticed at {:.2} s): {lost:.2} s lost",
                    s.messages,
                    s.last_message_s,
                    f.recorder_noticed_s.unwrap_or(0.0)
                ),
            )
        }
        Some(Err(e)) => check(
            "the partial recording salvaged, <= 1 s lost",
            false,
            e.clone(),
        ),
        None => check(
            "the partial recording salvaged, <= 1 s lost",
            false,
            "no partial recording to salvage".into(),
        ),
    };
    vec![reported, salvaged]
}

fn nothing_left(a: &After<'_>) -> Check {
    let mut left: Vec<String> = a
        .leftovers
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    left.extend(a.stragglers.iter().map(|p| format!("process {p}")));
    check(
        "nothing left in /dev/shm, the run root or the process table",
        left.is_empty(),
        if left.is_empty() {
            "nothing".into()
        } else {
            left.join(", ")
        },
    )
}

/// The soak's table: what ran, then every check with its figures.
pub fn table(r: &SoakReport, samples: &[Sample]) -> String {
    let s = &r.spec;
    let f = &r.figures;
    let mut out = format!(
        "soak: {} agent processes (iceoryx2), realtime 100 Hz, {:.0} s, recording on, seed {}\n\
         scheduling: {}\n\
         {} agent kills (one every {} s), recorder killed at {}, {:.0}% command drop for {} s every {} s from {} s\n\
         {} samples (every {} s), {} of {} ticks, overrun share {:.4}, wall {:.0} s\n\n",
        s.agents,
        s.duration_s,
        s.seed,
        r.scheduling,
        f.kills,
        s.kill_every_s,
        r.recorder_killed_at
            .map_or("never".into(), |t| format!("{t:.1} s")),
        100.0 * s.burst.drop,
        s.burst.for_s,
        s.burst.every_s,
        s.burst.from_s,
        samples.len(),
        s.sample_every_s,
        f.ticks,
        f.planned_ticks,
        f.overrun_share,
        r.wall_s
    );
    let width = r.checks.iter().map(|c| c.name.len()).max().unwrap_or(0);
    for c in &r.checks {
        out += &format!(
            "{}  {:<width$}  {}\n",
            if c.ok { "PASS" } else { "FAIL" },
            c.name,
            c.detail
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::soak::chaos::{Chaos, Kill};
    use serde_json::json;

    fn spec() -> SoakSpec {
        SoakSpec {
            duration_s: 60.0,
            agents: 3,
            ..SoakSpec::full(PathBuf::new(), PathBuf::new(), PathBuf::new())
        }
    }

    /// The scenario [`spec`] runs.
    fn scenario() -> Scenario {
        let toml = spec().scenario_toml();
        Scenario::parse(&toml, "s.toml".as_ref(), &Default::default()).unwrap()
    }

    fn watched(kills: &[u32]) -> Watched {
        let mut chaos = Chaos::new(&spec());
        chaos.kills = kills
            .iter()
            .map(|&robot| Kill {
                t: 5.0,
                robot,
                pid: 1,
            })
            .collect();
        Watched {
            samples: Vec::new(),
            chaos,
            recorder_kill: None,
        }
    }

    fn summary(down: [u64; 3], up: [u64; 3]) -> Value {
        let per: Vec<Value> = (0..3)
            .map(|i| json!({"agent_down": down[i], "agent_restarts": up[i]}))
            .collect();
        json!({"per_robot": per, "dropped_commands": 0})
    }

    fn after<'a>(summary: &'a Value, scenario: &'a Scenario) -> After<'a> {
        After {
            summary,
            scenario,
            exit: Some(1),
            leftovers: Vec::new(),
            stragglers: Vec::new(),
            recorder_notice_s: None,
            salvaged: None,
        }
    }

    /// Kills are matched to the summary robot by robot: the same total on other robots is
    /// no pass, and a kill never restarted is named.
    #[test]
    fn kills_must_match_the_summary_robot_by_robot() {
        let sc = scenario();
        let w = watched(&[0, 2, 2]);
        let mut f = Figures::default();
        let ok = summary([1, 0, 2], [1, 0, 2]);
        assert!(kills(&w, &after(&ok, &sc), &mut f).iter().all(|c| c.ok));
        let moved = summary([2, 0, 1], [1, 0, 2]);
        let c = kills(&w, &after(&moved, &sc), &mut f);
        assert!(!c[0].ok && c[0].detail.contains("[0, 2]"), "{c:?}");
        assert!(c[1].ok);
        let lost = summary([1, 0, 2], [1, 0, 1]);
        let c = kills(&w, &after(&lost, &sc), &mut f);
        assert!(c[0].ok && !c[1].ok, "{c:?}");
    }

    /// The burst is held to robots x window ticks x drop: no drop at all fails.
    #[test]
    fn the_burst_is_held_to_its_expected_drops() {
        let sc = scenario();
        let mut f = Figures {
            ticks: 6000,
            ..Figures::default()
        };
        let s = summary([0; 3], [0; 3]);
        assert!(!burst(&after(&s, &sc), &mut f).ok);
        assert_eq!(f.burst_expected, 3.0 * 1000.0 * 0.5);
        let s = json!({"dropped_commands": 1530});
        assert!(burst(&after(&s, &sc), &mut f).ok);
    }
}
