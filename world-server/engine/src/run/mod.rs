//! Carrying out a resolved [`RunPlan`]: the agent link and the recording are set up, the
//! tick pipeline runs under its observers and pacing, and the summary is built.

pub mod agent_failure;
mod frames;
pub mod observe;
mod outcome_observers;
mod pacing;
pub mod plan;
pub mod reported;
mod staleness;
pub mod summary;

use crate::record::{FrameSink, InProcessRecording, ProcessRecording, Tee, world_info};
use crate::sim::classify::Outcome;
use crate::sim::digest::Digest;
use crate::sim::stages::{Stage, StageTimes};
use crate::sim::{Simulation, StepError};
use crate::transport::run_dir::RunDir;
use crate::transport::{AgentLink, LinkError};
use frames::FrameRecorder;
use observe::{AgentCounts, Beside, Observers, ProgressObserver};
use outcome_observers::{ContactObserver, SettlingObserver};
use pacing::Pacer;
use recorder::RecordOptions;
use recorder::WorldInfo;
use recorder::handoff::Behind;
use recorder::ws::{FinalState, LiveReport, LiveServeError, LiveServer};
use shared_types::AgentConfig;
use shared_types::services::RunId;
use staleness::Staleness;
use std::collections::BTreeMap;
use std::sync::atomic::Ordering;
use std::time::Duration;
use summary::RunSummary;

pub use observe::{Observer, ProgressSink, Silent, WallClock};
pub use plan::{Agents, AgentsMode, LiveHold, LiveRequest, RecordRequest, RunPlan, Timing};

/// A run that could not be carried out (exit code 1); bad input is refused before a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Step(#[from] StepError),
    #[error("the agents could not be started: {0}")]
    Agents(#[source] LinkError),
    #[error("the recorder could not be started: {0}")]
    Recorder(#[source] recorder::RecordError),
    /// Writing the recording failed.
    #[error("{0}")]
    Record(#[source] recorder::RecordError),
    #[error("{0}")]
    RunDir(String),
    #[error(transparent)]
    Live(#[from] LiveServeError),
}

/// The run's settings for the recording's metadata.
/// The recording's world, naming what moved the robots: `custom` and the `agent_cmd`
/// setting under `--agent-cmd`, never the scenario's controller in its place.
fn run_info(plan: &RunPlan) -> recorder::WorldInfo {
    let mut info = world_info(&plan.scenario, settings(plan));
    info.controller = plan.controller().name().into();
    info
}

fn settings(plan: &RunPlan) -> BTreeMap<String, String> {
    let sc = &plan.scenario;
    let mut m = BTreeMap::new();
    m.insert("agents".into(), plan.agents_mode().name().into());
    m.insert("mode".into(), plan.timing.name().into());
    m.insert("transport".into(), plan.agents.transport.id().name().into());
    if let Some(run) = plan.run_id() {
        m.insert("run_id".into(), run.to_string());
    }
    m.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    if let Some(cmd) = plan.agent_cmd() {
        m.insert("agent_cmd".into(), cmd.into());
    }
    if let Ok(f) = serde_json::to_string(&sc.fault_defaults) {
        m.insert("faults".into(), f);
    }
    if sc.faults.iter().any(|f| *f != sc.fault_defaults) {
        m.insert(
            "faults_per_robot".into(),
            serde_json::to_string(&sc.faults).unwrap_or_default(),
        );
    }
    m
}

/// Carries out `plan`, recording it if asked; a live view closes with the run.
pub fn run(plan: &RunPlan, progress: &mut dyn ProgressSink) -> Result<RunSummary, RunError> {
    run_keeping_live(plan, progress).map(|f| f.summary)
}

/// A finished run, and its live view while `--live-hold` keeps it serving the final state.
pub struct Finished {
    pub summary: RunSummary,
    pub live: Option<HeldLive>,
}

/// A finished run's live view, serving its final state until [`hold`](Self::hold) ends
/// (dropping it closes it at once).
pub struct HeldLive {
    server: LiveServer,
    hold: LiveHold,
}

impl HeldLive {
    pub fn addr(&self) -> std::net::SocketAddr {
        self.server.addr()
    }

    /// Serves until `stop` says so or the hold's time is up, then closes; what it did, the
    /// hold included.
    pub fn hold(self, stop: &dyn Fn() -> bool) -> LiveReport {
        let at_most = match self.hold {
            LiveHold::UntilStopped => None,
            LiveHold::AtMost(d) => Some(d),
        };
        self.server.hold(stop, at_most)
    }
}

/// Carries out `plan`; with `--live-hold` the live view is handed back still serving.
/// The plan's transport opens the link; agent processes get a run folder and a recorder
/// process, agents inside the server an in-process recording.
pub fn run_keeping_live(
    plan: &RunPlan,
    progress: &mut dyn ProgressSink,
) -> Result<Finished, RunError> {
    if let Some(why) = plan.agents.transport.missing() {
        return Err(RunError::Agents(LinkError(why.into())));
    }
    let open = |configs: &[AgentConfig]| plan.agents.open(configs, plan.lockstep(), &plan.workers);
    match &plan.agents.process {
        None => run_in_server(plan, open, progress),
        Some(p) => run_with_agent_processes(plan, &p.run, p.join_timeout, open, progress),
    }
}

/// A run whose agents live inside the server: the recording is written here.
fn run_in_server(
    plan: &RunPlan,
    open: impl FnOnce(&[AgentConfig]) -> Result<Box<dyn AgentLink>, LinkError>,
    progress: &mut dyn ProgressSink,
) -> Result<Finished, RunError> {
    let mut link = open(&plan.scenario.agent_configs()).map_err(RunError::Agents)?;
    let info = || run_info(plan);
    let live = start_live(plan, info())?;
    // Lockstep waits for the recording thread (every frame recorded, as on the tick path);
    // realtime drops what it cannot take in time, counted, rather than lose its pace.
    let behind = if plan.lockstep() {
        Behind::Wait
    } else {
        Behind::Drop
    };
    let mut rec = match &plan.record {
        Some(r) => Some(
            InProcessRecording::create(&r.path, info(), r.options, behind)
                .map_err(RunError::Record)?,
        ),
        None => None,
    };
    let mut tee = Tee {
        record: rec.as_mut().map(|r| r as &mut dyn FrameSink),
        live: live.as_ref(),
    };
    let sink = tee.is_active().then_some(&mut tee as &mut dyn FrameSink);
    let mut summary = run_with_link(plan, link.as_mut(), sink, progress)?;
    summary.teardown = link.shut_down();
    if let Some(r) = rec.as_mut() {
        summary.recorder = r
            .finish(&reported::in_process_hellos(plan))
            .map_err(RunError::Record)?;
    }
    Ok(end_live(plan, live, summary))
}

/// A run whose agents are processes (here over iceoryx2, or anywhere over Zenoh): the run
/// folder, the recorder process reading frames over iceoryx2 on this host, the live view,
/// then the link `start` opens for the scenario's agents.
fn run_with_agent_processes(
    plan: &RunPlan,
    run: &RunId,
    join_timeout: Duration,
    start: impl FnOnce(&[AgentConfig]) -> Result<Box<dyn AgentLink>, LinkError>,
    progress: &mut dyn ProgressSink,
) -> Result<Finished, RunError> {
    let _dir = RunDir::create(run).map_err(RunError::RunDir)?;
    // Frames are always published in process runs, so a recorder can attach by hand;
    // with recording on, the server starts one and waits until it listens.
    let record = plan.record.as_ref();
    let spawn = record.map(|r| (r.path.as_path(), r.recorder_bin.as_path()));
    let options = record.map_or_else(RecordOptions::default, |r| r.options);
    let info = run_info(plan);
    let live = start_live(plan, info.clone())?;
    let mut rec = ProcessRecording::start(run, &info, spawn, options, join_timeout)
        .map_err(RunError::Recorder)?;
    let mut link = start(&plan.scenario.agent_configs()).map_err(RunError::Agents)?;
    let mut tee = Tee {
        record: Some(&mut rec),
        live: live.as_ref(),
    };
    let mut summary = run_with_link(plan, link.as_mut(), Some(&mut tee), progress)?;
    let hellos = reported::process_hellos(run, plan.scenario.robot_count());
    summary.reported = reported::Reported::from_hellos(&hellos);
    summary.teardown = link.shut_down();
    drop(link);
    summary.recorder = rec.finish(Duration::from_secs(30));
    Ok(end_live(plan, live, summary))
}

/// The run's end for its live view: closed (its report in the summary), or handed back
/// still serving when the plan holds it (its report so far in the summary).
fn end_live(plan: &RunPlan, live: Option<LiveServer>, mut summary: RunSummary) -> Finished {
    let hold = plan.live.as_ref().and_then(|l| l.hold);
    let live = match (live, hold) {
        (Some(mut server), Some(hold)) => {
            server.drain();
            summary.live = Some(server.report());
            Some(HeldLive { server, hold })
        }
        (live, _) => {
            summary.live = live.map(LiveServer::finish);
            None
        }
    };
    Finished { summary, live }
}

/// Starts the live view if asked, and says on stderr where to connect.
fn start_live(plan: &RunPlan, info: WorldInfo) -> Result<Option<LiveServer>, RunError> {
    let Some(req) = &plan.live else {
        return Ok(None);
    };
    let keep = if req.hold.is_some() {
        FinalState::Keep
    } else {
        FinalState::Close
    };
    let live = LiveServer::start(req.addr, info, &req.options, keep)?;
    eprintln!(
        "live view: ws://{} (Foxglove or Lichtblick: Open connection -> Foxglove WebSocket)",
        live.addr()
    );
    Ok(Some(live))
}

/// Runs `scenario` through any agent link: the tick pipeline, its observers and pacing.
/// The physics depends only on the scenario and the commands the link returns.
pub fn run_with_link<'a>(
    plan: &RunPlan,
    link: &mut dyn AgentLink,
    sink: Option<&'a mut dyn FrameSink>,
    progress: &'a mut dyn ProgressSink,
) -> Result<RunSummary, RunError> {
    let scenario = &plan.scenario;
    let ticks = scenario.ticks();
    let realtime = !plan.lockstep();
    let mut sim = Simulation::new(scenario, realtime).with_workers(plan.workers.clone());
    let mut observers = observers(plan, sink, progress);
    let mut pacer = Pacer::new(realtime, scenario.dt, ticks);
    let mut stages = StageTimes::new(plan.stage_timings);
    let stopped = || {
        plan.stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
    };
    let interrupted = loop {
        pacer.begin_tick();
        let early = observers.wants_stop();
        if sim.tick() == ticks || early || stopped() {
            observers.observe(&sim.finish(), &pacer.wall())?;
            break sim.tick() != ticks && !early;
        }
        let wall = pacer.wall();
        stages.begin_tick();
        observers.observe_timed(&sim.step_timed(link, &mut stages)?, &wall, &mut stages)?;
        stages.end_tick();
        pacer.end_tick(sim.tick());
    };
    let mut summary = summary::base(&sim, plan, interrupted);
    summary.stage_us = stages.report();
    pacer.summarise(&mut summary);
    observers.summarise(&mut summary);
    let reached = &sim.metrics().reached_flags;
    summary.outcome = Outcome::classify(&summary.contacts, reached, &summary.settling);
    Ok(summary)
}

/// The observers of a run, in the order they see each tick. Register a new one here.
fn observers<'a>(
    plan: &RunPlan,
    sink: Option<&'a mut dyn FrameSink>,
    progress: &'a mut dyn ProgressSink,
) -> Observers<'a> {
    let scenario = &plan.scenario;
    let n = scenario.robot_count();
    let mut o = Observers::default();
    let settling = SettlingObserver::new(scenario, plan.stop_when, plan.workers.clone());
    o.add(Beside::new(
        Digest::default(),
        settling,
        plan.workers.clone(),
    ));
    o.add(AgentCounts::new(n));
    o.add(agent_failure::AgentFailures::new(n));
    o.add(ContactObserver::new(scenario));
    if !plan.lockstep() {
        o.add(Staleness::new(n));
    }
    if let Some(sink) = sink {
        o.add_in(FrameRecorder::new(sink, n), Stage::Record);
    }
    o.add(ProgressObserver(progress));
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{Overrides, Scenario};
    use crate::workers::Workers;
    use std::path::Path;

    fn digest(sc: &Scenario, workers: Workers) -> (String, usize) {
        let plan = RunPlan {
            workers,
            ..RunPlan::in_process(sc.clone())
        };
        let s = run(&plan, &mut Silent).unwrap();
        (s.trajectory_digest, s.threads)
    }

    /// A swarm of `n` at the bench's density (16 m² per robot) around one obstacle.
    fn swarm(n: usize, seed: u64, duration: f64) -> Scenario {
        let side = (n as f64 * 16.0).sqrt().max(60.0).ceil();
        let (c, q) = (side / 2.0, side / 4.0);
        let text = format!(
            "name = \"swarm\"\n[world]\nbounds = [[0.0, 0.0], [{side}, {side}]]\ndt = 0.01\n\
             duration = {duration}\nseed = {seed}\n[robots]\nradius = 0.5\nsafe_distance = 2.0\n\
             sensing_range = 4.0\nmax_speed = 3.0\n[robots.random]\ncount = {n}\n\
             region = [[1.0, 1.0], [{}, {}]]\n[rendezvous]\npoint = [{c}, {c}]\n\
             [controller]\nkind = \"modified-nsb\"\ncirculation = \"clockwise\"\n\
             [[obstacles]]\nkind = \"circle\"\ncenter = [{q}, {q}]\nradius = 3.0\n",
            side - 1.0,
            side - 1.0
        );
        Scenario::parse(&text, Path::new("swarm.toml"), &Overrides::default()).unwrap()
    }

    /// Spreading the work over threads changes nothing in the trajectory: a shipped scenario
    /// put on the pool in chunks of 2 robots, and a swarm large enough for the default chunks.
    #[test]
    fn the_digest_is_the_same_with_one_and_two_threads() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let fig7 = Scenario::load(
            &root.join("fig7-modified-swarm.toml"),
            &Overrides {
                duration: Some(20.0),
                ..Overrides::default()
            },
        )
        .unwrap();
        let one = digest(&fig7, Workers::serial());
        let two = digest(&fig7, Workers::new(2).unwrap().with_chunk(2));
        assert_eq!((one.1, two.1), (1, 2));
        assert_eq!(one.0, two.0, "fig7 over 2 threads");
        let big = swarm(3_000, 3, 1.0);
        let one = digest(&big, Workers::serial());
        let two = digest(&big, Workers::new(2).unwrap());
        assert_eq!(one.0, two.0, "3,000 robots over 2 threads");
    }

    fn fig6() -> Scenario {
        let file =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/fig6-modified-single.toml");
        Scenario::load(&file, &Overrides::default()).expect("a shipped scenario")
    }

    #[test]
    fn an_agent_command_is_what_the_recording_and_summary_name() {
        let mut plan = RunPlan::in_process(fig6());
        let mut p = crate::transport::ProcessOptions::new(RunId::fresh(), "python3".into(), 1);
        p.agent_cmd = Some("python3 myctl.py --gain 2".into());
        plan.agents = Agents::process(p);
        assert_eq!(plan.controller(), summary::RunController::Custom);
        let info = run_info(&plan);
        assert_eq!(info.controller, "custom");
        assert_eq!(
            info.settings.get("agent_cmd").map(String::as_str),
            Some("python3 myctl.py --gain 2")
        );
    }

    #[test]
    fn our_agents_are_named_by_the_scenarios_controller() {
        let plan = RunPlan::in_process(fig6());
        let info = run_info(&plan);
        assert_eq!(info.controller, plan.scenario.controller.kind.name());
        assert!(!info.settings.contains_key("agent_cmd"));
    }
}
