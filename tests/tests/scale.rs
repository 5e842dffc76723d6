//! The process runtime at scale (structure only, never timings): 1,024 agent processes start,
//! run 10 lockstep ticks and stop, with nothing left in `/dev/shm` or the run root, and the
//! same trajectory digest as the run in-process. The server holds about 17 descriptors per
//! agent, so a hard open-file limit of 20,000 holds 1,024 agents; where the limit cannot
//! (below about 18,300), the test runs the most that it can hold, and checks that one more
//! than that is refused up front with a message naming the limit.

use rendezvous_tests::{Scratch, bin};
use serde_json::Value;
use shared_types::services::{self, RunId};
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

/// The most agent processes one run may start (`world-server`'s limit).
const MAX_AGENTS: usize = 1024;

/// A scenario with `n` robots on a grid 3 apart, no obstacles, 10 ticks of 0.01 s.
fn grid_scenario(n: usize) -> String {
    let side = (n as f64).sqrt().ceil() as usize;
    let size = 10 + 3 * side + 20;
    let mut positions = String::new();
    for i in 0..n {
        let (x, y) = (5 + 3 * (i % side), 5 + 3 * (i / side));
        let _ = write!(positions, "[{x}.0, {y}.0], ");
    }
    format!(
        r#"name = "grid-{n}"
[world]
bounds = [[0.0, 0.0], [{size}.0, {size}.0]]
dt = 0.01
duration = 0.1
seed = 1
[robots]
radius = 0.5
safe_distance = 2.0
sensing_range = 4.0
max_speed = 3.0
positions = [{positions}]
[rendezvous]
point = [{goal}.0, {goal}.0]
reach_radius = 8.0
[controller]
kind = "modified-nsb"
"#,
        goal = size - 5
    )
}

fn leftovers(run: &RunId, runs_dir: &Path) -> Vec<String> {
    let mut left: Vec<String> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .filter(|f| f.starts_with(&run.prefix()))
        .collect();
    for dir in [services::iox_root(run), runs_dir.join(run.as_str())] {
        if dir.exists() {
            left.push(dir.display().to_string());
        }
    }
    left
}

fn run_grid(dir: &Scratch, n: usize, run: &RunId) -> std::process::Output {
    let scenario = dir.path(&format!("grid-{n}.toml"));
    std::fs::write(&scenario, grid_scenario(n)).unwrap();
    Command::new(bin("world-server"))
        .args(["run", scenario.to_str().unwrap(), "--no-record", "--quiet"])
        // Generous: the machine may be loaded; this test is about structure, not speed.
        .args([
            "--join-timeout-s",
            "600",
            "--run-id",
            run.as_str(),
            "--summary",
        ])
        .arg(dir.path(&format!("{run}.json")))
        .env(services::RUNS_DIR_ENV, dir.path("runs"))
        .output()
        .expect("world-server starts")
}

#[test]
fn a_thousand_and_twenty_four_agents_start_tick_and_stop_clean() {
    let dir = Scratch::new("scale");
    let runs = dir.path("runs");
    let limit = rendezvous_engine::transport::process_agent_limit();
    let agents = MAX_AGENTS.min(limit);
    if agents < MAX_AGENTS {
        eprintln!("open-file limit holds {limit} agents: running {agents}, not {MAX_AGENTS}");
        let over = RunId::parse("scale-over").unwrap();
        let refused = run_grid(&dir, agents + 1, &over);
        let err = String::from_utf8_lossy(&refused.stderr);
        assert_eq!(refused.status.code(), Some(1), "{err}");
        assert!(err.contains("open files"), "{err}");
        assert!(leftovers(&over, &runs).is_empty());
    }
    let run = RunId::parse("scale-max").unwrap();
    let output = run_grid(&dir, agents, &run);
    let out = dir.path(&format!("{run}.json"));
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(s["agents"], "process");
    assert_eq!(s["mode"], "lockstep");
    assert_eq!(s["ticks"], 10);
    assert_eq!(s["robots"], agents);
    let robots = s["per_robot"].as_array().unwrap();
    assert_eq!(robots.len(), agents);
    for r in robots {
        assert_eq!(r["missed_commands"], 0, "robot {}", r["id"]);
        assert_eq!(r["agent_down"], 0, "robot {}", r["id"]);
    }
    // Every agent read its stop and exited: none was killed at the end of the grace (before
    // the stops were windowed, the last ~130 of 1,024 stops could not be sent).
    assert_eq!(s["teardown"]["agents_exited"], agents, "{}", s["teardown"]);
    assert_eq!(s["teardown"]["agents_killed"], 0, "{}", s["teardown"]);
    let left = leftovers(&run, &runs);
    assert!(left.is_empty(), "left behind: {left:?}");
    let inproc = RunId::parse("scale-inproc").unwrap();
    let o = run_grid_in_process(&dir, agents, &inproc);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let i: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path(&format!("{inproc}.json"))).unwrap(),
    )
    .unwrap();
    assert_eq!(s["trajectory_digest"], i["trajectory_digest"]);
}

fn run_grid_in_process(dir: &Scratch, n: usize, run: &RunId) -> std::process::Output {
    Command::new(bin("world-server"))
        .arg("run")
        .arg(dir.path(&format!("grid-{n}.toml")))
        .args([
            "--agents",
            "in-process",
            "--no-record",
            "--quiet",
            "--summary",
        ])
        .arg(dir.path(&format!("{run}.json")))
        .env(services::RUNS_DIR_ENV, dir.path("runs"))
        .output()
        .expect("world-server starts")
}
