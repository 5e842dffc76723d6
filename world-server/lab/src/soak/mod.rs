//! `world-server soak`: one long realtime run under repeated faults, watched from outside.
//!
//! The soak starts `world-server run` as a process of its own (so what it measures is the
//! server's, not its own): agent processes over iceoryx2, realtime, `--rt-priority`,
//! `--restart-agents`, recording on, and a scenario with a `[[faults.schedule]]` burst of
//! command drop. While it runs it samples the server's and the recorder's memory and open
//! files and the run's shared memory from `/proc` and `/dev/shm` ([`procfs`], [`series`]),
//! kills a seeded random agent every few seconds and the recorder once ([`chaos`]); after
//! it, it salvages the recorder's partial file ([`salvage`]) and checks every figure
//! against the summary ([`checks`]).

pub mod chaos;
pub mod checks;
pub mod procfs;
pub mod salvage;
pub mod series;

use chaos::{Chaos, Kill};
use checks::{Check, Figures};
use rendezvous_engine::scenario::{Overrides, Scenario};
use rendezvous_engine::transport::run_dir;
use serde::Serialize;
use serde_json::Value;
use series::Sample;
use shared_types::services::{self, RunId};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The command-drop burst of the soak's scenario (a `[[faults.schedule]]` entry).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Burst {
    pub from_s: f64,
    pub for_s: f64,
    pub every_s: f64,
    pub drop: f64,
}

/// What one soak does.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoakSpec {
    pub duration_s: f64,
    pub agents: usize,
    /// A random agent is killed this often (wall seconds).
    pub kill_every_s: f64,
    /// When the recorder is killed (seconds after the first tick).
    pub kill_recorder_at_s: f64,
    pub burst: Burst,
    /// The server's tick loop in SCHED_FIFO at this priority (a refusal is a note).
    pub rt_priority: Option<u8>,
    /// The scenario's seed and the seed of which agent is killed when.
    pub seed: u64,
    /// Seconds between two samples.
    pub sample_every_s: f64,
    /// Where the scenario, the logs, the summary, the recordings and the report go.
    pub out: PathBuf,
    /// The `world-server` that runs the soak's run, and the `recorder` that salvages.
    pub world_server: PathBuf,
    pub recorder: PathBuf,
}

impl SoakSpec {
    /// The soak: 256 agents for 20 minutes, an agent killed every 5 s, the recorder
    /// at three quarters of the run, 50% command drop for 10 s of every minute.
    pub fn full(out: PathBuf, world_server: PathBuf, recorder: PathBuf) -> Self {
        Self {
            duration_s: 1200.0,
            agents: 256,
            kill_every_s: 5.0,
            kill_recorder_at_s: 900.0,
            burst: Burst {
                from_s: 30.0,
                for_s: 10.0,
                every_s: 60.0,
                drop: 0.5,
            },
            rt_priority: Some(10),
            seed: 1,
            sample_every_s: 1.0,
            out,
            world_server,
            recorder,
        }
    }

    /// The checks' start window: from 10% of the run (minute 2 of 20) for 5% of it.
    pub fn base_window(&self) -> series::Window {
        let d = self.duration_s;
        series::Window {
            from: 0.10 * d,
            to: 0.15 * d,
        }
    }

    /// The checks' end window: the last 5% before `end` (the run's end, or the recorder's
    /// death for the recorder's figures).
    pub fn end_window(&self, end: f64) -> series::Window {
        series::Window {
            from: end - 0.05 * self.duration_s,
            to: end,
        }
    }

    /// Refuses a soak that could not check what it claims, naming the flag.
    pub fn validate(&self) -> Result<(), SoakError> {
        let bad = |s: String| Err(SoakError::BadInput(s));
        let d = self.duration_s;
        if !(d.is_finite() && d >= 20.0) {
            return bad(format!(
                "--duration must be at least 20 s (a start window, kills and an end window), got {d}"
            ));
        }
        if !(1..=1024).contains(&self.agents) {
            return bad(format!("--agents must be 1 to 1024, got {}", self.agents));
        }
        let k = self.kill_every_s;
        if !(k.is_finite() && k >= 1.0 && k <= d / 2.0) {
            return bad(format!(
                "--kill-every must be from 1 s to half the duration ({} s), got {k}",
                d / 2.0
            ));
        }
        let r = self.kill_recorder_at_s;
        if !(r.is_finite() && r >= 0.2 * d && r <= 0.9 * d) {
            return bad(format!(
                "--kill-recorder-at must lie between 20% and 90% of the duration ({} to {} s), got {r}",
                0.2 * d,
                0.9 * d
            ));
        }
        let s = self.sample_every_s;
        if !(s.is_finite() && s > 0.0 && s <= 0.01 * d) {
            return bad(format!(
                "--sample-every must be above 0 and at most 1% of the duration ({} s), got {s}",
                0.01 * d
            ));
        }
        // The burst's own rules are the scenario format's: checked when the scenario loads.
        Ok(())
    }

    /// The scenario of the soak: the bench's swarm of `agents` robots, with the burst.
    pub fn scenario_toml(&self) -> String {
        let b = self.burst;
        format!(
            "{}\n# The soak's burst of command drop (docs/scenario-format.md).\n\
             [[faults.schedule]]\nfrom_s = {:?}\nfor_s = {:?}\nevery_s = {:?}\ndrop = {:?}\n",
            crate::perf::swarm_toml(self.agents, self.duration_s, self.seed),
            b.from_s,
            b.for_s,
            b.every_s,
            b.drop
        )
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SoakError {
    /// A flag or the burst is wrong: exit 2.
    #[error("{0}")]
    BadInput(String),
    /// The soak could not be carried out: exit 1.
    #[error("{0}")]
    Failed(String),
}

/// What a soak found: its checks, the figures they read, and what it did.
#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    pub format: &'static str,
    pub spec: SoakSpec,
    pub run_id: String,
    pub checks: Vec<Check>,
    pub figures: Figures,
    pub kills: Vec<Kill>,
    /// Seconds after the first tick the recorder was killed, if it was.
    pub recorder_killed_at: Option<f64>,
    /// How real-time scheduling went ("SCHED_FIFO 10 granted", or the refusal).
    pub scheduling: String,
    /// The server's exit code (1 is what a run whose recorder died exits with).
    pub server_exit: Option<i32>,
    pub wall_s: f64,
    /// The table [`checks::table`] prints (also `OUT/soak.txt`).
    #[serde(skip)]
    pub table: String,
}

impl SoakReport {
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.ok)
    }

    pub fn failed(&self) -> Vec<&str> {
        self.checks
            .iter()
            .filter(|c| !c.ok)
            .map(|c| c.name.as_str())
            .collect()
    }
}

fn failed<E: std::fmt::Display>(what: impl Into<String>) -> impl FnOnce(E) -> SoakError {
    let what = what.into();
    move |e| SoakError::Failed(format!("{what}: {e}"))
}

/// Runs the soak and checks it. `progress`: a line on stderr every few seconds.
pub fn run_soak(spec: &SoakSpec, progress: bool) -> Result<SoakReport, SoakError> {
    spec.validate()?;
    let started = Instant::now();
    std::fs::create_dir_all(&spec.out)
        .map_err(failed(format!("cannot create {}", spec.out.display())))?;
    let scenario_path = spec.out.join("scenario.toml");
    let text = spec.scenario_toml();
    // The burst goes through the scenario format's checks before anything starts.
    let scenario = Scenario::parse(&text, &scenario_path, &Overrides::default())
        .map_err(|e| SoakError::BadInput(format!("the soak's burst: {e}")))?;
    std::fs::write(&scenario_path, text).map_err(failed("cannot write the scenario"))?;
    let run = RunId::parse(&format!("soak-{}", std::process::id())).map_err(SoakError::Failed)?;
    let mut server = Server::start(spec, &scenario_path, &run)?;
    let watched = watch(spec, &run, &mut server, progress);
    let status = server.finish(spec);
    let watched = watched?;
    let status = status?;
    let summary = read_summary(&spec.out.join("summary.json"))?;
    let notice = *server
        .recorder_notice
        .lock()
        .expect("the log thread never panics");
    let partial = summary["recorder"]
        .as_object()
        .filter(|r| r.get("died").and_then(Value::as_bool) == Some(true))
        .and_then(|r| r.get("path")?.as_str())
        .map(PathBuf::from);
    let salvaged =
        partial.map(|p| salvage::salvage(&spec.recorder, &p, &spec.out.join("salvaged.mcap")));
    let after = checks::After {
        summary: &summary,
        scenario: &scenario,
        exit: status.code(),
        leftovers: run_dir::leftovers(&run),
        stragglers: procfs::processes_of_run(run.as_str()),
        recorder_notice_s: notice
            .zip(watched.recorder_kill)
            .map(|(n, (_, at))| n.saturating_duration_since(at).as_secs_f64()),
        salvaged,
    };
    let (checks, figures) = checks::all(spec, &watched, &after);
    let report = SoakReport {
        format: "rendezvous-soak/1",
        spec: spec.clone(),
        run_id: run.to_string(),
        checks,
        figures,
        kills: watched.chaos.kills.clone(),
        recorder_killed_at: watched.recorder_kill.map(|(t, _)| t),
        scheduling: scheduling(spec, &summary),
        server_exit: status.code(),
        wall_s: started.elapsed().as_secs_f64(),
        table: String::new(),
    };
    let report = SoakReport {
        table: checks::table(&report, &watched.samples),
        ..report
    };
    write_outputs(spec, &report, &watched.samples)?;
    Ok(report)
}

/// The server process of the soak, its stderr copied into `server.log` by a thread that
/// also notes when the server said its recorder died.
struct Server {
    child: Child,
    log: Option<std::thread::JoinHandle<()>>,
    recorder_notice: Arc<Mutex<Option<Instant>>>,
}

impl Server {
    fn start(spec: &SoakSpec, scenario: &Path, run: &RunId) -> Result<Self, SoakError> {
        let out = |name: &str| spec.out.join(name);
        let stdout =
            std::fs::File::create(out("server.out")).map_err(failed("cannot create server.out"))?;
        let mut cmd = Command::new(&spec.world_server);
        cmd.arg("run")
            .arg(scenario)
            .args(["--agents", "process", "--transport", "iceoryx2"])
            .args(["--mode", "realtime", "--restart-agents"])
            .args(["--run-id", run.as_str()])
            .arg("--record")
            .arg(out("soak.mcap"))
            .arg("--force")
            .arg("--summary")
            .arg(out("summary.json"));
        if let Some(p) = spec.rt_priority {
            cmd.args(["--rt-priority", &p.to_string()]);
        }
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(stdout)
            .stderr(Stdio::piped())
            .spawn()
            .map_err(failed(format!(
                "cannot start {}",
                spec.world_server.display()
            )))?;
        let log =
            std::fs::File::create(out("server.log")).map_err(failed("cannot create server.log"))?;
        let notice = Arc::new(Mutex::new(None));
        let pipe = child.stderr.take().expect("stderr is piped");
        let seen = Arc::clone(&notice);
        let thread = std::thread::spawn(move || copy_log(pipe, log, &seen));
        Ok(Self {
            child,
            log: Some(thread),
            recorder_notice: notice,
        })
    }

    /// Waits for the server to exit: at most the run's duration again plus two minutes
    /// after the soak stopped watching, then SIGTERM (which the server answers by finishing).
    fn finish(&mut self, spec: &SoakSpec) -> Result<std::process::ExitStatus, SoakError> {
        let deadline = Instant::now() + Duration::from_secs_f64(spec.duration_s + 120.0);
        let status = loop {
            match self.child.try_wait() {
                Ok(Some(s)) => break s,
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(50));
                }
                Ok(None) => {
                    shared_types::children::signal(self.child.id(), libc::SIGTERM);
                    let s = self
                        .child
                        .wait()
                        .map_err(failed("waiting for the server"))?;
                    return Err(SoakError::Failed(format!(
                        "the server did not exit in time and was stopped ({s}); see {}",
                        spec.out.join("server.log").display()
                    )));
                }
                Err(e) => return Err(failed("waiting for the server")(e)),
            }
        };
        if let Some(t) = self.log.take() {
            let _ = t.join();
        }
        Ok(status)
    }
}

impl Drop for Server {
    /// A soak that failed while watching does not leave its server running.
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            shared_types::children::signal(self.child.id(), libc::SIGTERM);
            let _ = self.child.wait();
        }
    }
}

/// What the server says on stderr, into `log`; notes the moment it says the recorder died.
fn copy_log(pipe: std::process::ChildStderr, log: std::fs::File, notice: &Mutex<Option<Instant>>) {
    let mut log = std::io::BufWriter::new(log);
    for line in std::io::BufReader::new(pipe).lines() {
        let Ok(line) = line else { break };
        if line.contains("the recorder died") {
            let mut n = notice.lock().expect("one writer");
            n.get_or_insert_with(Instant::now);
        }
        let _ = writeln!(log, "{line}");
    }
    let _ = log.flush();
}

/// What the soak saw while the run lasted.
pub struct Watched {
    pub samples: Vec<Sample>,
    pub chaos: Chaos,
    /// When the recorder was killed: seconds after the first tick, and the instant.
    pub recorder_kill: Option<(f64, Instant)>,
}

/// Waits for every agent to say hello (the run's first tick follows), then samples, kills
/// and reports progress until the server exits.
fn watch(
    spec: &SoakSpec,
    run: &RunId,
    server: &mut Server,
    progress: bool,
) -> Result<Watched, SoakError> {
    let pid = server.child.id();
    let t0 = await_start(spec, run, server)?;
    let mut chaos = Chaos::new(spec);
    let mut samples = Vec::new();
    let mut recorder_kill = None;
    let (prefix, root) = (run.prefix(), services::iox_root(run));
    let every = Duration::from_secs_f64(spec.sample_every_s);
    let report_every = (spec.duration_s / 40.0).max(5.0);
    let mut next_report = report_every;
    let mut next_sample = t0;
    while server.child.try_wait().ok().flatten().is_none() {
        let now = Instant::now();
        let t = now.duration_since(t0).as_secs_f64();
        let children = procfs::run_children(pid, run.as_str());
        if let Some(k) = chaos.due(t, now, &children) {
            chaos::kill(k.pid);
        }
        if recorder_kill.is_none() && t >= spec.kill_recorder_at_s {
            recorder_kill = chaos::kill_recorder(&children).then_some((t, now));
        }
        if now >= next_sample {
            let s = sample(t, pid, &children, &prefix, &root);
            if progress && t >= next_report {
                next_report += report_every;
                eprintln!("{}", progress_line(spec, &s, chaos.kills.len()));
            }
            samples.push(s);
            next_sample += every;
        }
        std::thread::sleep(Duration::from_millis(20).min(every));
    }
    Ok(Watched {
        samples,
        chaos,
        recorder_kill,
    })
}

/// The moment every agent had said hello (written as it joins); the run's first tick
/// follows at once. Fails when the server exits first.
fn await_start(spec: &SoakSpec, run: &RunId, server: &mut Server) -> Result<Instant, SoakError> {
    let agents_dir = services::run_dir(run).join("agents");
    let limit = Duration::from_secs_f64(20.0 + 0.2 * spec.agents as f64);
    let begun = Instant::now();
    loop {
        if let Ok(Some(s)) = server.child.try_wait() {
            return Err(SoakError::Failed(format!(
                "the server exited ({s}) before its run started; see {}",
                spec.out.join("server.log").display()
            )));
        }
        let hellos = std::fs::read_dir(&agents_dir).map_or(0, |d| {
            d.flatten()
                .filter(|e| {
                    e.file_name()
                        .to_str()
                        .is_some_and(|n| n.ends_with(".hello"))
                })
                .count()
        });
        if hellos >= spec.agents {
            return Ok(Instant::now());
        }
        if begun.elapsed() > limit {
            return Err(SoakError::Failed(format!(
                "{hellos} of {} agents said hello within {limit:?}",
                spec.agents
            )));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn sample(t: f64, server: u32, children: &[procfs::Child], prefix: &str, root: &Path) -> Sample {
    let recorder = procfs::recorder_pid(children);
    let (shm_bytes, shm_files) = procfs::shm_usage(prefix, root);
    Sample {
        t,
        server_rss: procfs::rss_bytes(server),
        server_files: procfs::open_files(server),
        recorder_rss: recorder.and_then(procfs::rss_bytes),
        recorder_files: recorder.and_then(procfs::open_files),
        shm_bytes,
        shm_files,
        agents: children
            .iter()
            .filter(|c| matches!(c, procfs::Child::Agent { .. }))
            .count() as u64,
    }
}

fn mb(b: Option<u64>) -> String {
    b.map_or("-".into(), |b| format!("{:.1} MB", b as f64 / 1e6))
}

fn progress_line(spec: &SoakSpec, s: &Sample, kills: usize) -> String {
    format!(
        "soak {:>6.0} / {:.0} s | agents {} | kills {kills} | server {} {} files | recorder {} | shm {} ({} files)",
        s.t,
        spec.duration_s,
        s.agents,
        mb(s.server_rss),
        s.server_files.unwrap_or(0),
        s.recorder_rss.map_or("dead".into(), |r| mb(Some(r))),
        mb(Some(s.shm_bytes)),
        s.shm_files
    )
}

fn read_summary(path: &Path) -> Result<serde_json::Value, SoakError> {
    let text = std::fs::read_to_string(path).map_err(failed(format!(
        "the run wrote no summary ({})",
        path.display()
    )))?;
    serde_json::from_str(&text).map_err(failed("the run's summary is not JSON"))
}

/// What became of `--rt-priority`, from the summary's `rt_scheduling`.
fn scheduling(spec: &SoakSpec, summary: &serde_json::Value) -> String {
    let Some(asked) = spec.rt_priority else {
        return "normal scheduling (no --rt-priority)".into();
    };
    let rt = &summary["rt_scheduling"];
    match rt["granted_priority"].as_u64() {
        Some(p) => format!("SCHED_FIFO {p} granted"),
        None => format!(
            "SCHED_FIFO {asked} not granted, ran at normal priority: {}",
            rt["warnings"][0].as_str().unwrap_or("no reason given")
        ),
    }
}

fn write_outputs(
    spec: &SoakSpec,
    report: &SoakReport,
    samples: &[Sample],
) -> Result<(), SoakError> {
    let json = serde_json::to_string_pretty(report).map_err(failed("the report"))?;
    std::fs::write(spec.out.join("soak.json"), json + "\n")
        .map_err(failed("cannot write soak.json"))?;
    std::fs::write(spec.out.join("soak.txt"), &report.table)
        .map_err(failed("cannot write soak.txt"))?;
    let mut csv = String::from(
        "t_s,server_rss,server_files,recorder_rss,recorder_files,shm_bytes,shm_files,agents\n",
    );
    let o = |v: Option<u64>| v.map_or(String::new(), |v| v.to_string());
    for s in samples {
        csv += &format!(
            "{:.2},{},{},{},{},{},{},{}\n",
            s.t,
            o(s.server_rss),
            o(s.server_files),
            o(s.recorder_rss),
            o(s.recorder_files),
            s.shm_bytes,
            s.shm_files,
            s.agents
        );
    }
    std::fs::write(spec.out.join("samples.csv"), csv).map_err(failed("cannot write samples.csv"))
}
