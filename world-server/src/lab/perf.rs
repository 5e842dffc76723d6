//! `world-server bench`: the performance goals as measurements, each next to a baseline
//! measured in the same invocation, so ratios survive a noisy machine.
//!
//! - lockstep tick time with N agent processes, against the transport floor: the same
//!   services and event pattern (publish sensing, wake N agents, collect N commands) with
//!   echo agents that answer at once, and no world;
//! - realtime at 100 Hz: share of overrun ticks, command staleness;
//! - in-process throughput at large N;
//! - the recorder's sustained frame rate.

use crate::run::run_dir::RunDir;
use crate::run::summary::{Latency, latency};
use crate::run::{Agents, RunPlan, Silent, Timing, run};
use crate::scenario::{Overrides, Scenario};
use crate::transport::{AgentLink, ProcessAgents, ProcessOptions};
use serde::Serialize;
use shared_types::frame::{FrameHeader, RobotFrame};
use shared_types::services::RunId;
use shared_types::{Command, Point2, Sensing};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchSpec {
    pub agents: Vec<usize>,
    pub lockstep_ticks: u64,
    pub realtime_agents: usize,
    pub realtime_seconds: f64,
    pub inprocess_robots: Vec<usize>,
    pub inprocess_ticks: u64,
    pub recorder_robots: usize,
    pub recorder_frames: u64,
    pub agent_bin: PathBuf,
    pub recorder_dir: PathBuf,
}

impl BenchSpec {
    pub fn full(agent_bin: PathBuf, recorder_dir: PathBuf) -> Self {
        Self {
            agents: vec![1, 16, 64, 256],
            lockstep_ticks: 1000,
            realtime_agents: 256,
            realtime_seconds: 30.0,
            inprocess_robots: vec![1000, 10_000],
            inprocess_ticks: 300,
            recorder_robots: 256,
            recorder_frames: 2000,
            agent_bin,
            recorder_dir,
        }
    }

    /// Tiny sizes for CI: checks that every measurement runs, not how fast.
    pub fn quick(agent_bin: PathBuf, recorder_dir: PathBuf) -> Self {
        Self {
            agents: vec![1, 4],
            lockstep_ticks: 50,
            realtime_agents: 4,
            realtime_seconds: 0.5,
            inprocess_robots: vec![100],
            inprocess_ticks: 50,
            recorder_robots: 16,
            recorder_frames: 50,
            agent_bin,
            recorder_dir,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct LockstepRow {
    pub agents: usize,
    pub project_us: Latency,
    pub floor_us: Latency,
    /// project p50 / floor p50, and the same for p99.
    pub ratio_p50: f64,
    pub ratio_p99: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct RealtimeRow {
    pub agents: usize,
    pub hz: f64,
    pub seconds: f64,
    pub overrun_share: f64,
    pub staleness_ticks: Latency,
    pub staleness_us: Latency,
}

#[derive(Debug, Clone, Serialize)]
pub struct ThroughputRow {
    pub robots: usize,
    pub ticks: u64,
    pub ticks_per_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct RecorderRow {
    pub robots: usize,
    pub frames: u64,
    pub frames_per_s: f64,
    pub bytes_per_robot_frame: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub machine: String,
    pub lockstep: Vec<LockstepRow>,
    pub realtime: Option<RealtimeRow>,
    pub inprocess: Vec<ThroughputRow>,
    pub recorder: Option<RecorderRow>,
    /// Lockstep over Zenoh against iceoryx2 (`perf_zenoh`).
    pub zenoh: Vec<super::perf_zenoh::ZenohRow>,
}

/// A swarm of `n` robots spread over a world sized for them, one obstacle in the middle.
pub fn swarm(n: usize, duration: f64, seed: u64) -> Result<Scenario, String> {
    let side = ((n as f64 * 16.0).sqrt()).max(60.0).ceil();
    let c = side / 2.0;
    let text = format!(
        "name = \"bench-{n}\"\n[world]\nbounds = [[0.0, 0.0], [{side:?}, {side:?}]]\ndt = 0.01\nduration = {duration:?}\nseed = {seed}\n\
         [robots]\nradius = 0.5\nsafe_distance = 2.0\nsensing_range = 4.0\nmax_speed = 3.0\n[robots.random]\ncount = {n}\nregion = [[1.0, 1.0], [{hi:?}, {hi:?}]]\n\
         [rendezvous]\npoint = [{c:?}, {c:?}]\n[controller]\nkind = \"modified-nsb\"\ncirculation = \"clockwise\"\n\
         [[obstacles]]\nkind = \"circle\"\ncenter = [{q:?}, {q:?}]\nradius = 3.0\n",
        hi = side - 1.0,
        q = c * 0.5,
    );
    Scenario::parse(&text, Path::new("bench.toml"), &Overrides::default())
        .map_err(|e| e.to_string())
}

fn process_opts(spec: &BenchSpec, run: RunId, echo: bool, n: usize) -> ProcessOptions {
    ProcessOptions {
        run,
        agent_bin: spec.agent_bin.clone(),
        tick_timeout: Duration::from_secs(5),
        join_timeout: Duration::from_secs(30) + Duration::from_millis(100) * n as u32,
        restart: false,
        lockstep: true,
        spawn_skip: Vec::new(),
        agent_args: if echo {
            vec!["--echo".into()]
        } else {
            Vec::new()
        },
    }
}

/// The floor: `ticks` lockstep rounds with echo agents and no world.
fn floor(spec: &BenchSpec, n: usize, ticks: u64) -> Result<Latency, String> {
    let run = RunId::fresh();
    let _dir = RunDir::create(&run)?;
    let sc = swarm(n, 1.0, 1)?;
    let mut link = ProcessAgents::start(&sc.agent_configs(), process_opts(spec, run, true, n))
        .map_err(|e| e.to_string())?;
    let mut sensing = vec![Sensing::default(); n];
    let mut commands: Vec<Option<Command>> = vec![None; n];
    let mut samples = Vec::with_capacity(ticks as usize);
    for tick in 0..ticks {
        for (i, s) in sensing.iter_mut().enumerate() {
            *s = Sensing {
                tick,
                robot_id: i as u32,
                position: sc.positions[i],
                ..Sensing::default()
            };
        }
        let t = Instant::now();
        link.exchange(&sensing, &mut commands)
            .map_err(|e| e.to_string())?;
        samples.push(t.elapsed().as_secs_f64() * 1e6);
        if commands.iter().any(Option::is_none) {
            return Err(format!("floor: an echo agent missed tick {tick}"));
        }
        commands.iter_mut().for_each(|c| *c = None);
    }
    Ok(latency(&mut samples))
}

fn project(
    spec: &BenchSpec,
    n: usize,
    seconds: f64,
    timing: Timing,
) -> Result<crate::run::summary::RunSummary, String> {
    let sc = swarm(n, seconds, 1)?;
    let plan = RunPlan {
        agents: Agents::Process(process_opts(spec, RunId::fresh(), false, n)),
        timing,
        ..RunPlan::in_process(sc)
    };
    run(&plan, &mut Silent).map_err(|e| e.to_string())
}

fn recorder_rate(spec: &BenchSpec) -> Result<RecorderRow, String> {
    use recorder::{RecordOptions, Recording};
    let n = spec.recorder_robots;
    let sc = swarm(n, 1.0, 1)?;
    let info = crate::record::world_info(&sc, Default::default());
    let path = spec
        .recorder_dir
        .join(format!("bench-recorder-{}.mcap", std::process::id()));
    // Every frame a snapshot: the heaviest load the recorder can get at 100 Hz.
    let opts = RecordOptions {
        rate_hz: 100.0,
        sensing_hz: 100.0,
        trail_hz: 100.0,
        ..RecordOptions::default()
    };
    let mut rec = Recording::create(&path, info, opts).map_err(|e| e.to_string())?;
    let mut frames = vec![RobotFrame::default(); n];
    let t = Instant::now();
    for tick in 0..spec.recorder_frames {
        for (i, f) in frames.iter_mut().enumerate() {
            let p = sc.positions[i];
            f.sensing.position = Point2::new(p.x + tick as f64 * 0.01, p.y);
            f.velocity = Point2::new(1.0, 0.0);
            f.command = Point2::new(1.0, 0.0);
        }
        let h = FrameHeader {
            tick,
            sim_time: tick as f64 * 0.01,
            robots: n as u32,
            ..FrameHeader::default()
        };
        rec.frame(&h, &frames).map_err(|e| e.to_string())?;
    }
    let report = rec.finish().map_err(|e| e.to_string())?;
    let secs = t.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&path);
    Ok(RecorderRow {
        robots: n,
        frames: spec.recorder_frames,
        frames_per_s: spec.recorder_frames as f64 / secs,
        bytes_per_robot_frame: report.bytes as f64 / (n as f64 * spec.recorder_frames as f64),
    })
}

fn machine() -> String {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    format!("{cores} cores, {cpu}")
}

/// Runs every measurement, reporting progress on stderr.
pub fn run_bench(spec: &BenchSpec, progress: bool) -> Result<BenchReport, String> {
    let say = |m: String| {
        if progress {
            eprintln!("bench: {m}");
        }
    };
    let mut lockstep = Vec::new();
    for &n in &spec.agents {
        say(format!("lockstep, {n} agent processes: floor"));
        let f = floor(spec, n, spec.lockstep_ticks)?;
        say(format!("lockstep, {n} agent processes: project"));
        let p =
            project(spec, n, spec.lockstep_ticks as f64 * 0.01, Timing::Lockstep)?.tick_latency_us;
        lockstep.push(LockstepRow {
            agents: n,
            ratio_p50: p.p50 / f.p50.max(1e-9),
            ratio_p99: p.p99 / f.p99.max(1e-9),
            project_us: p,
            floor_us: f,
        });
    }
    let zenoh = super::perf_zenoh::rows(spec, &say)?;
    say(format!(
        "realtime, {} agents, {} s",
        spec.realtime_agents, spec.realtime_seconds
    ));
    let rt = project(
        spec,
        spec.realtime_agents,
        spec.realtime_seconds,
        Timing::Realtime,
    )?;
    let st = rt
        .staleness
        .clone()
        .ok_or("realtime runs report staleness")?;
    let realtime = Some(RealtimeRow {
        agents: spec.realtime_agents,
        hz: 100.0,
        seconds: spec.realtime_seconds,
        overrun_share: rt.overrun_share,
        staleness_ticks: st.ticks,
        staleness_us: st.us,
    });
    let mut inprocess = Vec::new();
    for &n in &spec.inprocess_robots {
        say(format!("in-process, {n} robots"));
        let sc = swarm(n, spec.inprocess_ticks as f64 * 0.01, 1)?;
        let s = crate::lab::benchmark::run_in_process(&sc);
        inprocess.push(ThroughputRow {
            robots: n,
            ticks: s.ticks,
            ticks_per_s: s.ticks as f64 / s.wall_time_s.max(1e-9),
        });
    }
    say(format!("recorder, {} robots", spec.recorder_robots));
    let recorder = Some(recorder_rate(spec)?);
    Ok(BenchReport {
        machine: machine(),
        lockstep,
        realtime,
        inprocess,
        recorder,
        zenoh,
    })
}

/// The table printed at the end.
pub fn table(r: &BenchReport) -> String {
    let mut s = format!("machine: {}\n\n", r.machine);
    let _ = writeln!(
        s,
        "| lockstep, agent processes | project p50 / p99 | floor p50 / p99 | ratio p50 / p99 | goal ratio <= 1.2 |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for l in &r.lockstep {
        let _ = writeln!(
            s,
            "| {} | {:.0} / {:.0} us | {:.0} / {:.0} us | {:.2} / {:.2} | {} |",
            l.agents,
            l.project_us.p50,
            l.project_us.p99,
            l.floor_us.p50,
            l.floor_us.p99,
            l.ratio_p50,
            l.ratio_p99,
            if l.ratio_p50 <= 1.2 && l.ratio_p99 <= 1.2 {
                "met"
            } else {
                "not met"
            }
        );
    }
    s.push_str(&super::perf_zenoh::table(&r.zenoh));
    if let Some(rt) = &r.realtime {
        let _ = writeln!(
            s,
            "\n| realtime | overrun share (goal < 0.1%) | staleness p50 / p99 |\n|---|---|---|"
        );
        let _ = writeln!(
            s,
            "| {} agents, {} Hz, {} s | {:.2}% ({}) | {:.0} / {:.0} ticks, {:.0} / {:.0} us |",
            rt.agents,
            rt.hz,
            rt.seconds,
            100.0 * rt.overrun_share,
            if rt.overrun_share < 0.001 {
                "met"
            } else {
                "not met"
            },
            rt.staleness_ticks.p50,
            rt.staleness_ticks.p99,
            rt.staleness_us.p50,
            rt.staleness_us.p99
        );
    }
    let _ = writeln!(s, "\n| in-process | ticks/s |\n|---|---|");
    for t in &r.inprocess {
        let goal = if t.robots >= 10_000 {
            if t.ticks_per_s >= 100.0 {
                " (goal >= 100: met)"
            } else {
                " (goal >= 100: not met)"
            }
        } else {
            ""
        };
        let _ = writeln!(s, "| {} robots | {:.0}{} |", t.robots, t.ticks_per_s, goal);
    }
    if let Some(rc) = &r.recorder {
        let _ = writeln!(
            s,
            "\n| recorder | frames/s (every frame a snapshot) | bytes per robot-frame |\n|---|---|---|"
        );
        let _ = writeln!(
            s,
            "| {} robots | {:.0} (100 Hz needs 100) | {:.0} |",
            rc.robots, rc.frames_per_s, rc.bytes_per_robot_frame
        );
    }
    s
}
