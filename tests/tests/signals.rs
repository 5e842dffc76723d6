//! Ctrl-C and SIGTERM as a terminal or a service manager sends them: to the server's whole
//! process group. Only the server may act on them; its agents (in a process group of their
//! own) must keep answering until the server stops them, so the shutdown costs no missed
//! command and marks no agent down.

use rendezvous_tests::{Scratch, await_agents, bin, scenario_path};
use serde_json::Value;
use shared_types::services::{self, RunId};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

/// Starts a long 10-robot lockstep run as the leader of its own process group (as a shell
/// starts a foreground job), signals the group once the run is going, and returns the exit
/// code and the summary.
fn signal_the_group(runs: &Scratch, run_id: &str, signal: &str, mode: &str) -> (i32, Value) {
    let out = runs.path(&format!("{run_id}.json"));
    let sc = scenario_path("sec7-comparison");
    let mut child = Command::new(bin("world-server"))
        .args([
            "run",
            sc.to_str().unwrap(),
            "--duration",
            "300",
            "--no-record",
        ])
        .args(["--quiet", "--mode", mode, "--run-id", run_id, "--summary"])
        .arg(&out)
        .env(services::RUNS_DIR_ENV, runs.path("runs"))
        .stdout(Stdio::null())
        .process_group(0)
        .spawn()
        .expect("world-server starts");
    let pid = child.id();
    await_agents(pid, 10);
    // Let the run tick for a while, then signal the whole group, as a terminal does.
    std::thread::sleep(Duration::from_millis(500));
    let status = Command::new("kill")
        .args([&format!("-{signal}"), "--", &format!("-{pid}")])
        .status()
        .unwrap();
    assert!(status.success(), "kill -{signal} -{pid}");
    let status = child.wait().unwrap();
    let summary = serde_json::from_str(&std::fs::read_to_string(&out).expect("summary written"))
        .expect("summary is JSON");
    (status.code().unwrap_or(-1), summary)
}

fn assert_clean_shutdown(summary: &Value, run_id: &str) {
    assert_eq!(summary["interrupted"], true);
    assert!(summary["ticks"].as_u64().unwrap() > 0, "the run had ticked");
    let robots = summary["per_robot"].as_array().unwrap();
    assert_eq!(robots.len(), 10);
    for r in robots {
        assert_eq!(r["agent_down"], 0, "robot {} marked down", r["id"]);
        assert_eq!(r["missed_commands"], 0, "robot {} missed commands", r["id"]);
    }
    assert_eq!(summary["missed_commands"], 0);
    let run = RunId::parse(run_id).unwrap();
    let left: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_str().unwrap().starts_with(&run.prefix()))
        .collect();
    assert!(left.is_empty(), "shared memory left: {left:?}");
    assert!(!services::iox_root(&run).exists(), "iceoryx2 root left");
}

#[test]
fn ctrl_c_to_the_process_group_stops_the_run_cleanly() {
    let runs = Scratch::new("sigint");
    // Three tries: the race this guards against hit 2 runs in 4.
    for k in 0..3 {
        let id = format!("sigint-{k}");
        let (code, summary) = signal_the_group(&runs, &id, "INT", "lockstep");
        assert_eq!(code, 130, "exit code after Ctrl-C");
        assert_clean_shutdown(&summary, &id);
    }
    assert!(!Path::new(&runs.path("runs")).exists() || is_empty(&runs.path("runs")));
}

#[test]
fn sigterm_to_the_process_group_stops_the_run_cleanly() {
    let runs = Scratch::new("sigterm");
    let (code, summary) = signal_the_group(&runs, "sigterm-ls", "TERM", "lockstep");
    assert_eq!(code, 143, "exit code after SIGTERM");
    assert_clean_shutdown(&summary, "sigterm-ls");
}

fn is_empty(dir: &Path) -> bool {
    std::fs::read_dir(dir).map_or(true, |mut d| d.next().is_none())
}
