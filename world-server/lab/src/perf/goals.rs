//! The bench's goal rows (issue 24): each goal of the in-process engine as one ratio,
//! measured in the same invocation as its baseline.
//!
//! - start-up: a 100,000-robot run from its scenario to the end of its first tick, against
//!   the 2-s goal;
//! - threads: 10,000 robots (`modified-nsb`) on every core against `--threads 1`, the same
//!   run (goal >= 1.8x);
//! - throughput: 100,000 robots on every core, against the goal of 30 ticks/s;
//! - the stage timings' own cost: 10,000 robots with `stage_us` on against off (goal < 2%).
//!
//! Rates come from each run's median tick (`tick_latency_us.p50`): on a machine shared with
//! other work, the median says what a tick costs, where the mean also counts the ticks
//! another process preempted. `--quick` runs every row at small sizes and judges none.

use super::swarm;
use rendezvous_engine::run::summary::RunSummary;
use rendezvous_engine::run::{RunPlan, Silent, run};
use rendezvous_engine::scenario::Scenario;
use rendezvous_engine::workers::Workers;
use serde::Serialize;
use std::fmt::Write as _;
use std::time::Instant;

/// The sizes the goal rows run at.
#[derive(Debug, Clone)]
pub struct GoalSpec {
    /// Robots of the start-up row.
    pub startup_robots: usize,
    /// Robots and ticks of the thread and overhead rows.
    pub mid_robots: usize,
    pub mid_ticks: u64,
    /// Robots and ticks of the throughput row.
    pub big_robots: usize,
    pub big_ticks: u64,
    /// Alternating on/off pairs of the overhead row.
    pub overhead_pairs: usize,
    /// Sizes below the goals': measure, judge nothing.
    pub quick: bool,
}

impl GoalSpec {
    pub fn full() -> Self {
        Self {
            startup_robots: 100_000,
            mid_robots: 10_000,
            mid_ticks: 300,
            big_robots: 100_000,
            big_ticks: 100,
            overhead_pairs: 4,
            quick: false,
        }
    }

    /// Two chunks of robots (the least the pool is used for), a few ticks.
    pub fn quick() -> Self {
        Self {
            startup_robots: 2_000,
            mid_robots: 2 * rendezvous_engine::workers::CHUNK,
            mid_ticks: 20,
            big_robots: 2_000,
            big_ticks: 20,
            overhead_pairs: 1,
            quick: true,
        }
    }
}

/// Which goal a row measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Goal {
    /// Scenario to the end of the first tick, seconds / 2 s (goal < 1).
    FirstTick,
    /// Ticks/s on every core / ticks/s on one (goal >= 1.8).
    Threads,
    /// Ticks/s at 100,000 robots / 30 (goal >= 1).
    Throughput,
    /// Tick time with stage timings / without (goal < 1.02).
    StageTimingOverhead,
}

impl Goal {
    /// The ratio the goal asks for, and whether `ratio` meets it.
    fn judge(self, ratio: f64) -> bool {
        match self {
            Goal::FirstTick => ratio < 1.0,
            Goal::Threads => ratio >= 1.8,
            Goal::Throughput => ratio >= 1.0,
            Goal::StageTimingOverhead => ratio < 1.02,
        }
    }

    fn target(self) -> &'static str {
        match self {
            Goal::FirstTick => "< 1 (2 s)",
            Goal::Threads => ">= 1.8",
            Goal::Throughput => ">= 1 (30 ticks/s)",
            Goal::StageTimingOverhead => "< 1.02",
        }
    }
}

/// One goal, measured: what was run, the two sides of the ratio, and the verdict.
#[derive(Debug, Clone, Serialize)]
pub struct GoalRow {
    pub goal: Goal,
    pub robots: usize,
    /// Ticks of each measured run (1 for the start-up row).
    pub ticks: u64,
    /// Threads of the measured side.
    pub threads: usize,
    /// The measured side: seconds (first tick) or ticks/s (the others).
    pub measured: f64,
    /// What it is divided by: the goal (first tick, throughput) or the baseline measured
    /// beside it (one thread; timings off).
    pub baseline: f64,
    pub ratio: f64,
    pub target: &'static str,
    /// `null` with `--quick` (sizes below the goal's).
    pub met: Option<bool>,
    /// How the row was measured, in words.
    pub how: String,
}

impl GoalRow {
    #[allow(clippy::too_many_arguments)]
    fn new(
        spec: &GoalSpec,
        goal: Goal,
        robots: usize,
        ticks: u64,
        threads: usize,
        (measured, baseline): (f64, f64),
        how: String,
    ) -> Self {
        let ratio = measured / baseline.max(1e-12);
        Self {
            goal,
            robots,
            ticks,
            threads,
            measured,
            baseline,
            ratio,
            target: goal.target(),
            met: (!spec.quick).then(|| goal.judge(ratio)),
            how,
        }
    }
}

/// The seed of every goal row's swarm.
const SEED: u64 = 1;

fn timed_run(sc: &Scenario, workers: Workers, stage_timings: bool) -> Result<RunSummary, String> {
    let plan = RunPlan {
        workers,
        stage_timings,
        ..RunPlan::in_process(sc.clone())
    };
    run(&plan, &mut Silent).map_err(|e| e.to_string())
}

/// Ticks per second of a run's median tick.
pub(super) fn median_rate(s: &RunSummary) -> f64 {
    1e6 / s.tick_latency_us.p50.max(1e-9)
}

fn all_cores() -> Result<Workers, String> {
    Workers::new(Workers::all_cores())
}

/// From building the scenario (parse, validation, seeded placement) to the summary of a
/// one-tick run: an upper bound on the time to the first tick.
fn first_tick(spec: &GoalSpec) -> Result<GoalRow, String> {
    let n = spec.startup_robots;
    let started = Instant::now();
    let sc = swarm(n, 0.01, SEED)?;
    let placed = started.elapsed().as_secs_f64();
    let workers = all_cores()?;
    let threads = workers.threads();
    let s = timed_run(&sc, workers, true)?;
    let secs = started.elapsed().as_secs_f64();
    let how = format!(
        "scenario and placement {placed:.2} s, then a 1-tick run to its summary (tick {:.0} ms)",
        s.tick_latency_us.p50 / 1e3
    );
    Ok(GoalRow::new(
        spec,
        Goal::FirstTick,
        n,
        s.ticks,
        threads,
        (secs, 2.0),
        how,
    ))
}

/// The same run on every core and on one, alternating, each side's best median of two.
fn threads(spec: &GoalSpec) -> Result<GoalRow, String> {
    let n = spec.mid_robots;
    let sc = swarm(n, spec.mid_ticks as f64 * 0.01, SEED)?;
    let workers = all_cores()?;
    let cores = workers.threads();
    let (mut one, mut all) = (0.0f64, 0.0f64);
    for _ in 0..2 {
        one = one.max(median_rate(&timed_run(&sc, Workers::serial(), true)?));
        all = all.max(median_rate(&timed_run(&sc, workers.clone(), true)?));
    }
    let how = format!(
        "modified-nsb, ticks/s of the median tick, best of 2 alternating runs each: {all:.0} on {cores} threads, {one:.0} on 1"
    );
    Ok(GoalRow::new(
        spec,
        Goal::Threads,
        n,
        spec.mid_ticks,
        cores,
        (all, one),
        how,
    ))
}

fn throughput(spec: &GoalSpec) -> Result<GoalRow, String> {
    let n = spec.big_robots;
    let sc = swarm(n, spec.big_ticks as f64 * 0.01, SEED)?;
    let workers = all_cores()?;
    let cores = workers.threads();
    let s = timed_run(&sc, workers, true)?;
    let rate = median_rate(&s);
    let mean = s.ticks as f64 / s.wall_time_s.max(1e-9);
    let how = format!("ticks/s of the median tick (whole run's mean {mean:.1})");
    Ok(GoalRow::new(
        spec,
        Goal::Throughput,
        n,
        s.ticks,
        cores,
        (rate, 30.0),
        how,
    ))
}

/// Timings on and off, alternating; the median tick of each run, the median over each
/// side's runs. One thread, so that no scheduling between workers hides the difference.
fn stage_overhead(spec: &GoalSpec) -> Result<GoalRow, String> {
    let n = spec.mid_robots;
    let sc = swarm(n, spec.mid_ticks as f64 * 0.01, SEED)?;
    let (mut on, mut off) = (Vec::new(), Vec::new());
    for _ in 0..spec.overhead_pairs {
        off.push(
            timed_run(&sc, Workers::serial(), false)?
                .tick_latency_us
                .p50,
        );
        on.push(timed_run(&sc, Workers::serial(), true)?.tick_latency_us.p50);
    }
    let med = |v: Vec<f64>| crate::benchmark::median(v).unwrap_or(0.0);
    let (on, off) = (med(on), med(off));
    let how = format!(
        "1 thread, median tick {on:.0} us with stage timings, {off:.0} us without ({} alternating pairs, median of each side)",
        spec.overhead_pairs
    );
    Ok(GoalRow::new(
        spec,
        Goal::StageTimingOverhead,
        n,
        spec.mid_ticks,
        1,
        (on, off),
        how,
    ))
}

/// Every goal row, in the order of issue 24's goals.
pub fn rows(spec: &GoalSpec, say: &dyn Fn(String)) -> Result<Vec<GoalRow>, String> {
    say(format!(
        "goals: first tick at {} robots",
        spec.startup_robots
    ));
    let first = first_tick(spec)?;
    say(format!("goals: threads at {} robots", spec.mid_robots));
    let thr = threads(spec)?;
    say(format!("goals: throughput at {} robots", spec.big_robots));
    let big = throughput(spec)?;
    say(format!(
        "goals: stage timings' cost at {} robots",
        spec.mid_robots
    ));
    let cost = stage_overhead(spec)?;
    Ok(vec![first, thr, big, cost])
}

/// The goals' table.
pub fn table(rows: &[GoalRow]) -> String {
    let mut s = String::from(
        "\n| goal (in-process) | robots | threads | measured | against | ratio | goal | verdict | how |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let (unit, name) = match r.goal {
            Goal::FirstTick => ("s", "first tick"),
            Goal::Threads => ("ticks/s", "all cores vs --threads 1"),
            Goal::Throughput => ("ticks/s", "ticks/s"),
            Goal::StageTimingOverhead => ("us/tick", "stage timings' cost"),
        };
        let verdict = match r.met {
            Some(true) => "met",
            Some(false) => "not met",
            None => "- (quick)",
        };
        let _ = writeln!(
            s,
            "| {name} | {} | {} | {:.2} {unit} | {:.2} | {:.3} | {} | {verdict} | {} |",
            r.robots, r.threads, r.measured, r.baseline, r.ratio, r.target, r.how
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_goal_is_judged_in_its_direction() {
        assert!(Goal::FirstTick.judge(0.5) && !Goal::FirstTick.judge(1.0));
        assert!(Goal::Threads.judge(1.8) && !Goal::Threads.judge(1.79));
        assert!(Goal::Throughput.judge(1.0) && !Goal::Throughput.judge(0.6));
        assert!(Goal::StageTimingOverhead.judge(1.01) && !Goal::StageTimingOverhead.judge(1.03));
    }

    #[test]
    fn quick_rows_are_measured_and_not_judged() {
        let spec = GoalSpec::quick();
        let r = GoalRow::new(&spec, Goal::Threads, 10, 5, 2, (3.0, 2.0), String::new());
        assert_eq!((r.ratio, r.met), (1.5, None));
        let r = GoalRow::new(
            &GoalSpec::full(),
            Goal::Threads,
            10,
            5,
            2,
            (4.0, 2.0),
            String::new(),
        );
        assert_eq!(r.met, Some(true));
    }
}
