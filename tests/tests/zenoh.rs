//! Agents over Zenoh (`--transport zenoh`): the same trajectories as in-process and over
//! iceoryx2, on loopback and across a real network stack (two network namespaces joined by a
//! veth pair, agents in one, the server in the other, nothing but TCP between them); an
//! agent killed there and started again is counted down, then up.

use rendezvous_lab::netns::{NetnsPair, SERVER_IP};
use rendezvous_tests::{Procs, Scratch, bin, scenario_path};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

/// A server's runs folder of its own, so parallel tests never meet.
struct Runs(Scratch);

impl Runs {
    fn new(tag: &str) -> Self {
        Self(Scratch::new(tag))
    }
    fn dir(&self) -> PathBuf {
        self.0.path("runs")
    }
    fn out(&self, name: &str) -> PathBuf {
        self.0.path(name)
    }
    fn server(&self, prefix: &[&str], args: &[&str]) -> Command {
        let (program, pre) = match prefix.split_first() {
            Some((p, rest)) => (PathBuf::from(p), rest.to_vec()),
            None => (bin("world-server"), Vec::new()),
        };
        let mut c = Command::new(program);
        if !prefix.is_empty() {
            c.args(pre).arg(bin("world-server"));
        }
        c.args(args)
            .env(shared_types::services::RUNS_DIR_ENV, self.dir());
        c
    }
    /// Nothing of the run is left in its runs folder.
    fn assert_clean(&self) {
        let left: Vec<PathBuf> = std::fs::read_dir(self.dir())
            .map(|d| d.flatten().map(|e| e.path()).collect())
            .unwrap_or_default();
        assert!(left.is_empty(), "run folders left: {left:?}");
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn summary(p: &Path) -> Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).expect("summary is JSON")
}

fn check(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what}: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `world-server run NAME --duration D --no-record --quiet` plus `extra`; the summary.
fn run(runs: &Runs, name: &str, duration: &str, extra: &[&str], tag: &str) -> Value {
    let out = runs.out(&format!("{tag}.json"));
    let sc = scenario_path(name);
    let mut args = vec![
        "run",
        s(&sc),
        "--duration",
        duration,
        "--no-record",
        "--quiet",
        "--summary",
        s(&out),
    ];
    args.extend_from_slice(extra);
    let o = runs
        .server(&[], &args)
        .output()
        .expect("world-server starts");
    check(&o, &format!("{name} {extra:?}"));
    summary(&out)
}

#[test]
fn lockstep_over_zenoh_gives_the_digest_of_in_process_and_iceoryx2() {
    let runs = Runs::new("zen-loop");
    for (k, name) in ["fig4-nsb-single", "fig6-modified-single", "sec7-comparison"]
        .into_iter()
        .enumerate()
    {
        let id = format!("zl{}-{k}", std::process::id());
        let inproc = run(&runs, name, "20", &["--agents", "in-process"], "inproc");
        let iox = run(&runs, name, "20", &[], "iox");
        let zen = run(
            &runs,
            name,
            "20",
            &["--transport", "zenoh", "--run-id", &id],
            "zen",
        );
        let d = &inproc["trajectory_digest"];
        assert!(d.is_string(), "{inproc}");
        assert_eq!(&iox["trajectory_digest"], d, "{name}: iceoryx2");
        assert_eq!(&zen["trajectory_digest"], d, "{name}: zenoh");
        assert_eq!(zen["missed_commands"], 0, "{name}");
        assert_eq!(zen["agents"], "process");
    }
    runs.assert_clean();
}

#[test]
fn zenoh_flags_are_checked_before_a_run() {
    let runs = Runs::new("zen-flags");
    let sc = scenario_path("fig4-nsb-single");
    for (args, says) in [
        (
            vec!["--agents", "external"],
            "--agents external needs --transport zenoh",
        ),
        (
            vec!["--transport", "zenoh", "--agents", "external"],
            "--agents external needs --listen",
        ),
        (
            vec!["--transport", "zenoh", "--listen", "udp/1.2.3.4:5"],
            "--listen must be a TCP or TLS endpoint",
        ),
        (
            vec!["--transport", "zenoh", "--agents", "in-process"],
            "cannot go with --agents in-process",
        ),
        (
            vec![
                "--transport",
                "zenoh",
                "--agents",
                "external",
                "--listen",
                "tcp/0.0.0.0:7447",
            ],
            "refusing to listen on tcp/0.0.0.0:7447: a tcp/ endpoint without authentication",
        ),
        (
            vec!["--transport", "zenoh", "--listen", "tcp/10.77.0.1:7447"],
            "pass --insecure",
        ),
        (
            vec![
                "--transport",
                "zenoh",
                "--agents",
                "external",
                "--listen",
                "tcp/127.0.0.1:7447",
                "--spawn-skip",
                "1",
            ],
            "--spawn-skip starts agents; with --agents external",
        ),
        (
            vec![
                "--transport",
                "zenoh",
                "--agents",
                "external",
                "--listen",
                "tcp/127.0.0.1:7447",
                "--agent-cmd",
                "true",
            ],
            "--agent-cmd starts agents; with --agents external",
        ),
    ] {
        let mut all = vec!["run", s(&sc), "--no-record", "--quiet"];
        all.extend_from_slice(&args);
        let o = runs.server(&[], &all).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}

#[test]
fn an_external_agent_that_never_comes_is_named() {
    let runs = Runs::new("zen-absent");
    let sc = scenario_path("fig4-nsb-single");
    let port = free_port();
    let listen = format!("tcp/127.0.0.1:{port}");
    let id = format!("za{}", std::process::id());
    let o = runs
        .server(
            &[],
            &[
                "run",
                s(&sc),
                "--no-record",
                "--quiet",
                "--transport",
                "zenoh",
                "--agents",
                "external",
                "--listen",
                &listen,
                "--run-id",
                &id,
                "--join-timeout-s",
                "1",
            ],
        )
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("robots 0 had no agent join"), "{err}");
    runs.assert_clean();
}

fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

/// The pair of namespaces of `rendezvous_lab::netns` (removed on drop, even when the
/// test fails), or a failure that says what is missing.
fn netns_pair() -> NetnsPair {
    NetnsPair::create().unwrap_or_else(|e| {
        panic!("this test needs network namespaces (`ip netns`, as root) and they are unavailable here: {e}")
    })
}

/// `robot-agent --connect ... --id K` inside namespace `ns`.
fn agent(net: &NetnsPair, endpoint: &str, run: &str, k: usize) -> Child {
    let ex = NetnsPair::exec(&net.agents);
    Command::new(&ex[0])
        .args(&ex[1..])
        .arg(bin("robot-agent"))
        .args(["--connect", endpoint, "--run", run, "--id", &k.to_string()])
        .args(["--join-timeout", "60"])
        .stdin(Stdio::null())
        .spawn()
        .expect("robot-agent starts")
}

/// A server in namespace `a` waiting for `n` external agents of namespace `b`.
fn server_in_a(
    runs: &Runs,
    net: &NetnsPair,
    name: &str,
    run_id: &str,
    extra: &[&str],
) -> (Child, PathBuf, String) {
    let port = 7447 + (std::process::id() % 1000) as u16;
    let listen = format!("tcp/{SERVER_IP}:{port}");
    let out = runs.out(&format!("{run_id}.json"));
    let sc = scenario_path(name);
    let ex = NetnsPair::exec(&net.server);
    let pre: Vec<&str> = ex.iter().map(String::as_str).collect();
    let mut args = vec![
        "run",
        s(&sc),
        "--no-record",
        "--quiet",
        "--transport",
        "zenoh",
        "--agents",
        "external",
        "--listen",
        &listen,
        // The namespaces' private veth pair; the refusal without it is tested below.
        "--insecure",
        "--run-id",
        run_id,
        "--join-timeout-s",
        "60",
        "--summary",
        s(&out),
    ];
    args.extend_from_slice(extra);
    let child = runs
        .server(&pre, &args)
        .stdin(Stdio::null())
        .spawn()
        .expect("world-server starts");
    (child, out, listen)
}

#[test]
fn across_a_veth_pair_agents_give_the_same_digest_and_rejoin() {
    let net = netns_pair();
    let runs = Runs::new("zen-netns");
    let pid = std::process::id();

    // 1. Lockstep across the pair: the in-process digest.
    let name = "fig6-modified-single";
    let inproc = run(&runs, name, "20", &["--agents", "in-process"], "inproc");
    let run1 = format!("zn{pid}-1");
    let mut procs = Procs::default();
    let (server, out, listen) = server_in_a(&runs, &net, name, &run1, &["--duration", "20"]);
    procs.0.push(server);
    let endpoint = listen.clone();
    procs.0.push(agent(&net, &endpoint, &run1, 0));
    let status = procs.0[0].wait().unwrap();
    assert!(status.success(), "server across the pair: {status}");
    let sm = summary(&out);
    assert_eq!(sm["trajectory_digest"], inproc["trajectory_digest"]);
    assert_eq!(sm["agents"], "external");
    assert_eq!(sm["missed_commands"], 0);
    drop(procs);

    // 2. Ten agents, robot 3's killed mid-run and started again: down once, up once.
    let run2 = format!("zn{pid}-2");
    let mut procs = Procs::default();
    let extra = ["--duration", "200", "--tick-timeout-ms", "300"];
    let (server, out, listen) = server_in_a(&runs, &net, "sec7-comparison", &run2, &extra);
    procs.0.push(server);
    for k in 0..10 {
        procs.0.push(agent(&net, &listen, &run2, k));
    }
    // The run is under way once some ticks passed; robot 3's agent is procs[4].
    std::thread::sleep(Duration::from_millis(1500));
    let victim = &mut procs.0[4];
    victim.kill().unwrap();
    victim.wait().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    procs.0.push(agent(&net, &listen, &run2, 3));
    let status = procs.0[0].wait().unwrap();
    assert!(status.success(), "server: {status}");
    let r3 = &summary(&out)["per_robot"][3];
    assert_eq!(r3["agent_down"], 1, "{r3}");
    assert_eq!(r3["agent_restarts"], 1, "{r3}");
    assert!(r3["missed_commands"].as_u64().unwrap() > 0, "{r3}");
    drop(procs);
    runs.assert_clean();
}

#[test]
fn realtime_over_zenoh_reports_staleness() {
    let runs = Runs::new("zen-rt");
    let id = format!("zr{}", std::process::id());
    let sm = run(
        &runs,
        "fig6-modified-single",
        "2",
        &[
            "--transport",
            "zenoh",
            "--mode",
            "realtime",
            "--run-id",
            &id,
        ],
        "rt",
    );
    assert_eq!(sm["mode"], "realtime");
    let samples = sm["staleness"]["samples"].as_u64().unwrap_or(0);
    assert!(samples > 0, "no staleness samples: {}", sm["staleness"]);
    runs.assert_clean();
}
