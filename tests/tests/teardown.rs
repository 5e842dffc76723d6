//! How a process run's agents end is in the summary (`teardown`): agents that exit after
//! their stop are counted as exited; one that cannot (stopped with SIGSTOP) is killed when
//! the stop grace runs out and counted as killed, and nothing of the run is left.

use rendezvous_tests::{
    Scratch, agent_with_id, assert_nothing_left, await_agents, bin, kill, read_json, scenario_path,
};
use std::process::{Command, Stdio};

#[test]
fn an_agent_that_cannot_stop_is_killed_and_counted() {
    let dir = Scratch::new("teardown");
    let (sum, runs) = (dir.path("s.json"), dir.path("runs"));
    let run_id = format!("td{}", std::process::id());
    let mut child = Command::new(bin("world-server"))
        .arg("run")
        .arg(scenario_path("sec7-comparison"))
        .args([
            "--mode",
            "realtime",
            "--duration",
            "3",
            "--no-record",
            "--quiet",
        ])
        .args(["--run-id", &run_id, "--summary"])
        .arg(&sum)
        .env(shared_types::services::RUNS_DIR_ENV, &runs)
        .stdin(Stdio::null())
        .spawn()
        .unwrap();
    let pid = child.id();
    await_agents(pid, 10);
    let victim = agent_with_id(pid, 5).expect("agent 5 runs");
    kill(victim, "STOP");
    assert!(child.wait().unwrap().success());
    let t = read_json(&sum)["teardown"].clone();
    assert_eq!(t["agents_exited"], 9, "{t}");
    assert_eq!(t["agents_killed"], 1, "{t}");
    assert!(t["seconds"].as_f64().unwrap() > 0.0, "{t}");
    assert_nothing_left(&runs, &[&run_id]);
}

#[test]
fn an_in_process_run_has_no_teardown() {
    let dir = Scratch::new("teardown-inproc");
    let sum = dir.path("s.json");
    let o = Command::new(bin("world-server"))
        .arg("run")
        .arg(scenario_path("fig6-modified-single"))
        .args([
            "--agents",
            "in-process",
            "--no-record",
            "--quiet",
            "--summary",
        ])
        .arg(&sum)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(read_json(&sum)["teardown"].is_null());
}
