//! The run's side of recording: what the recorder is told about the world, and the sink
//! every tick's frame goes to (the recorder library in-process, or the frame service that
//! the recorder process reads).

use crate::geometry::ObstacleSpec;
use crate::scenario::Scenario;
use recorder::handoff::{Behind, ThreadedRecording};
use recorder::writer::{numbered, part_path};
use recorder::{
    Existing, ObstacleInfo, RecordError, RecordOptions, RecorderReport, Recording, WorldInfo,
};
use shared_types::children::{Late, reap_all};
use shared_types::frame::{FrameHeader, RobotFrame};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Folder of the default recordings.
pub const RUNS_FOLDER: &str = "runs";

/// How often a process run looks whether its recorder is still alive.
const RECORDER_CHECK: Duration = Duration::from_millis(200);

/// Where a run records and what happens if the name is taken: `--record FILE` must be a
/// regular file or free (never a device, a folder or a dangling link, even with `force`),
/// and free unless `force`; without it the name is `runs/<scenario>-<controller>-<k>.mcap` with the
/// first free k, and a run that finds its k taken when it finishes takes the next one, so
/// two runs never write one file and nothing is overwritten.
/// `controller` is the name the summary gives (`custom` under `--agent-cmd`).
pub fn recording_target(
    explicit: Option<PathBuf>,
    s: &Scenario,
    controller: &str,
    force: bool,
) -> Result<(PathBuf, Existing), String> {
    if let Some(p) = &explicit {
        recorder::writer::check_target(p).map_err(|e| e.to_string())?;
    }
    match explicit {
        Some(p) if force => Ok((p, Existing::Replace)),
        Some(p) if p.exists() => Err(format!(
            "{} already exists: pass --force to replace it, or choose another --record name",
            p.display()
        )),
        Some(p) => Ok((p, Existing::Refuse)),
        None => Ok((
            default_recording_path(Path::new(RUNS_FOLDER), &s.name, controller),
            Existing::Renumber,
        )),
    }
}

/// `<dir>/<scenario>-<controller>-<k>.mcap` with the first k whose file does not exist.
pub fn default_recording_path(dir: &Path, scenario: &str, controller: &str) -> PathBuf {
    let base = dir.join(format!("{scenario}-{controller}.mcap"));
    (1..)
        .map(|k| numbered(&base, k))
        .find(|p| !p.exists())
        .expect("some number is free")
}

/// Where each tick's frame goes.
pub trait FrameSink {
    fn frame(&mut self, header: &FrameHeader, robots: &[RobotFrame]) -> Result<(), RecordError>;
}

/// One frame path for the recording and the live view: the live view is only offered each
/// frame (it never waits), the recording takes it as before.
pub struct Tee<'a> {
    pub record: Option<&'a mut dyn FrameSink>,
    pub live: Option<&'a recorder::ws::LiveServer>,
}

impl Tee<'_> {
    /// Whether any frame goes anywhere.
    pub fn is_active(&self) -> bool {
        self.record.is_some() || self.live.is_some()
    }
}

impl FrameSink for Tee<'_> {
    fn frame(&mut self, header: &FrameHeader, robots: &[RobotFrame]) -> Result<(), RecordError> {
        if let Some(live) = self.live {
            live.offer(header, robots);
        }
        match self.record.as_mut() {
            Some(r) => r.frame(header, robots),
            None => Ok(()),
        }
    }
}

/// The static description of a scenario's world for the recorder.
pub fn world_info(s: &Scenario, settings: BTreeMap<String, String>) -> WorldInfo {
    WorldInfo {
        scenario: s.name.clone(),
        description: s.description.clone(),
        scenario_file: Some(s.source.display().to_string()),
        scenario_text: std::fs::read_to_string(&s.source).ok(),
        bounds: [s.bounds[0].into(), s.bounds[1].into()],
        dt: s.dt,
        seed: s.seed,
        robots: s.robot_count(),
        radius: s.robot.radius,
        safe_distance: s.robot.safe_distance,
        sensing_range: s.robot.sensing_range,
        rendezvous: s.rendezvous.into(),
        reach_radius: s.reach_radius,
        controller: s.controller.kind.name().into(),
        circulation: s.controller.circulation.name().into(),
        obstacles: s
            .obstacles
            .iter()
            .map(|o| match o {
                ObstacleSpec::Circle { center, radius } => ObstacleInfo::Circle {
                    center: (*center).into(),
                    radius: *radius,
                },
                ObstacleSpec::Rectangle { min, max, angle } => ObstacleInfo::Rectangle {
                    min: (*min).into(),
                    max: (*max).into(),
                    angle: *angle,
                },
                ObstacleSpec::Polygon { points } => ObstacleInfo::Polygon {
                    points: points.iter().map(|&p| p.into()).collect(),
                },
            })
            .collect(),
        settings,
    }
}

/// In-process runs feed the recorder library, on a thread of its own
/// ([`recorder::handoff`]): the tick copies its frame into a pooled buffer and goes on.
/// Realtime runs drop (and count) frames the thread has no buffer for; lockstep runs wait
/// for it, so they record every frame.
pub struct InProcessRecording {
    rec: Option<ThreadedRecording>,
    path: PathBuf,
}

impl InProcessRecording {
    pub fn create(
        path: &Path,
        info: WorldInfo,
        opts: RecordOptions,
        behind: Behind,
    ) -> Result<Self, RecordError> {
        let path = path.to_path_buf();
        let robots = info.robots;
        let create_error = |cause| RecordError::Create {
            path: path.clone(),
            cause,
        };
        let rec = Recording::create(&path, info, opts).map_err(create_error)?;
        let rec = ThreadedRecording::start(rec, robots, behind).map_err(create_error)?;
        Ok(Self {
            rec: Some(rec),
            path,
        })
    }

    fn write_error(&self) -> impl Fn(recorder::writer::WriteError) -> RecordError + '_ {
        |cause| RecordError::Write {
            path: self.path.clone(),
            cause,
        }
    }

    /// Writes every frame handed over, notes what the agents run (the `rendezvous_agents`
    /// metadata record), and finishes the file.
    pub fn finish(
        &mut self,
        hellos: &[Option<shared_types::wire::AgentHello>],
    ) -> Result<Option<RecorderReport>, RecordError> {
        let Some(r) = self.rec.take() else {
            return Ok(None);
        };
        let mut rec = r.join().map_err(self.write_error())?;
        rec.note_agents(hellos).map_err(self.write_error())?;
        rec.finish().map(Some).map_err(self.write_error())
    }
}

impl FrameSink for InProcessRecording {
    fn frame(&mut self, header: &FrameHeader, robots: &[RobotFrame]) -> Result<(), RecordError> {
        let err = |cause| RecordError::Write {
            path: self.path.clone(),
            cause,
        };
        match self.rec.as_mut() {
            Some(r) => r.frame(header, robots).map_err(err),
            None => Ok(()),
        }
    }
}

type FramePublisher = iceoryx2::port::publisher::Publisher<
    iceoryx2::prelude::ipc::Service,
    [RobotFrame],
    FrameHeader,
>;

/// Process runs publish frames on the run's frame service; a `recorder` process writes them
/// and is watched: one that dies is reported within a second, and the run goes on.
pub struct ProcessRecording {
    publisher: FramePublisher,
    child: Option<std::process::Child>,
    run: shared_types::services::RunId,
    /// Where the recorder writes, and what it writes until it is complete.
    target: PathBuf,
    part: PathBuf,
    frames: u64,
    last_check: Instant,
    /// Set once the recorder is found gone before the end of the run.
    died: Option<std::process::ExitStatus>,
    // Dropped last.
    node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
}

/// Writes `run.json`, the world a recorder attaching to `run` is told about.
fn write_run_info(
    run: &shared_types::services::RunId,
    info: &WorldInfo,
) -> Result<(), RecordError> {
    let path = shared_types::services::run_info_file(run);
    let run_info_error = |cause| RecordError::RunInfo {
        path: path.clone(),
        cause,
    };
    let json = serde_json::to_string(info)
        .map_err(|e| run_info_error(std::io::Error::other(e.to_string())))?;
    std::fs::write(&path, json).map_err(run_info_error)
}

/// Starts `recorder --run ID --out FILE` for `run`.
fn spawn_recorder(
    recorder_bin: &Path,
    run: &shared_types::services::RunId,
    out: &Path,
    opts: &RecordOptions,
) -> Result<std::process::Child, RecordError> {
    let existing_flag: &[&str] = match opts.existing {
        Existing::Refuse => &[],
        Existing::Replace => &["--force"],
        Existing::Renumber => &["--renumber"],
    };
    let mut cmd = std::process::Command::new(recorder_bin);
    // Out of the server's process group: Ctrl-C in a terminal reaches only the server,
    // which finishes the tick and then stops the recorder itself.
    shared_types::children::own_process_group(&mut cmd);
    cmd.args(["--run", run.as_str(), "--out"])
        .arg(out)
        .args(["--rate-hz", &opts.rate_hz.to_string()])
        .args(existing_flag)
        .stdin(std::process::Stdio::null())
        .spawn()
        .map_err(|cause| RecordError::Spawn {
            bin: recorder_bin.to_path_buf(),
            cause,
        })
}

impl ProcessRecording {
    /// Writes `run.json`, creates the frame service, starts `recorder --run ID --out FILE`
    /// and waits until it listens, so it sees the first tick.
    /// `spawn`: the output file and recorder executable, or `None` to only publish frames
    /// (a recorder may attach by hand with `recorder --run ID --out FILE`).
    pub fn start(
        run: &shared_types::services::RunId,
        info: &WorldInfo,
        spawn: Option<(&Path, &Path)>,
        opts: RecordOptions,
        timeout: std::time::Duration,
    ) -> Result<Self, RecordError> {
        use iceoryx2::prelude::*;
        let n = info.robots;
        let dbg = |what| {
            move |e: &dyn std::fmt::Debug| RecordError::Frames {
                what,
                cause: format!("{e:?}"),
            }
        };
        write_run_info(run, info)?;
        let cfg = shared_types::contract::iox_config(run, n).map_err(RecordError::Config)?;
        let node = NodeBuilder::new()
            .config(&cfg)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| dbg("cannot create the recorder node")(&e))?;
        let svc = node
            .service_builder(&shared_types::contract::frames(run))
            .publish_subscribe::<[RobotFrame]>()
            .user_header::<FrameHeader>()
            .max_publishers(1)
            .max_subscribers(2)
            .max_nodes(4)
            .subscriber_max_buffer_size(recorder::live::frame_buffer(n))
            .create()
            .map_err(|e| dbg("cannot create the frame service")(&e))?;
        let publisher = svc
            .publisher_builder()
            .initial_max_slice_len(n.max(1))
            .create()
            .map_err(|e| dbg("cannot create the frame publisher")(&e))?;
        let Some((out, recorder_bin)) = spawn else {
            return Ok(Self::new(publisher, None, run, PathBuf::new(), node));
        };
        let child = spawn_recorder(recorder_bin, run, out, &opts)?;
        let mut me = Self::new(publisher, Some(child), run, out.to_path_buf(), node);
        let deadline = std::time::Instant::now() + timeout;
        while svc.dynamic_config().number_of_subscribers() == 0 {
            if let Some(c) = me.child.as_mut()
                && let Ok(Some(status)) = c.try_wait()
            {
                me.child = None;
                return Err(RecordError::ExitedAtStart(status));
            }
            if std::time::Instant::now() > deadline {
                return Err(RecordError::NoAttach(timeout));
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        // Connect to the subscriber now rather than on the first send.
        let _ = iceoryx2::port::update_connections::UpdateConnections::update_connections(
            &me.publisher,
        );
        Ok(me)
    }

    fn new(
        publisher: FramePublisher,
        child: Option<std::process::Child>,
        run: &shared_types::services::RunId,
        target: PathBuf,
        node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    ) -> Self {
        let part = match &child {
            Some(c) => part_path(&target, c.id()),
            None => PathBuf::new(),
        };
        Self {
            publisher,
            child,
            run: run.clone(),
            target,
            part,
            frames: 0,
            last_check: Instant::now(),
            died: None,
            node,
        }
    }

    /// Looks (at most every [`RECORDER_CHECK`]) whether the recorder is still there; the
    /// first time it is not, says so at once, with the salvage command.
    fn check_alive(&mut self) {
        if self.died.is_some() || self.last_check.elapsed() < RECORDER_CHECK {
            return;
        }
        self.last_check = Instant::now();
        let Some(c) = self.child.as_mut() else { return };
        if let Ok(Some(status)) = c.try_wait() {
            self.child = None;
            self.died = Some(status);
            self.let_go_of_dead_recorder();
            eprintln!(
                "error: the recorder died ({status}) at frame {}; the simulation goes on. Partial recording: {}; recover it with `recorder salvage {} OUT.mcap`",
                self.frames,
                self.partial().display(),
                self.partial().display()
            );
        }
    }

    /// Removes the dead recorder's node from the frame service, so the frames queued for it
    /// are given back: left in place, its queue ([`recorder::live::frame_buffer`], up to
    /// 32 MiB of shared memory) fills with frames nobody reads and holds them to the end of
    /// the run (the soak measured the server's memory and `/dev/shm` growing by that much).
    fn let_go_of_dead_recorder(&mut self) {
        let _ = self.node.try_cleanup_dead_nodes();
        let _ = iceoryx2::port::update_connections::UpdateConnections::update_connections(
            &self.publisher,
        );
    }

    /// The file a dead recorder left: its part file, or the target if it got renamed.
    fn partial(&self) -> &Path {
        if self.part.exists() || !self.target.exists() {
            &self.part
        } else {
            &self.target
        }
    }

    fn died_report(&self) -> RecorderReport {
        let path = self.partial();
        RecorderReport {
            path: path.display().to_string(),
            frames: self.frames,
            dropped: 0,
            messages: 0,
            bytes: std::fs::metadata(path).map_or(0, |m| m.len()),
            died: true,
            failed_exit: None,
        }
    }

    /// Waits for the recorder to write its last chunk and exit; its report goes into the
    /// summary. A recorder that died, or was killed at the end, gives a report with
    /// `died: true` and the partial file's path; one that exited with an error of its own
    /// (it could not write the file) gives `failed_exit`, not `died`.
    pub fn finish(&mut self, timeout: std::time::Duration) -> Option<RecorderReport> {
        if self.died.is_some() {
            return Some(self.died_report());
        }
        let mut child = self.child.take()?;
        let status = wait_or_terminate(&mut child, timeout);
        // The recorder writes its report last, just before it exits with success; a
        // recorder that failed or was killed leaves none.
        let report =
            std::fs::read_to_string(shared_types::services::recorder_report_file(&self.run))
                .ok()
                .and_then(|text| serde_json::from_str(&text).ok());
        Some(report.unwrap_or_else(|| {
            let mut r = self.died_report();
            if let Some(code) = status.and_then(|s| s.code()).filter(|c| *c != 0) {
                r.died = false;
                r.failed_exit = Some(code);
            }
            r
        }))
    }
}

/// The exit status of `child` within `timeout`; after it, SIGTERM (which lets a recorder
/// finish its file) and a wait. `None` when it cannot be waited for or ran past the timeout.
fn wait_or_terminate(
    child: &mut std::process::Child,
    timeout: Duration,
) -> Option<std::process::ExitStatus> {
    let deadline = Instant::now() + timeout;
    loop {
        match child.try_wait() {
            Ok(Some(status)) => return Some(status),
            Ok(None) if Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(2));
            }
            Ok(None) => break,
            Err(_) => return None,
        }
    }
    shared_types::children::signal(child.id(), libc::SIGTERM);
    let _ = child.wait();
    None
}

impl FrameSink for ProcessRecording {
    fn frame(&mut self, header: &FrameHeader, robots: &[RobotFrame]) -> Result<(), RecordError> {
        self.check_alive();
        self.frames += u64::from(self.died.is_none());
        let failed = |what| {
            move |e: &dyn std::fmt::Debug| RecordError::Frames {
                what,
                cause: format!("{e:?}"),
            }
        };
        let mut s = self
            .publisher
            .loan_slice_uninit(robots.len())
            .map_err(|e| failed("frame loan")(&e))?;
        *s.user_header_mut() = *header;
        let s = s.write_from_slice(robots);
        s.send().map_err(|e| failed("frame send")(&e))?;
        Ok(())
    }
}

impl Drop for ProcessRecording {
    fn drop(&mut self) {
        if let Some(c) = self.child.take() {
            reap_all(vec![c], Duration::ZERO, Late::Terminate);
        }
    }
}
