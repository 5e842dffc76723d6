//! The multi-process runtime: a world server and one robot-agent process per robot over
//! iceoryx2. Every test uses its own runs folder and run ids, so tests run in parallel, and
//! checks that nothing of its runs is left behind.

use rendezvous_engine::scenario::Overrides;
use rendezvous_tests::{
    Scratch, agent_with_id, assert_nothing_left, await_agents, bin, children_named, kill, load,
    output, read_json, run_in_process, running, scenario_path, stderr, succeed, tool, wait_until,
};
use serde_json::Value;
use shared_types::ControllerKind;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

/// A server run in its own runs folder.
struct Server {
    runs: Scratch,
}

impl Server {
    fn new(tag: &str) -> Self {
        Self {
            runs: Scratch::new(tag),
        }
    }

    fn command(&self, args: &[&str]) -> Command {
        let mut c = Command::new(bin("world-server"));
        c.args(args)
            .env(shared_types::services::RUNS_DIR_ENV, self.runs_dir());
        c
    }

    /// The runs folder; outputs go beside it, in the scratch root.
    fn runs_dir(&self) -> PathBuf {
        self.runs.0.join("runs")
    }

    /// Runs the server to its end; fails the test unless it exits with status 0.
    fn succeed(&self, args: &[&str]) -> Output {
        succeed(&mut self.command(args))
    }

    fn spawn(&self, args: &[&str]) -> Child {
        self.command(args)
            .stdout(Stdio::null())
            .spawn()
            .expect("world-server starts")
    }

    /// Nothing of any run is left: no run folder, no shared memory with the run's prefix.
    fn assert_clean(&self, run_ids: &[&str]) {
        assert_nothing_left(&self.runs_dir(), run_ids);
    }
}

fn summary(path: &Path) -> Value {
    read_json(path)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn processes_give_the_in_process_digest_with_one_agent_per_robot() {
    let srv = Server::new("digest");
    let sc = scenario_path("sec7-comparison");
    for (controller, kind) in [
        ("nsb", ControllerKind::Nsb),
        ("modified-nsb", ControllerKind::ModifiedNsb),
    ] {
        let out = srv.runs.path(&format!("{controller}.json"));
        let run_id = format!("digest-{controller}");
        let mut child = srv.spawn(&[
            "run",
            s(&sc),
            "--controller",
            controller,
            "--duration",
            "25",
            "--no-record",
            "--quiet",
            "--run-id",
            &run_id,
            "--summary",
            s(&out),
        ]);
        // While it runs, the server has exactly N robot-agent children.
        let pid = child.id();
        let mut most = 0;
        let saw_all = wait_until(Duration::from_secs(30), || {
            most = most.max(children_named(pid, "robot-agent").len());
            most == 10 || child.try_wait().ok().flatten().is_some()
        });
        assert!(saw_all && most == 10, "saw at most {most} agent processes");
        assert!(child.wait().unwrap().success());
        let p = summary(&out);
        assert_eq!(p["agents"], "process");
        assert_eq!(p["run_id"], run_id.as_str());
        let solo = run_in_process(&load(
            "sec7-comparison",
            &Overrides {
                controller: Some(kind),
                duration: Some(25.0),
                ..Overrides::default()
            },
        ));
        assert_eq!(
            p["trajectory_digest"],
            solo.trajectory_digest.as_str(),
            "{controller}: processes and in-process differ"
        );
        assert_eq!(p["missed_commands"], 0);
        srv.assert_clean(&[&run_id]);
    }
}

/// Starts a long lockstep run and SIGKILLs agent `victim` once the run is going.
fn kill_one_agent(srv: &Server, out: &Path, run_id: &str, extra: &[&str]) -> Value {
    let sc = scenario_path("sec7-comparison");
    let mut args = vec![
        "run",
        s(&sc),
        "--duration",
        "200",
        "--no-record",
        "--quiet",
        "--tick-timeout-ms",
        "300",
        "--run-id",
        run_id,
        "--summary",
        s(out),
    ];
    args.extend_from_slice(extra);
    let mut child = srv.spawn(&args);
    let pid = child.id();
    await_agents(pid, 10);
    std::thread::sleep(Duration::from_millis(300));
    // Robot 3's agent: its command line names `--id 3`.
    let victim = agent_with_id(pid, 3).expect("agent 3 runs");
    kill(victim, "KILL");
    let status = child.wait().unwrap();
    assert!(status.success(), "the run completes: {status}");
    summary(out)
}

#[test]
fn a_killed_agent_costs_only_its_robot() {
    let srv = Server::new("kill-agent");
    let out = srv.runs.path("s.json");
    let sm = kill_one_agent(&srv, &out, "kill-agent", &[]);
    let robots = sm["per_robot"].as_array().unwrap();
    let r3 = &robots[3];
    assert_eq!(r3["agent_down"], 1);
    assert!(r3["missed_commands"].as_u64().unwrap() > 0);
    for (i, r) in robots.iter().enumerate().filter(|(i, _)| *i != 3) {
        assert_eq!(r["missed_commands"], 0, "robot {i} missed commands");
        assert_eq!(r["agent_down"], 0);
        assert!(
            r["path_length"].as_f64().unwrap() > 10.0,
            "robot {i} kept moving"
        );
    }
    assert_eq!(sm["collisions"]["robot_obstacle"], 0);
    srv.assert_clean(&["kill-agent"]);
}

#[test]
fn a_restarted_agent_moves_its_robot_again() {
    let srv = Server::new("restart");
    let out = srv.runs.path("s.json");
    let sm = kill_one_agent(&srv, &out, "restart-agent", &["--restart-agents"]);
    let r3 = &sm["per_robot"][3];
    assert_eq!(r3["agent_down"], 1);
    assert_eq!(r3["agent_restarts"], 1);
    // The tick that found it dead is missed; the new agent joins before the next one.
    assert!(
        r3["missed_commands"].as_u64().unwrap() <= 2,
        "{}",
        r3["missed_commands"]
    );
    assert_eq!(r3["reached"], true, "robot 3 kept going after the restart");
    srv.assert_clean(&["restart-agent"]);
}

#[test]
fn a_killed_server_takes_its_agents_and_the_next_run_starts_clean() {
    let srv = Server::new("kill-server");
    let sc = scenario_path("sec7-comparison");
    let mut child = srv.spawn(&[
        "run",
        s(&sc),
        "--mode",
        "realtime",
        "--duration",
        "300",
        "--no-record",
        "--quiet",
        "--run-id",
        "killed",
    ]);
    let pid = child.id();
    await_agents(pid, 10);
    std::thread::sleep(Duration::from_millis(200));
    let agents = children_named(pid, "robot-agent");
    kill(pid, "KILL");
    let _ = child.wait();
    // Orphans are reparented; "gone" means exited (not merely a zombie awaiting its reaper).
    assert!(
        wait_until(Duration::from_millis(1000), || agents
            .iter()
            .all(|&a| !running(a))),
        "agents outlived the server by more than 1 s"
    );
    assert!(
        srv.runs_dir().join("killed").exists(),
        "the crash left its run behind (to be cleaned)"
    );

    let out = srv.runs.path("next.json");
    let next = srv.succeed(&[
        "run",
        s(&sc),
        "--duration",
        "2",
        "--no-record",
        "--run-id",
        "next",
        "--summary",
        s(&out),
    ]);
    assert!(
        stderr(&next).contains("stale run"),
        "the next start cleans up"
    );
    srv.assert_clean(&["killed", "next"]);
}

#[test]
fn clean_removes_what_a_crash_left() {
    let srv = Server::new("clean");
    let sc = scenario_path("fig4-nsb-single");
    let mut child = srv.spawn(&[
        "run",
        s(&sc),
        "--mode",
        "realtime",
        "--no-record",
        "--quiet",
        "--run-id",
        "crashed",
    ]);
    let pid = child.id();
    await_agents(pid, 1);
    kill(pid, "KILL");
    let _ = child.wait();
    let prefix = "rdv_crashed_";
    let has_shm = || {
        std::fs::read_dir("/dev/shm").unwrap().flatten().any(|e| {
            e.file_name()
                .to_str()
                .is_some_and(|f| f.starts_with(prefix))
        })
    };
    assert!(has_shm());
    wait_until(Duration::from_secs(2), || {
        children_named(pid, "robot-agent").is_empty()
    });
    std::thread::sleep(Duration::from_millis(300));
    let out = srv.succeed(&["clean"]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("crashed"));
    srv.assert_clean(&["crashed"]);
}

#[test]
fn two_runs_at_once_do_not_see_each_other() {
    let srv = Server::new("parallel");
    let (a_out, b_out) = (srv.runs.path("a.json"), srv.runs.path("b.json"));
    let (a_sc, b_sc) = (
        scenario_path("sec7-comparison"),
        scenario_path("fig7-modified-swarm"),
    );
    let mut a = srv.spawn(&[
        "run",
        s(&a_sc),
        "--duration",
        "15",
        "--no-record",
        "--quiet",
        "--run-id",
        "par-a",
        "--summary",
        s(&a_out),
    ]);
    let mut b = srv.spawn(&[
        "run",
        s(&b_sc),
        "--duration",
        "15",
        "--no-record",
        "--quiet",
        "--run-id",
        "par-b",
        "--summary",
        s(&b_out),
    ]);
    assert!(a.wait().unwrap().success());
    assert!(b.wait().unwrap().success());
    let ov = Overrides {
        duration: Some(15.0),
        ..Overrides::default()
    };
    assert_eq!(
        summary(&a_out)["trajectory_digest"],
        run_in_process(&load("sec7-comparison", &ov))
            .trajectory_digest
            .as_str()
    );
    assert_eq!(
        summary(&b_out)["trajectory_digest"],
        run_in_process(&load("fig7-modified-swarm", &ov))
            .trajectory_digest
            .as_str()
    );
    srv.assert_clean(&["par-a", "par-b"]);
}

#[test]
fn realtime_reports_staleness() {
    let srv = Server::new("realtime");
    let out = srv.runs.path("s.json");
    let sc = scenario_path("sec7-comparison");
    srv.succeed(&[
        "run",
        s(&sc),
        "--mode",
        "realtime",
        "--duration",
        "2",
        "--no-record",
        "--quiet",
        "--run-id",
        "rt",
        "--summary",
        s(&out),
    ]);
    let sm = summary(&out);
    assert_eq!(sm["mode"], "realtime");
    assert_eq!(sm["ticks"], 200);
    let st = &sm["staleness"];
    assert!(st["samples"].as_u64().unwrap() > 100, "{st}");
    let (p50, p99, max) = (
        st["us"]["p50"].as_f64().unwrap(),
        st["us"]["p99"].as_f64().unwrap(),
        st["us"]["max"].as_f64().unwrap(),
    );
    assert!(0.0 < p50 && p50 <= p99 && p99 <= max, "{st}");
    // Agents act on a tick's sensing; a command is applied the same or a later tick.
    assert!(st["ticks"]["p50"].as_f64().unwrap() >= 0.0);
    assert!(
        sm["overrun_share"].as_f64().unwrap() >= 0.0
            && sm["overrun_share"].as_f64().unwrap() <= 1.0
    );
    for r in sm["per_robot"].as_array().unwrap() {
        assert!(r["staleness"]["samples"].as_u64().unwrap() > 0);
    }
    srv.assert_clean(&["rt"]);
}

#[test]
fn an_agent_started_by_hand_for_an_unknown_run_exits_2_quickly() {
    let runs = Scratch::new("hand");
    let start = std::time::Instant::now();
    let out = output(
        tool("robot-agent")
            .args(["--run", "nosuchrun", "--id", "0"])
            .env(shared_types::services::RUNS_DIR_ENV, &runs.0),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(start.elapsed() < Duration::from_secs(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no world server is running run nosuchrun")
    );
}

#[test]
fn an_agent_started_by_hand_joins_a_waiting_server() {
    let srv = Server::new("by-hand");
    let out = srv.runs.path("s.json");
    let sc = scenario_path("deadlock-paper-circulation");
    let mut child = srv.spawn(&[
        "run",
        s(&sc),
        "--duration",
        "5",
        "--no-record",
        "--quiet",
        "--run-id",
        "byhand",
        "--spawn-skip",
        "1",
        "--summary",
        s(&out),
    ]);
    await_agents(child.id(), 1);
    let agent = Command::new(bin("robot-agent"))
        .args(["--run", "byhand", "--id", "1"])
        .env(shared_types::services::RUNS_DIR_ENV, srv.runs_dir())
        .status()
        .unwrap();
    assert!(
        agent.success(),
        "the hand-started agent is stopped by the server: {agent}"
    );
    assert!(child.wait().unwrap().success());
    let sm = summary(&out);
    assert_eq!(sm["missed_commands"], 0);
    let solo = run_in_process(&load(
        "deadlock-paper-circulation",
        &Overrides {
            duration: Some(5.0),
            ..Overrides::default()
        },
    ));
    assert_eq!(sm["trajectory_digest"], solo.trajectory_digest.as_str());
    srv.assert_clean(&["byhand"]);
}

/// The tick timeout is generous (200 ms) so that the other agents never miss one on a loaded
/// machine; the stop is long enough (1.5 s) to cost robot 5 several ticks whatever the load.
#[test]
fn a_hung_agent_costs_missed_ticks_and_recovers() {
    let srv = Server::new("hung");
    let out = srv.runs.path("s.json");
    let sc = scenario_path("sec7-comparison");
    let mut child = srv.spawn(&[
        "run",
        s(&sc),
        "--duration",
        "150",
        "--no-record",
        "--quiet",
        "--tick-timeout-ms",
        "200",
        "--run-id",
        "hung",
        "--summary",
        s(&out),
    ]);
    let pid = child.id();
    await_agents(pid, 10);
    std::thread::sleep(Duration::from_millis(200));
    let victim = agent_with_id(pid, 5).expect("agent 5 runs");
    kill(victim, "STOP");
    std::thread::sleep(Duration::from_millis(1500));
    kill(victim, "CONT");
    assert!(child.wait().unwrap().success());
    let sm = summary(&out);
    let r5 = &sm["per_robot"][5];
    let missed = r5["missed_commands"].as_u64().unwrap();
    assert!(
        missed >= 3,
        "stopped for 1.5 s at a 200 ms tick timeout: {missed}"
    );
    assert_eq!(r5["agent_down"], 0, "a hung agent is not a dead one");
    assert_eq!(r5["reached"], true, "it moves again after SIGCONT");
    for (i, r) in sm["per_robot"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != 5)
    {
        assert_eq!(r["missed_commands"], 0, "robot {i}");
    }
    srv.assert_clean(&["hung"]);
}
