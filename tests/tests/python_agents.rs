//! Agents written in Python (`python/rendezvous_agent`, `examples/python`) over the same
//! iceoryx2 contract: their message layouts against the Rust structs, and whole runs through
//! `world-server run --agent-cmd` that must give the Rust agents' digests.
//!
//! The PyPI `iceoryx2` binding (the Rust crate's version) is installed on first use into a
//! venv in `target/python-agents`; a test that cannot get it fails, it is never skipped.
//! Every run uses its own runs folder and run id and checks that nothing is left behind.

use iceoryx2::prelude::ZeroCopySend;
use rendezvous_engine::scenario::Overrides;
use rendezvous_tests::{
    Scratch, assert_nothing_left, bin, load, root, run_in_process, scenario_path,
};
use serde_json::{Value, json};
use shared_types::contract::{self, AgentEvent, AgentEventKind, Control, ControlKind, Wake};
use shared_types::services::{self, RUNS_DIR_ENV, RunId};
use shared_types::{
    AgentConfig, Circulation, Command, ControllerKind, ControllerParams, Mode, Point2,
    SensedObstacle, Sensing,
};
use std::path::{Path, PathBuf};
use std::process::{Command as Process, Output};

/// The PyPI binding's version: the Rust crate's (checked against Cargo.toml below).
const ICEORYX2_VERSION: &str = "0.10.0";

/// The venv's python, with `iceoryx2==ICEORYX2_VERSION` installed.
fn python() -> &'static Path {
    static PYTHON: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PYTHON.get_or_init(|| {
        let exe = std::env::current_exe().expect("test executable path");
        let base = exe
            .ancestors()
            .nth(3)
            .expect("target dir")
            .join("python-agents");
        let venv = base.join("venv");
        let python = venv.join("bin").join("python");
        let done = base.join(format!("iceoryx2-{ICEORYX2_VERSION}.ok"));
        if !done.exists() {
            std::fs::create_dir_all(&base).expect("python-agents dir");
            checked(
                Process::new("python3").args(["-m", "venv"]).arg(&venv),
                "python3 -m venv",
            );
            checked(
                Process::new(&python).args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "--disable-pip-version-check",
                    &format!("iceoryx2=={ICEORYX2_VERSION}"),
                ]),
                "pip install iceoryx2",
            );
            std::fs::write(&done, "").unwrap();
        }
        python
    })
}

fn checked(cmd: &mut Process, what: &str) -> Output {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// What `python -m rendezvous_agent.contract ARGS` prints, as JSON.
fn python_contract(args: &[&str]) -> Value {
    let out = checked(
        Process::new(python())
            .args(["-m", "rendezvous_agent.contract"])
            .args(args)
            .env("PYTHONPATH", root().join("python")),
        "python -m rendezvous_agent.contract",
    );
    serde_json::from_slice(&out.stdout).expect("the contract module prints JSON")
}

/// The Python package's hello is byte for byte Rust's `wire::encode_hello`, long and
/// non-ASCII text cut the same way.
#[test]
fn a_python_hello_is_the_rust_hello() {
    let cases = [
        ("nsb.py:Agent", "rendezvous_agent 0.1.0 (Python 3.11.2)"),
        ("é".repeat(40).leak() as &str, "v".repeat(40).leak() as &str),
    ];
    for (name, version) in cases {
        let code = format!(
            "from rendezvous_agent import contract as c; print(c.encode_hello({name:?}, {version:?}).hex())"
        );
        let out = checked(
            Process::new(python())
                .args(["-c", &code])
                .env("PYTHONPATH", root().join("python")),
            "python encode_hello",
        );
        let py = String::from_utf8_lossy(&out.stdout).trim().to_string();
        let rust =
            shared_types::wire::encode_hello(&shared_types::wire::AgentHello::new(name, version));
        let hex: String = rust.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(py, hex, "{name:?}");
    }
}

/// `{type_name: {size, align, fields: {name: offset}}}` of one Rust message struct.
macro_rules! rust_layout {
    ($t:ty { $($field:ident),* $(,)? }) => {
        (
            // SAFETY: type_name only returns the name given in #[type_name(..)].
            unsafe { <$t as ZeroCopySend>::type_name() }.to_string(),
            json!({
                "size": std::mem::size_of::<$t>(),
                "align": std::mem::align_of::<$t>(),
                "fields": { $(stringify!($field): std::mem::offset_of!($t, $field)),* },
            }),
        )
    };
}

/// Every message struct of the agent contract, every field listed: a field renamed or
/// removed in Rust fails to compile here, one added changes a size or an offset.
fn rust_layouts() -> Value {
    let types = [
        rust_layout!(Point2 { x, y }),
        rust_layout!(SensedObstacle {
            point,
            normal,
            distance
        }),
        rust_layout!(Sensing {
            tick,
            sim_time,
            robot_id,
            has_obstacle,
            position,
            obstacle,
            neighbour_count,
            _reserved,
            neighbours,
            neighbour_velocities,
        }),
        rust_layout!(Command {
            robot_id,
            mode,
            tick,
            velocity
        }),
        rust_layout!(ControllerParams {
            kind,
            circulation,
            k_gtg,
            lambda_ob,
            k_fw,
            safe_distance,
            max_speed,
            gamma,
            barrier_distance,
        }),
        rust_layout!(AgentConfig {
            robot_id,
            _reserved,
            goal,
            params
        }),
        rust_layout!(Control { kind, config }),
    ];
    Value::Object(types.into_iter().collect())
}

/// The wire values of the enums, by their stable names.
fn rust_enums() -> Value {
    let named = |pairs: Vec<(&str, u32)>| -> Value {
        Value::Object(
            pairs
                .into_iter()
                .map(|(n, v)| (n.into(), v.into()))
                .collect(),
        )
    };
    json!({
        "Mode": named(Mode::ALL.iter().map(|m| (m.name(), *m as u32)).collect()),
        "ControllerKind": named(ControllerKind::ALL.iter().map(|k| (k.name(), *k as u32)).collect()),
        "Circulation": named(Circulation::ALL.iter().map(|c| (c.name(), *c as u32)).collect()),
        "ControlKind": named(vec![
            ("configure", ControlKind::Configure as u32),
            ("stop", ControlKind::Stop as u32),
        ]),
    })
}

/// The event ids of the typed control: wake-ups (server -> agent) and agent events.
fn rust_event_ids() -> (Value, Value) {
    let id = |e: iceoryx2::prelude::EventId| Value::from(e.as_value());
    let wake = json!({
        "sensing": id(Wake::Sensing.into()),
        "control": id(Wake::Control.into()),
    });
    let kinds = [
        ("attached", AgentEventKind::Attached),
        ("joined", AgentEventKind::Joined),
        ("command-ready", AgentEventKind::CommandReady),
    ];
    let mut agent = serde_json::Map::new();
    for robot in [0u32, 1, 7, 1023] {
        for (name, kind) in kinds {
            agent.insert(
                format!("{robot}/{name}"),
                id(AgentEvent { robot, kind }.into()),
            );
        }
    }
    (wake, Value::Object(agent))
}

#[test]
fn python_messages_have_the_rust_layouts_type_names_wire_values_and_event_ids() {
    let py = python_contract(&["--layout"]);
    assert_eq!(py["types"], rust_layouts(), "message layouts differ");
    assert_eq!(py["enums"], rust_enums(), "enum wire values differ");
    let (wake, agent) = rust_event_ids();
    assert_eq!(py["wake_ids"], wake, "wake-up event ids differ");
    assert_eq!(py["agent_event_ids"], agent, "agent event ids differ");
}

#[test]
fn python_names_the_rust_services_and_iceoryx2_config() {
    let run = RunId::parse("py-names-1").unwrap();
    let py = python_contract(&["--services", run.as_str(), "7"]);
    let expected = json!({
        "sense": contract::sense(&run, 7).as_str(),
        "command": contract::command(&run, 7).as_str(),
        "config": contract::config(&run, 7).as_str(),
        "command_ready": contract::command_ready(&run).as_str(),
        "prefix": run.prefix(),
        "root": format!("{}/", services::iox_root(&run).display()),
    });
    assert_eq!(py, expected);
}

#[test]
fn the_python_binding_is_the_rust_crates_version() {
    let manifest = std::fs::read_to_string(root().join("Cargo.toml")).unwrap();
    assert!(
        manifest.contains(&format!("iceoryx2 = \"={ICEORYX2_VERSION}\"")),
        "the workspace's iceoryx2 is no longer {ICEORYX2_VERSION}: update ICEORYX2_VERSION and README"
    );
}

/// A world server in its own runs folder.
struct Runs(Scratch);

impl Runs {
    fn new(tag: &str) -> Self {
        Self(Scratch::new(tag))
    }

    fn dir(&self) -> PathBuf {
        self.0.path("runs")
    }

    /// `world-server run SCENARIO ARGS --summary ...`: the exit status and the summary.
    fn run(&self, scenario: &str, args: &[&str]) -> (Output, Option<Value>) {
        let summary = self.0.path(&format!("{}.json", unique_name(args)));
        let out = Process::new(bin("world-server"))
            .arg("run")
            .arg(scenario_path(scenario))
            .args(["--no-record", "--quiet", "--summary"])
            .arg(&summary)
            .args(args)
            .env(RUNS_DIR_ENV, self.dir())
            .output()
            .expect("world-server starts");
        let value = std::fs::read_to_string(&summary)
            .ok()
            .map(|s| serde_json::from_str(&s).expect("summary is JSON"));
        (out, value)
    }

    /// Nothing of the run is left: no run folder, no shared memory, no iceoryx2 root.
    fn assert_clean(&self, run_id: &str) {
        assert_nothing_left(&self.dir(), &[run_id]);
    }
}

fn unique_name(args: &[&str]) -> String {
    args.iter()
        .find(|a| a.starts_with("py-"))
        .map_or("summary".into(), |a| a.to_string())
}

/// `--agent-cmd` for one of the examples, run by the venv's python.
fn example(name: &str) -> String {
    let script = root().join("examples").join("python").join(name);
    format!("{} {}", python().display(), script.display())
}

/// Runs `scenario` with Python agents and asserts a clean, complete lockstep run.
fn python_run(runs: &Runs, scenario: &str, run_id: &str, agent: &str, args: &[&str]) -> Value {
    let mut all = vec!["--run-id", run_id, "--agent-cmd", agent];
    all.extend_from_slice(args);
    let (out, summary) = runs.run(scenario, &all);
    assert!(
        out.status.success(),
        "python agents' run failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = summary.expect("summary written");
    assert_eq!(summary["agents"], "process");
    // A user's controller is never credited to ours: `custom`, and the command verbatim.
    assert_eq!(summary["controller"], "custom");
    assert_eq!(summary["agent_cmd"], agent);
    assert_eq!(
        summary["missed_commands"], 0,
        "a python agent missed a tick"
    );
    assert_eq!(summary["refused_commands"], 0);
    assert_python_named_itself(&summary, agent, 0..summary["robots"].as_u64().unwrap());
    runs.assert_clean(run_id);
    summary
}

/// The summary says robots `robots` ran the Python script of `agent` (`<script>:<function>`,
/// version `rendezvous_agent 0.1.0 py3.x.y`), as the agents said when they joined.
fn assert_python_named_itself(summary: &Value, agent: &str, robots: std::ops::Range<u64>) {
    let script = Path::new(agent.split_whitespace().last().unwrap())
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let groups = summary["reported_controllers"].as_array().unwrap();
    let py = groups
        .iter()
        .find(|g| {
            g["version"]
                .as_str()
                .unwrap()
                .starts_with("rendezvous_agent 0.1.0 py3.")
        })
        .unwrap_or_else(|| panic!("no Python agent named itself: {groups:?}"));
    let name = py["controller"].as_str().unwrap();
    assert!(name.starts_with(&format!("{script}:")), "{name}");
    let want: Vec<u64> = robots.collect();
    assert_eq!(py["robots"], json!(want), "{groups:?}");
}

fn in_process_digest(scenario: &str, overrides: Overrides) -> String {
    run_in_process(&load(scenario, &overrides)).trajectory_digest
}

#[test]
fn a_python_go_to_goal_swarm_gives_the_rust_in_process_digest() {
    let runs = Runs::new("py-gtg");
    let args = ["--controller", "go-to-goal", "--duration", "20"];
    let py = python_run(
        &runs,
        "fig7-modified-swarm",
        "py-gtg",
        &example("go_to_goal.py"),
        &args,
    );
    let rust = in_process_digest(
        "fig7-modified-swarm",
        Overrides {
            controller: Some(ControllerKind::GoToGoal),
            duration: Some(20.0),
            ..Overrides::default()
        },
    );
    assert_eq!(py["trajectory_digest"], rust.as_str());
    assert_eq!(py["robots"], 10);
}

#[test]
fn a_python_modified_nsb_agent_brings_fig6s_robot_in_like_the_rust_one() {
    let runs = Runs::new("py-fig6");
    let py = python_run(
        &runs,
        "fig6-modified-single",
        "py-fig6",
        &example("nsb.py"),
        &[],
    );
    assert_eq!(py["reached"], 1, "fig6's robot did not arrive");
    assert!(
        py["per_robot"][0]["mode_ticks"]["follow-wall"].as_u64() > Some(0),
        "it went round the obstacle by following the wall"
    );
    let rust = in_process_digest("fig6-modified-single", Overrides::default());
    assert_eq!(py["trajectory_digest"], rust.as_str());
}

#[test]
fn python_nsb_agents_give_the_rust_digests_of_a_swarm() {
    let runs = Runs::new("py-swarm");
    for (controller, kind, run_id) in [
        ("nsb", ControllerKind::Nsb, "py-swarm-nsb"),
        ("modified-nsb", ControllerKind::ModifiedNsb, "py-swarm-mod"),
    ] {
        let args = [
            "--controller",
            controller,
            "--circulation",
            "clockwise",
            "--duration",
            "30",
        ];
        let py = python_run(
            &runs,
            "fig7-modified-swarm",
            run_id,
            &example("nsb.py"),
            &args,
        );
        let rust = in_process_digest(
            "fig7-modified-swarm",
            Overrides {
                controller: Some(kind),
                circulation: Some(Circulation::Clockwise),
                duration: Some(30.0),
                ..Overrides::default()
            },
        );
        assert_eq!(py["trajectory_digest"], rust.as_str(), "{controller}");
    }
}

#[test]
fn agents_get_their_run_and_robot_as_arguments_and_environment() {
    // The wrapper checks that the server's arguments (after the command's own) agree with
    // the environment, then starts the Python agent with the environment alone.
    let runs = Runs::new("py-env");
    let wrapper = runs.0.path("agent.sh");
    std::fs::write(
        &wrapper,
        format!(
            "#!/bin/sh\n\
             [ \"$2\" = --run ] && [ \"$3\" = \"$RENDEZVOUS_RUN_ID\" ] && [ \"$4\" = --id ] \
             && [ \"$5\" = \"$RENDEZVOUS_ROBOT_ID\" ] || {{ echo \"bad: $* / $RENDEZVOUS_RUN_ID $RENDEZVOUS_ROBOT_ID\" >&2; exit 3; }}\n\
             exec {} \"$1\"\n",
            python().display()
        ),
    )
    .unwrap();
    let executable = std::os::unix::fs::PermissionsExt::from_mode(0o755);
    std::fs::set_permissions(&wrapper, executable).unwrap();
    let script = root().join("examples/python/go_to_goal.py");
    let agent = format!("{} {}", wrapper.display(), script.display());
    let args = ["--controller", "go-to-goal", "--duration", "5"];
    let py = python_run(&runs, "fig7-modified-swarm", "py-env", &agent, &args);
    let rust = in_process_digest(
        "fig7-modified-swarm",
        Overrides {
            controller: Some(ControllerKind::GoToGoal),
            duration: Some(5.0),
            ..Overrides::default()
        },
    );
    assert_eq!(py["trajectory_digest"], rust.as_str());
}

#[test]
fn a_python_agent_for_an_unknown_run_exits_2() {
    let runs = Runs::new("py-none");
    let out = Process::new(python())
        .arg(root().join("examples/python/go_to_goal.py"))
        .args(["--run", "py-nosuchrun", "--id", "0"])
        .env(RUNS_DIR_ENV, runs.dir())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no world server is running run py-nosuchrun"),
        "{err}"
    );
}

#[test]
fn a_bad_agent_command_is_refused_before_the_run() {
    let runs = Runs::new("py-bad");
    let (out, summary) = runs.run(
        "fig6-modified-single",
        &["--agent-cmd", "py-no-such-program --x"],
    );
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--agent-cmd: program \"py-no-such-program\" not found"),
        "{err}"
    );
    assert!(summary.is_none());
    let (out, _) = runs.run("fig6-modified-single", &["--agent-cmd", "  "]);
    assert_eq!(out.status.code(), Some(2), "an empty command is bad input");
    let agent = example("go_to_goal.py");
    let in_process = ["--agent-cmd", agent.as_str(), "--agents", "in-process"];
    let (out, summary) = runs.run("fig6-modified-single", &in_process);
    assert_eq!(
        out.status.code(),
        Some(2),
        "--agent-cmd needs process agents"
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("--agents in-process"));
    assert!(summary.is_none());
}

/// A realtime server that runs for ten minutes unless stopped, waiting for robot 0 to be
/// started by hand; returns once its `server.pid` exists.
fn waiting_server(runs: &Runs, run_id: &str) -> Reaped {
    let srv = Process::new(bin("world-server"))
        .arg("run")
        .arg(scenario_path("fig6-modified-single"))
        .args(["--mode", "realtime", "--duration", "600"])
        .args([
            "--no-record",
            "--quiet",
            "--spawn-skip",
            "0",
            "--join-timeout-s",
            "120",
            "--run-id",
            run_id,
        ])
        .env(RUNS_DIR_ENV, runs.dir())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let srv = Reaped(srv);
    let pid_file = runs.dir().join(run_id).join("server.pid");
    assert!(wait(30, || pid_file.exists()), "the server never started");
    srv
}

/// The Python modified-NSB agent for robot 0, started by hand, its stderr into `errors`.
fn hand_started_agent(runs: &Runs, run_id: &str, errors: &Path) -> Reaped {
    let agent = Process::new(python())
        .arg(root().join("examples/python/nsb.py"))
        .args(["--run", run_id, "--id", "0"])
        .env(RUNS_DIR_ENV, runs.dir())
        .stderr(std::fs::File::create(errors).unwrap())
        .spawn()
        .unwrap();
    let mut agent = Reaped(agent);
    // Let it join and drive a while.
    let ended_early = wait(3, || agent.exited());
    assert!(!ended_early, "the agent ended while its server was running");
    agent
}

#[test]
fn a_python_agent_leaves_when_its_server_is_killed() {
    let runs = Runs::new("py-gone");
    let mut srv = waiting_server(&runs, "py-gone");
    let errors = runs.0.path("agent.err");
    let mut agent = hand_started_agent(&runs, "py-gone", &errors);
    srv.0.kill().unwrap();
    srv.0.wait().unwrap();
    assert!(wait(30, || agent.exited()), "the agent outlived its server");
    assert_eq!(agent.0.wait().unwrap().code(), Some(1));
    assert!(
        std::fs::read_to_string(&errors)
            .unwrap()
            .contains("is gone")
    );
    let clean = Process::new(bin("world-server"))
        .arg("clean")
        .env(RUNS_DIR_ENV, runs.dir())
        .output()
        .unwrap();
    assert!(clean.status.success());
    runs.assert_clean("py-gone");
}

/// A child process that is stopped and reaped when the test ends, failed or not: SIGTERM
/// first, so that a server removes its run's files, SIGKILL after 5 s.
struct Reaped(std::process::Child);

impl Reaped {
    fn exited(&mut self) -> bool {
        self.0.try_wait().ok().flatten().is_some()
    }
}

impl Drop for Reaped {
    fn drop(&mut self) {
        if !self.exited() {
            rendezvous_tests::kill(self.0.id(), "TERM");
            if !wait(5, || self.exited()) {
                let _ = self.0.kill();
            }
        }
        let _ = self.0.wait();
    }
}

/// Polls `cond` every 10 ms for up to `seconds`; whether it held.
fn wait(seconds: u64, cond: impl FnMut() -> bool) -> bool {
    rendezvous_tests::wait_until(std::time::Duration::from_secs(seconds), cond)
}

#[test]
fn a_python_controller_that_raises_costs_only_its_robot() {
    let runs = Runs::new("py-raise");
    let script = runs.0.path("raises.py");
    std::fs::write(
        &script,
        format!(
            "import sys\nsys.path.insert(0, {:?})\n\
             from rendezvous_agent import Mode, run\n\
             def controller(sensing, config):\n\
             \x20   if config.robot_id == 1 and sensing.tick >= 50:\n\
             \x20       raise RuntimeError('py-raise: controller bug')\n\
             \x20   return 0.5, 0.0, Mode.GO_TO_GOAL\n\
             run(controller)\n",
            root().join("python").display().to_string()
        ),
    )
    .unwrap();
    let agent = format!("{} {}", python().display(), script.display());
    let mut args = vec!["--run-id", "py-raise", "--agent-cmd", &agent];
    args.extend(["--duration", "2", "--tick-timeout-ms", "300"]);
    let (out, summary) = runs.run("fig7-modified-swarm", &args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("py-raise: controller bug"));
    let summary = summary.expect("summary written");
    let down: Vec<u64> = (0..10)
        .map(|i| summary["per_robot"][i]["agent_down"].as_u64().unwrap())
        .collect();
    assert!(down[1] > 0, "robot 1's agent died: {down:?}");
    assert!(
        down.iter().enumerate().all(|(i, d)| i == 1 || *d == 0),
        "only robot 1 is down: {down:?}"
    );
    // It answered for 50 ticks first: a loss mid-run, not a failed run.
    assert!(
        summary["agents_failed"].is_null(),
        "{}",
        summary["agents_failed"]
    );
    runs.assert_clean("py-raise");
}

/// A Python agent script whose controller raises at its first tick for the robots `dying`
/// (all robots for `None`).
fn first_tick_raiser(runs: &Runs, dying: Option<u32>) -> String {
    let script = runs.0.path("first-tick.py");
    let cond = match dying {
        Some(k) => format!("config.robot_id == {k}"),
        None => "True".into(),
    };
    std::fs::write(
        &script,
        format!(
            "import sys\nsys.path.insert(0, {:?})\n\
             from rendezvous_agent import Mode, run\n\
             def controller(sensing, config):\n\
             \x20   if {cond}:\n\
             \x20       raise AttributeError('py-first: broken agent')\n\
             \x20   return 0.5, 0.0, Mode.GO_TO_GOAL\n\
             run(controller)\n",
            root().join("python").display().to_string()
        ),
    )
    .unwrap();
    format!("{} {}", python().display(), script.display())
}

/// `world-server run fig7 --agent-cmd AGENT` with the end table (not quiet): exit code,
/// table, summary.
fn run_with_table(runs: &Runs, run_id: &str, agent: &str) -> (Option<i32>, String, Value) {
    let summary = runs.0.path(&format!("{run_id}.json"));
    let out = Process::new(bin("world-server"))
        .arg("run")
        .arg(scenario_path("fig7-modified-swarm"))
        .args(["--no-record", "--summary"])
        .arg(&summary)
        .args(["--run-id", run_id, "--agent-cmd", agent])
        .args(["--duration", "2", "--tick-timeout-ms", "300"])
        .env(RUNS_DIR_ENV, runs.dir())
        .output()
        .expect("world-server starts");
    let text = std::fs::read_to_string(&summary).expect("summary written");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        serde_json::from_str(&text).unwrap(),
    )
}

#[test]
fn a_run_whose_agents_all_die_at_their_first_tick_exits_3() {
    let runs = Runs::new("py-alldie");
    let agent = first_tick_raiser(&runs, None);
    let (code, table, summary) = run_with_table(&runs, "py-alldie", &agent);
    assert_eq!(code, Some(3), "{table}");
    let failed = &summary["agents_failed"];
    assert_eq!(failed["all_down"], true, "{failed}");
    let early: Vec<u64> = failed["died_before_first_command"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(early, (0..10).collect::<Vec<u64>>());
    assert!(
        table.contains("AGENTS FAILED") && table.contains("all 10 agents were down"),
        "{table}"
    );
    runs.assert_clean("py-alldie");
}

#[test]
fn one_agent_dead_before_its_first_command_fails_the_run() {
    let runs = Runs::new("py-onedie");
    let agent = first_tick_raiser(&runs, Some(4));
    let (code, table, summary) = run_with_table(&runs, "py-onedie", &agent);
    assert_eq!(code, Some(3), "{table}");
    let failed = &summary["agents_failed"];
    assert_eq!(failed["all_down"], false, "{failed}");
    assert_eq!(failed["died_before_first_command"], json!([4]), "{failed}");
    assert!(
        table.contains("1 died before their first valid command (robot 4)"),
        "{table}"
    );
    runs.assert_clean("py-onedie");
}

#[test]
fn a_python_agent_stops_on_sigterm_while_its_server_ticks() {
    let runs = Runs::new("py-term");
    let mut srv = waiting_server(&runs, "py-term");
    let mut agent = hand_started_agent(&runs, "py-term", &runs.0.path("agent.err"));
    // The server feeds it sensing at 100 Hz, so no wait times out: the stop flag must still
    // be seen.
    rendezvous_tests::kill(agent.0.id(), "TERM");
    assert!(
        wait(30, || agent.exited()),
        "SIGTERM did not stop the agent"
    );
    let code = agent.0.wait().unwrap().code();
    assert_eq!(code, Some(0), "SIGTERM is a clean stop");
    rendezvous_tests::kill(srv.0.id(), "TERM");
    assert_eq!(srv.0.wait().unwrap().code(), Some(143));
    runs.assert_clean("py-term");
}

/// A mixed run: robot 0 is a Python agent started by hand (`--spawn-skip 0`), robots 1-9
/// the server's robot-agents. The summary and the end table say which robot ran what.
#[test]
fn a_mixed_run_says_which_robot_ran_what() {
    let runs = Runs::new("py-mixed");
    let summary = runs.0.path("mixed.json");
    let mut srv = Process::new(bin("world-server"));
    srv.arg("run")
        .arg(scenario_path("fig7-modified-swarm"))
        .args(["--duration", "3", "--no-record", "--spawn-skip", "0"])
        // A Python interpreter starting on a loaded 2-core CI machine took more than the
        // default 10.5 s for ten agents once; the test is about the names, not the wait.
        .args(["--join-timeout-s", "120"])
        .args(["--run-id", "py-mixed", "--summary"])
        .arg(&summary)
        .env(RUNS_DIR_ENV, runs.dir())
        .stdout(std::process::Stdio::piped());
    let srv = srv.spawn().unwrap();
    let pid_file = runs.dir().join("py-mixed").join("server.pid");
    assert!(wait(30, || pid_file.exists()), "the server never started");
    let agent = root().join("examples/python/nsb.py");
    let mut py = Reaped(
        Process::new(python())
            .arg(&agent)
            .args(["--run", "py-mixed", "--id", "0"])
            .env(RUNS_DIR_ENV, runs.dir())
            .spawn()
            .unwrap(),
    );
    let out = srv.wait_with_output().unwrap();
    let table = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "{table}");
    assert!(wait(10, || py.exited()), "the Python agent did not leave");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_python_named_itself(&v, &agent.display().to_string(), 0..1);
    let rust = v["reported_controllers"]
        .as_array()
        .unwrap()
        .iter()
        .find(|g| g["version"] == "robot-agent 0.1.0")
        .expect("the robot-agents named themselves");
    assert_eq!(rust["controller"], "modified-nsb");
    assert_eq!(rust["robots"], json!((1..10).collect::<Vec<u32>>()));
    assert_eq!(v["unreported_robots"], json!([]));
    let said = table
        .lines()
        .find(|l| l.trim_start().starts_with("agents said"))
        .unwrap_or_else(|| panic!("no `agents said` row:\n{table}"));
    assert!(
        said.contains("nsb.py:Agent (rendezvous_agent 0.1.0"),
        "{said}"
    );
    assert!(said.contains("): robot 0;"), "{said}");
    assert!(
        said.contains("modified-nsb (robot-agent 0.1.0): robots 1-9"),
        "{said}"
    );
    runs.assert_clean("py-mixed");
}
