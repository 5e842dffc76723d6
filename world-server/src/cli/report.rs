//! What a person sees: the progress bar while a run goes and the table at its end.

use super::printable::printable;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rendezvous_engine::run::ProgressSink;
use rendezvous_engine::run::plan::Timing;
use rendezvous_engine::run::summary::RunSummary;
use std::fmt::Write;
use std::time::Instant;

/// A progress bar on stderr (hidden when stderr is not a terminal): sim time, ticks/s,
/// robots reached.
pub struct Progress {
    bar: ProgressBar,
    robots: usize,
    started: Instant,
}

impl Progress {
    pub fn new(ticks: u64, robots: usize) -> Self {
        let bar = ProgressBar::with_draw_target(Some(ticks), ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template("{bar:30.cyan/blue} {percent:>3}%  {msg}  eta {eta}")
                .expect("static template")
                .progress_chars("=> "),
        );
        Self {
            bar,
            robots,
            started: Instant::now(),
        }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl ProgressSink for Progress {
    fn progress(&mut self, tick: u64, _ticks: u64, sim_time: f64, reached: usize) {
        let rate = tick as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
        self.bar.set_position(tick);
        self.bar.set_message(format!(
            "sim {sim_time:8.2} s  {rate:9.0} ticks/s  reached {reached}/{}",
            self.robots
        ));
    }
}

fn opt(v: Option<f64>, unit: &str) -> String {
    v.map_or("-".into(), |v| format!("{v:.3}{unit}"))
}

/// The end-of-run table.
pub fn table(s: &RunSummary) -> String {
    let mut out = String::new();
    for (k, v) in rows(s) {
        let _ = writeln!(out, "  {k:<18} {v}");
    }
    extras(s, &mut out);
    out
}

/// Ours with its circulation, or `custom` with the `--agent-cmd` that moved the robots.
fn controller(s: &RunSummary) -> String {
    match &s.agent_cmd {
        Some(cmd) => format!("{} (`{cmd}`)", s.controller),
        None => format!("{} (circulation {})", s.controller, s.circulation),
    }
}

/// What the agents said they run when they joined, robots grouped by it (text from the
/// agents made safe for a terminal).
fn agents_said(s: &RunSummary) -> String {
    use shared_types::hello::ranges;
    let r = &s.reported;
    let mut parts: Vec<String> = r
        .reported_controllers
        .iter()
        .map(|g| {
            let robots = if g.robots.len() == 1 {
                "robot"
            } else {
                "robots"
            };
            printable(&format!(
                "{} ({}): {robots} {}",
                g.controller,
                g.version,
                ranges(&g.robots)
            ))
        })
        .collect();
    if !r.unreported_robots.is_empty() {
        parts.push(format!("nothing: robots {}", ranges(&r.unreported_robots)));
    }
    parts.join("; ")
}

/// The rows every run has.
fn rows(s: &RunSummary) -> Vec<(&'static str, String)> {
    vec![
        ("scenario", s.scenario.clone()),
        ("controller", controller(s)),
        ("agents said", agents_said(s)),
        ("agents / mode", format!("{} / {}", s.agents, s.mode)),
        (
            "robots reached",
            format!(
                "{} of {}{}",
                s.reached,
                s.robots,
                if s.all_reached { "  (all)" } else { "" }
            ),
        ),
        ("time to consensus", opt(s.time_to_consensus, " s")),
        ("settled", settling(s)),
        ("outcome", s.outcome.name().to_string()),
        (
            "collisions",
            format!(
                "robot-obstacle {}, robot-robot {}",
                s.collisions.robot_obstacle, s.collisions.robot_robot
            ),
        ),
        (
            "contact ticks",
            format!(
                "robot-obstacle {} ({} robots), robot-robot {} ({} pairs)",
                s.contacts.robot_obstacle_ticks,
                s.contacts.robots_touching_obstacles,
                s.contacts.robot_robot_ticks,
                s.contacts.robot_robot_pairs
            ),
        ),
        (
            "min distance",
            format!(
                "to obstacle {}, between robots {}",
                opt(s.min_obstacle_distance, ""),
                opt(s.min_robot_distance, "")
            ),
        ),
        (
            "missed commands",
            format!("{} ({} refused)", s.missed_commands, s.refused_commands),
        ),
        (
            "ticks",
            format!(
                "{} ({:.2} s simulated{})",
                s.ticks,
                s.sim_time,
                if s.interrupted { ", interrupted" } else { "" }
            ),
        ),
        (
            "tick latency",
            format!(
                "p50 {:.1} us, p99 {:.1} us, max {:.1} us",
                s.tick_latency_us.p50, s.tick_latency_us.p99, s.tick_latency_us.max
            ),
        ),
        (
            "wall time",
            format!(
                "{:.3} s ({:.0} ticks/s)",
                s.wall_time_s,
                s.ticks as f64 / s.wall_time_s.max(1e-9)
            ),
        ),
        ("digest", s.trajectory_digest.clone()),
    ]
}

/// The rows only some runs have: recording, modes, realtime timing, agents down, robots
/// not reached.
fn extras(s: &RunSummary, out: &mut String) {
    if let Some(r) = &s.recorder {
        let _ = writeln!(out, "  {:<18} {}", "recording", r.table_line());
    }
    let modes = dominant_modes(s);
    if !modes.is_empty() {
        let total: u64 = modes.iter().map(|m| m.1).sum();
        let shares: Vec<String> = modes
            .iter()
            .map(|(k, v)| format!("{k} {:.0}%", 100.0 * *v as f64 / total as f64))
            .collect();
        let _ = writeln!(out, "  {:<18} {}", "modes", shares.join(", "));
    }
    realtime_rows(s, out);
    if let Some(f) = &s.agents_failed {
        let _ = writeln!(out, "  {:<18} {}", "AGENTS FAILED", f.table_line(s.robots));
    }
    down_row(s, out);
    teardown_row(s, out);
    not_reached_row(s, out);
}

/// Process runs: how the agents ended, so agents killed at the end are not silent.
fn teardown_row(s: &RunSummary, out: &mut String) {
    // Agents started by hand (`--spawn-skip`) are neither waited for nor counted.
    let Some(t) = s.teardown.filter(|t| t.agents_exited + t.agents_killed > 0) else {
        return;
    };
    let killed = match t.agents_killed {
        0 => String::new(),
        k => format!(", {k} killed when the stop grace ran out"),
    };
    let _ = writeln!(
        out,
        "  {:<18} {} exited after their stop{killed} ({:.2} s)",
        "agents stopped", t.agents_exited, t.seconds
    );
}

/// How many robots a list row names before it says "and N more".
const LISTED: usize = 10;

/// `items` (the first [`LISTED`] of `total`) joined, with "and N more" for the rest.
fn listed(items: Vec<String>, total: usize) -> String {
    let more = total.saturating_sub(items.len());
    let mut line = items.join(", ");
    if more > 0 {
        let _ = write!(line, ", and {more} more");
    }
    line
}

/// Realtime runs: how old applied commands were, and how many ticks overran `dt`.
fn realtime_rows(s: &RunSummary, out: &mut String) {
    if s.mode != Timing::Realtime {
        return;
    }
    if let Some(st) = &s.staleness {
        // Ticks are what the controller saw; milliseconds what a reader compares with a
        // network's latency (the mean at `dt` per tick, the p99 as measured).
        let _ = writeln!(
            out,
            "  {:<18} mean {:.2} ticks ({:.1} ms), p99 {:.1} ticks ({:.1} ms) ({} commands)",
            "staleness",
            st.mean_ticks,
            st.mean_ticks * s.dt * 1e3,
            st.ticks.p99,
            st.us.p99 / 1e3,
            st.samples
        );
    }
    let _ = writeln!(
        out,
        "  {:<18} {} ticks ({:.1}%)",
        "overruns",
        s.overrun_ticks,
        100.0 * s.overrun_share
    );
}

/// Robots whose agent went down, so a killed agent is not just a missed-command count.
fn down_row(s: &RunSummary, out: &mut String) {
    let down: Vec<_> = s.per_robot.iter().filter(|r| r.agent_down > 0).collect();
    if down.is_empty() {
        return;
    }
    let shown = down
        .iter()
        .take(LISTED)
        .map(|r| {
            format!(
                "robot {} down {}x, restarted {}x",
                r.id, r.agent_down, r.agent_restarts
            )
        })
        .collect();
    let _ = writeln!(out, "  {:<18} {}", "agents down", listed(shown, down.len()));
}

/// The first robots not reached and a count of the rest (512 ids on one line helped nobody).
fn not_reached_row(s: &RunSummary, out: &mut String) {
    let stuck: Vec<_> = s.per_robot.iter().filter(|r| !r.reached).collect();
    if stuck.is_empty() {
        return;
    }
    let shown = stuck
        .iter()
        .take(LISTED)
        .map(|r| format!("{} ({:.1} from goal)", r.id, r.distance_to_goal))
        .collect();
    let _ = writeln!(
        out,
        "  {:<18} {}",
        "not reached",
        listed(shown, stuck.len())
    );
}

/// The modes a summary's robots spent most ticks in, for the table.
fn dominant_modes(summary: &RunSummary) -> Vec<(String, u64)> {
    let mut total: std::collections::BTreeMap<String, u64> = Default::default();
    for r in &summary.per_robot {
        for (k, v) in &r.mode_ticks {
            *total.entry(k.clone()).or_default() += v;
        }
    }
    let mut v: Vec<_> = total.into_iter().filter(|(_, t)| *t > 0).collect();
    v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    v
}

/// The run table's settling lines: whether and when, the final spread, the window speeds,
/// effort and chatter over the robots.
fn settling(s: &RunSummary) -> String {
    let r = &s.settling;
    let robots = s.per_robot.iter().map(|r| &r.settling);
    let max_window = robots
        .clone()
        .map(|r| r.mean_speed_window)
        .fold(0.0, f64::max);
    let effort: f64 = robots.clone().map(|r| r.control_effort).sum();
    let chatter = robots.map(|r| r.chatter).sum::<f64>() / s.per_robot.len().max(1) as f64;
    let when = match r.time_to_settle {
        Some(t) if r.settled => format!("yes, at {t:.3} s"),
        _ => "no".to_string(),
    };
    format!(
        "{when}; final spread {:.3}, mean speed over the last {} s up to {:.3}, \
         effort {:.1}, chatter {:.4}",
        r.final_spread, r.settle_window, max_window, effort, chatter
    )
}
