//! The recorder process: attaches to a running world server over iceoryx2 and records every
//! frame it publishes, without ever holding the simulation back (the frame service
//! overwrites the oldest frame when the recorder falls behind; the gap is counted).

use crate::info::{RecorderReport, WorldInfo};
use crate::recording::{RecordOptions, Recording};
use shared_types::contract::{self, Side};
use shared_types::frame::RobotFrame;
use shared_types::services::{self, RunId};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Shared memory one subscriber's frame buffer may take.
const FRAME_BUFFER_BYTES: usize = 32 << 20;

/// Frames the service buffers for the recorder with `robots` robots: as many as fit in
/// 32 MiB, between 64 and 8192 (at 10 robots, 8192 frames cover 82 s at 100 Hz; at 256
/// robots, about 5 s). A short lockstep run fits whole, so the recorder cannot drop any of it
/// however far it falls behind; the server never waits for it.
pub fn frame_buffer(robots: usize) -> usize {
    (FRAME_BUFFER_BYTES / (std::mem::size_of::<RobotFrame>() * robots.max(1))).clamp(64, 8192)
}

#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// No such run: exit code 2.
    #[error("{0}")]
    NoSuchRun(String),
    #[error("{0}")]
    Failed(String),
}

fn failed<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> LiveError {
    move |e| LiveError::Failed(format!("{what}: {e:?}"))
}

/// Reads the run's `run.json` (written by the server before it creates its services).
pub fn read_run_info(run: &RunId) -> Result<WorldInfo, LiveError> {
    let path = services::run_info_file(run);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| LiveError::NoSuchRun(format!("run {run} has no {} ({e})", path.display())))?;
    serde_json::from_str(&text).map_err(|e| LiveError::Failed(format!("{}: {e}", path.display())))
}

/// Records run `run` into `out` until its last frame, until its server goes away, or until
/// `stop` is set; then finishes the file and writes the report next to the run.
pub fn record_run(
    run: &RunId,
    out: &Path,
    opts: RecordOptions,
    stop: &AtomicBool,
) -> Result<RecorderReport, LiveError> {
    if services::live_server_pid(run).is_none() {
        return Err(LiveError::NoSuchRun(format!(
            "no world server is running run {run}"
        )));
    }
    let info = read_run_info(run)?;
    let info_robots = info.robots;
    let node =
        contract::node(run, info.robots, None).map_err(|e| LiveError::Failed(e.to_string()))?;
    // The server creates the service right after run.json; give it a moment.
    let deadline = Instant::now() + Duration::from_secs(10);
    let svc = loop {
        match contract::frame_service(&node, run, frame_buffer(info_robots), Side::Open) {
            Ok(s) => break s,
            Err(e) if Instant::now() > deadline => {
                return Err(LiveError::NoSuchRun(format!(
                    "run {run} publishes no frames ({e})"
                )));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    };
    let sub = svc
        .subscriber_builder()
        .buffer_size(frame_buffer(info_robots))
        .create()
        .map_err(failed("frame subscriber"))?;
    let mut rec = Recording::create(out, info, opts)
        .map_err(|e| LiveError::Failed(format!("cannot write {}: {e}", out.display())))?;
    let write_err = |e| LiveError::Failed(format!("writing {}: {e}", out.display()));
    let mut last_alive_check = Instant::now();
    'outer: loop {
        let mut got = false;
        while let Some(s) = sub.receive().map_err(failed("receive a frame"))? {
            got = true;
            let h = *s.user_header();
            rec.frame(&h, s.payload()).map_err(write_err)?;
            if h.last != 0 {
                break 'outer;
            }
        }
        if stop.load(Ordering::Relaxed) {
            break;
        }
        if !got {
            if last_alive_check.elapsed() > Duration::from_millis(200) {
                last_alive_check = Instant::now();
                if services::live_server_pid(run).is_none() {
                    break;
                }
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    // The agents have joined by now (or never will): what they said they run.
    let hellos = shared_types::hello::read_all(run, info_robots);
    rec.note_agents(&hellos).map_err(write_err)?;
    let report = rec.finish().map_err(write_err)?;
    let file = services::recorder_report_file(run);
    let tmp = file.with_extension("json.tmp");
    if std::fs::write(&tmp, serde_json::to_string(&report).unwrap_or_default()).is_ok() {
        let _ = std::fs::rename(&tmp, &file);
    }
    Ok(report)
}
