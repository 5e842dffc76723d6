//! The run loop: sense, exchange with the agents, integrate, measure; and its summary.

use crate::digest::Digest;
use crate::geometry::ObstacleMap;
use crate::metrics::Metrics;
use crate::scenario::Scenario;
use crate::sensing::{Frame, Sensor};
use crate::summary::{self, Collisions, RobotSummary, RunSummary};
use crate::transport::{
    AgentLink, InProcess, LinkEvent, LinkEventKind, ProcessAgents, ProcessOptions,
};
use crate::world::{Applied, WorldState, validate_command};
use shared_types::{Command, Point2, Sensing};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Where the agents run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentsMode {
    /// One robot-agent process per robot, over iceoryx2.
    Process,
    /// The agents' library called inside the server.
    InProcess,
}

impl AgentsMode {
    pub fn name(self) -> &'static str {
        match self {
            AgentsMode::Process => "process",
            AgentsMode::InProcess => "in-process",
        }
    }
}

/// How ticks are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Timing {
    /// Every tick waits for every agent's command: deterministic.
    Lockstep,
    /// Ticks follow the wall clock at `1 / dt`.
    Realtime,
}

impl Timing {
    pub fn name(self) -> &'static str {
        match self {
            Timing::Lockstep => "lockstep",
            Timing::Realtime => "realtime",
        }
    }
}

/// A run that could not be carried out (exit code 1); bad input is reported before a run.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct RunError(pub String);

/// Called every few ticks with the progress so far (for a progress bar).
pub trait Observer {
    fn progress(&mut self, _tick: u64, _ticks: u64, _sim_time: f64, _reached: usize) {}
}

/// No progress output.
pub struct Silent;
impl Observer for Silent {}

pub struct RunOptions<'a> {
    pub agents: AgentsMode,
    pub timing: Timing,
    /// How to start process agents (`agents == Process`).
    pub process: Option<ProcessOptions>,
    /// Set from a signal handler: the run stops after the current tick and is summarised.
    pub stop: Option<&'a AtomicBool>,
}

/// Runs `scenario` with agents as `opts` says.
pub fn run(
    scenario: &Scenario,
    opts: &RunOptions<'_>,
    observer: &mut dyn Observer,
) -> Result<RunSummary, RunError> {
    match opts.agents {
        AgentsMode::InProcess => {
            let mut link = InProcess::new(&scenario.agent_configs());
            run_with_link(scenario, &mut link, opts, observer)
        }
        AgentsMode::Process => {
            let mut po = opts
                .process
                .clone()
                .ok_or_else(|| RunError("process agents need process options".into()))?;
            po.lockstep = opts.timing == Timing::Lockstep;
            let mut link = ProcessAgents::start(&scenario.agent_configs(), po)
                .map_err(|e| RunError(format!("the agents could not be started: {e}")))?;
            run_with_link(scenario, &mut link, opts, observer)
        }
    }
}

/// How often the observer hears about progress.
const PROGRESS_EVERY: u64 = 64;

/// Runs `scenario` through any agent link. The physics depends only on the scenario and the
/// commands the link returns; the wall clock is read for latency figures and pacing only.
pub fn run_with_link(
    scenario: &Scenario,
    link: &mut dyn AgentLink,
    opts: &RunOptions<'_>,
    observer: &mut dyn Observer,
) -> Result<RunSummary, RunError> {
    let n = scenario.robot_count();
    let ticks = scenario.ticks();
    let dt = scenario.dt;
    let map = ObstacleMap::new(&scenario.obstacles);
    let mut sensor = Sensor::new(scenario.bounds, scenario.robot);
    let mut world = WorldState::new(scenario.positions.clone());
    let mut metrics = Metrics::new(
        &world.positions,
        scenario.robot.radius,
        scenario.rendezvous,
        scenario.reach_radius,
    );
    let mut digest = Digest::default();
    let mut sensing = vec![Sensing::default(); n];
    let mut frame = Frame::default();
    let mut commands: Vec<Option<Command>> = vec![None; n];
    let mut velocities = vec![Point2::ZERO; n];
    let mut latency_us: Vec<f64> = Vec::with_capacity(ticks.min(10_000_000) as usize);
    let exact_pairs = n <= 512;
    let realtime = opts.timing == Timing::Realtime;
    // When each tick's sensing went out, for the staleness of realtime commands.
    let mut sent_at = vec![Instant::now(); STALENESS_RING];
    let mut staleness = Staleness::new(n, if realtime { ticks as usize } else { 0 });
    let mut events: Vec<LinkEvent> = Vec::new();
    let mut downs = vec![0u64; n];
    let mut ups = vec![0u64; n];
    let mut overruns = 0u64;
    let mut interrupted = false;

    let started = Instant::now();
    let mut tick = 0u64;
    loop {
        let tick_start = Instant::now();
        let t = tick as f64 * dt;
        sensor.sense(&world.positions, &map, tick, t, &mut sensing, &mut frame);
        digest.add_positions(&world.positions);
        metrics.observe(&world.positions, &frame, t);
        if exact_pairs && frame.min_robot_distance.is_infinite() && n > 1 {
            metrics.observe_all_pairs(&world.positions);
        }
        if tick == ticks {
            break;
        }
        if opts.stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            interrupted = true;
            break;
        }

        sent_at[(tick % STALENESS_RING as u64) as usize] = tick_start;
        link.exchange(&sensing, &mut commands)
            .map_err(|e| RunError(format!("tick {tick}: {e}")))?;
        let applied_at = Instant::now();
        for (i, (c, v)) in commands.iter_mut().zip(velocities.iter_mut()).enumerate() {
            let (vel, applied) = validate_command(i as u32, tick, c.as_ref(), realtime);
            if realtime && let (Some(c), Applied::Ok(_)) = (c.as_ref(), applied) {
                let age = tick - c.tick;
                let us = if (age as usize) < STALENESS_RING {
                    let sent = sent_at[(c.tick % STALENESS_RING as u64) as usize];
                    applied_at.duration_since(sent).as_secs_f64() * 1e6
                } else {
                    age as f64 * dt * 1e6
                };
                staleness.record(i, age, us);
            }
            *v = vel;
            metrics.command(i, applied);
            *c = None;
        }
        link.take_events(&mut events);
        for e in events.drain(..) {
            match e.kind {
                LinkEventKind::Down => downs[e.robot as usize] += 1,
                LinkEventKind::Up => ups[e.robot as usize] += 1,
            }
        }
        world.step(&velocities, dt, scenario.robot.max_speed);
        tick += 1;

        let spent = tick_start.elapsed();
        latency_us.push(spent.as_secs_f64() * 1e6);
        if opts.timing == Timing::Realtime {
            let deadline = started + Duration::from_secs_f64(tick as f64 * dt);
            match deadline.checked_duration_since(Instant::now()) {
                Some(wait) => std::thread::sleep(wait),
                None => overruns += 1,
            }
        }
        if tick.is_multiple_of(PROGRESS_EVERY) {
            observer.progress(tick, ticks, tick as f64 * dt, metrics.reached_now);
        }
    }
    observer.progress(tick, ticks, tick as f64 * dt, metrics.reached_now);
    let wall = started.elapsed().as_secs_f64();

    let per_robot: Vec<RobotSummary> = (0..n)
        .map(|i| {
            let x = world.positions[i];
            RobotSummary {
                id: i as u32,
                start: scenario.positions[i].into(),
                final_position: x.into(),
                distance_to_goal: x.distance(scenario.rendezvous),
                reached: metrics.reached(x),
                path_length: metrics.path_length[i],
                mode_ticks: metrics.mode_ticks[i]
                    .iter()
                    .map(|(k, v)| (k.to_string(), v))
                    .collect(),
                missed_commands: metrics.missed[i],
                refused_commands: metrics.refused[i],
                agent_down: downs[i],
                agent_restarts: ups[i],
                staleness: realtime.then(|| staleness.robot(i)),
            }
        })
        .collect();
    let reached = per_robot.iter().filter(|r| r.reached).count();
    let finite = |v: f64| v.is_finite().then_some(v);
    Ok(RunSummary {
        format: summary::FORMAT,
        scenario: scenario.name.clone(),
        controller: scenario.controller.kind.name().into(),
        agents: opts.agents.name().into(),
        mode: opts.timing.name().into(),
        robots: n,
        ticks: tick,
        sim_time: tick as f64 * dt,
        wall_time_s: wall,
        reached,
        all_reached: reached == n,
        time_to_consensus: metrics.time_to_consensus(),
        min_obstacle_distance: finite(metrics.min_obstacle_distance),
        min_robot_distance: finite(metrics.min_robot_distance),
        collisions: Collisions {
            robot_obstacle: metrics.robot_obstacle_contacts,
            robot_robot: metrics.robot_robot_contacts,
        },
        trajectory_digest: digest.hex(),
        tick_latency_us: summary::latency(&mut latency_us),
        per_robot,
        circulation: scenario.controller.circulation.name().into(),
        seed: scenario.seed,
        dt,
        rendezvous: scenario.rendezvous.into(),
        reach_radius: scenario.reach_radius,
        missed_commands: metrics.missed.iter().sum(),
        refused_commands: metrics.refused.iter().sum(),
        overrun_ticks: overruns,
        overrun_share: if tick > 0 {
            overruns as f64 / tick as f64
        } else {
            0.0
        },
        staleness: realtime.then(|| staleness.overall()),
        run_id: opts
            .process
            .as_ref()
            .filter(|_| opts.agents == AgentsMode::Process)
            .map(|p| p.run.to_string()),
        interrupted,
    })
}

/// Ticks of sensing send times kept for staleness.
const STALENESS_RING: usize = 4096;

/// Realtime: how old each applied command was, per robot.
struct Staleness {
    ticks: Vec<Vec<u32>>,
    us: Vec<Vec<f32>>,
}

impl Staleness {
    fn new(n: usize, capacity: usize) -> Self {
        let cap = capacity.min(1 << 20);
        Self {
            ticks: (0..n).map(|_| Vec::with_capacity(cap)).collect(),
            us: (0..n).map(|_| Vec::with_capacity(cap)).collect(),
        }
    }

    fn record(&mut self, i: usize, ticks: u64, us: f64) {
        self.ticks[i].push(ticks.min(u32::MAX as u64) as u32);
        self.us[i].push(us as f32);
    }

    fn summarise<'a>(
        ticks: impl Iterator<Item = &'a u32>,
        us: impl Iterator<Item = &'a f32>,
    ) -> summary::StalenessSummary {
        let mut t: Vec<f64> = ticks.map(|&v| v as f64).collect();
        let mut u: Vec<f64> = us.map(|&v| v as f64).collect();
        summary::StalenessSummary {
            samples: t.len() as u64,
            ticks: summary::latency(&mut t),
            us: summary::latency(&mut u),
        }
    }

    fn robot(&self, i: usize) -> summary::StalenessSummary {
        Self::summarise(self.ticks[i].iter(), self.us[i].iter())
    }

    fn overall(&self) -> summary::StalenessSummary {
        Self::summarise(self.ticks.iter().flatten(), self.us.iter().flatten())
    }
}

/// The modes a summary's robots spent most ticks in, for the table.
pub fn dominant_modes(summary: &RunSummary) -> Vec<(String, u64)> {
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
