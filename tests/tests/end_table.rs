//! What the end-of-run table and the server's stderr tell a person about a degraded run:
//! robots not reached (short, with a count), agents that went down, realtime staleness and
//! overruns, and agents' stderr lines prefixed with their robot.

use rendezvous_tests::{
    Scratch, agent_with_id, await_agents, bin, kill, output, scenario_path, tool,
};
use shared_types::services::{RUNS_DIR_ENV, RunId, iox_root};
use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The table row whose label is `label`.
fn row<'a>(table: &'a str, label: &str) -> Option<&'a str> {
    table.lines().find(|l| l.trim_start().starts_with(label))
}

#[test]
fn many_robots_not_reached_fit_on_a_short_line_with_a_count() {
    let dir = Scratch::new("table64");
    let text = std::fs::read_to_string(scenario_path("fig7-modified-swarm"))
        .unwrap()
        .replace("count = 10", "count = 64");
    assert!(
        text.contains("count = 64"),
        "the scenario has a random robot count"
    );
    let sc = dir.path("swarm64.toml");
    std::fs::write(&sc, text).unwrap();
    let summary = dir.path("s.json");
    let out = output(
        tool("world-server")
            .args(["run", s(&sc), "--agents", "in-process", "--no-record"])
            .args(["--duration", "1", "--summary", s(&summary)]),
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let sm: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let missing = 64 - sm["reached"].as_u64().unwrap();
    assert!(
        missing > 10,
        "one simulated second leaves most robots out ({missing})"
    );
    let table = String::from_utf8_lossy(&out.stdout);
    let line = row(&table, "not reached").expect("a not-reached row");
    assert!(line.len() < 400, "short line: {line}");
    assert!(
        line.ends_with(&format!(", and {} more", missing - 10)),
        "{line}"
    );
    assert_eq!(line.matches("from goal").count(), 10, "{line}");
    assert!(
        row(&table, "staleness").is_none(),
        "lockstep has no staleness row"
    );
    assert!(row(&table, "agents down").is_none(), "no agent went down");
}

/// An agent command that says hello on stderr and then becomes robot-agent.
fn chatty_agent(dir: &Scratch) -> std::path::PathBuf {
    let script = dir.path("chatty-agent.sh");
    let body = format!(
        "#!/bin/sh\necho \"hello from $RENDEZVOUS_ROBOT_ID\" >&2\nexec {} \"$@\"\n",
        s(&bin("robot-agent"))
    );
    std::fs::write(&script, body).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    script
}

#[test]
fn a_realtime_process_run_shows_the_down_robot_timing_and_prefixed_stderr() {
    let dir = Scratch::new("table-down");
    let runs = dir.path("runs");
    let agent = chatty_agent(&dir);
    let sc = scenario_path("sec7-comparison");
    let run_id = "endtabledown";
    let mut child = Command::new(bin("world-server"))
        .args([
            "run",
            s(&sc),
            "--mode",
            "realtime",
            "--duration",
            "4",
            "--no-record",
        ])
        .args(["--run-id", run_id, "--agent-cmd", s(&agent)])
        .env(RUNS_DIR_ENV, &runs)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    // Read stderr while the run goes, so a full pipe never stalls the server.
    let mut err_pipe = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        let _ = err_pipe.read_to_string(&mut text);
        text
    });
    await_agents(pid, 10);
    std::thread::sleep(Duration::from_millis(500));
    kill(agent_with_id(pid, 3).expect("agent 3 runs"), "KILL");
    let out = child.wait_with_output().unwrap();
    let stderr = reader.join().unwrap();
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let table = String::from_utf8_lossy(&out.stdout);

    let down = row(&table, "agents down").expect("an agents-down row");
    assert!(down.ends_with("robot 3 down 1x, restarted 0x"), "{down}");
    let stale = row(&table, "staleness").expect("a staleness row in realtime");
    assert!(stale.contains("mean") && stale.contains("p99"), "{stale}");
    assert!(
        stale.contains(" ms)"),
        "staleness in ms as well as ticks: {stale}"
    );
    // The agent command moved the robots, and the table says so, not the scenario's law.
    let controller = row(&table, "controller").expect("a controller row");
    assert!(
        controller.ends_with(&format!("custom (`{}`)", s(&agent))),
        "{controller}"
    );
    let over = row(&table, "overruns").expect("an overruns row in realtime");
    assert!(over.contains("ticks (") && over.ends_with("%)"), "{over}");
    for k in 0..10 {
        let line = format!("[robot {k}] hello from {k}");
        assert!(
            stderr.lines().any(|l| l == line),
            "no `{line}` in:\n{stderr}"
        );
    }
    assert!(
        stderr
            .lines()
            .all(|l| !l.contains("hello from") || l.starts_with("[robot ")),
        "every agent line is prefixed:\n{stderr}"
    );
    let left: Vec<_> = std::fs::read_dir(&runs)
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "run folders left: {left:?}");
    assert!(!iox_root(&RunId::parse(run_id).unwrap()).exists());
}
