//! `run --live --live-hold`: after the run the live view keeps serving the run's final state.
//! A viewer that connects only after the run ended gets every snapshot topic's last message
//! (the robots where the run left them); Ctrl-C ends the hold with the run's own exit code
//! (0 for a finished run, 130 for one stopped by Ctrl-C, which is held too), a hold of
//! SECONDS ends by itself, and nothing of the run is left behind.

use rendezvous_tests::{
    LiveRun, Scratch, assert_nothing_left, kill, os, scenario_path, wait_until, ws_client,
    ws_client_report,
};
use std::time::{Duration, Instant};

#[test]
fn a_viewer_that_comes_after_the_run_gets_its_final_state() {
    let dir = Scratch::new("live-hold");
    let sum = dir.path("summary.json");
    let run_id = format!("lh{}", std::process::id());
    let scenario = scenario_path("sec7-comparison");
    let mut args = vec![scenario.as_os_str()];
    args.extend(os(&[
        "--duration",
        "2",
        "--no-record",
        "--quiet",
        "--run-id",
        &run_id,
    ]));
    args.extend(os(&["--live-hold", "120", "--summary"]));
    args.push(sum.as_os_str());
    rendezvous_tests::ws_client_dir();
    let run = LiveRun::start(&args, &dir.path("runs"));
    // The summary is written when the run ends, before the hold.
    let s = summary_when_written(&sum);
    assert_eq!(s["live"]["clients"], 0, "no viewer during the run");
    let ticks = s["ticks"].as_u64().unwrap();

    let late = ws_client_report(ws_client(&run.url, "final", 30));
    assert_eq!(late["closed_by"], "client", "not every topic came: {late}");
    let tf: Vec<_> = late["tf_children"].as_array().unwrap().to_vec();
    assert_eq!(tf.len(), 10, "{late}");
    assert_eq!(late["state_robots"], 10, "{late}");
    assert!(late["world_static"]["entities"].as_u64().unwrap() > 0);
    // The final state: the last frame's time, not an earlier one.
    let last = late["last_tf_sim_s"].as_f64().unwrap();
    let dt = s["dt"].as_f64().unwrap();
    let end = ticks as f64 * dt;
    assert!(
        (end - last).abs() <= dt * 1.01,
        "last /tf at {last} s, run ended at {end} s"
    );

    let pid = run.child.id();
    let asked = Instant::now();
    kill(pid, "INT");
    let (status, stderr) = run.wait();
    assert!(
        status.success(),
        "Ctrl-C ends the hold, exit 0: {status} {stderr}"
    );
    assert!(
        asked.elapsed() < Duration::from_secs(10),
        "the hold took long to end"
    );
    assert_nothing_left(&dir.path("runs"), &[&run_id]);
}

#[test]
fn live_hold_needs_live_and_a_positive_time() {
    let sc = scenario_path("fig6-modified-single");
    let cases: [(&[&str], &str); 3] = [
        (&["--live-hold", "5"], "--live"),
        (
            &["--live", "127.0.0.1:0", "--live-hold", "-1"],
            "--live-hold",
        ),
        (&["--live", "127.0.0.1:0", "--live-hold", "0"], "positive"),
    ];
    for (flags, says) in cases {
        let o = std::process::Command::new(rendezvous_tests::bin("world-server"))
            .arg("run")
            .arg(&sc)
            .args(["--agents", "in-process", "--no-record"])
            .args(flags)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flags:?}: {err}");
        assert!(err.contains(says), "{flags:?}: {err}");
    }
}

/// Waits (up to a minute) until `sum` holds a whole summary, and returns it.
fn summary_when_written(sum: &std::path::Path) -> serde_json::Value {
    let written = || {
        std::fs::read_to_string(sum)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
    };
    assert!(
        wait_until(Duration::from_secs(60), || written().is_some()),
        "the run never ended"
    );
    written().unwrap()
}

#[test]
fn a_run_stopped_by_ctrl_c_is_held_until_the_next_one() {
    let dir = Scratch::new("live-hold-int");
    let sum = dir.path("summary.json");
    let scenario = scenario_path("sec7-comparison");
    let mut args = vec![scenario.as_os_str()];
    args.extend(os(&[
        "--agents",
        "in-process",
        "--mode",
        "realtime",
        "--no-record",
    ]));
    args.extend(os(&["--quiet", "--live-hold", "--summary"]));
    args.push(sum.as_os_str());
    rendezvous_tests::ws_client_dir();
    let run = LiveRun::start(&args, &dir.path("runs"));
    std::thread::sleep(Duration::from_millis(1500));
    let pid = run.child.id();
    kill(pid, "INT");
    let s = summary_when_written(&sum);
    assert_eq!(s["interrupted"], true);
    let late = ws_client_report(ws_client(&run.url, "final", 30));
    assert_eq!(
        late["closed_by"], "client",
        "a stopped run is held too: {late}"
    );
    let (end, dt) = (s["sim_time"].as_f64().unwrap(), s["dt"].as_f64().unwrap());
    let last = late["last_tf_sim_s"].as_f64().unwrap();
    assert!(
        (end - last).abs() <= dt * 1.01,
        "last /tf {last} s, stopped at {end} s"
    );
    kill(pid, "INT");
    let (status, stderr) = run.wait();
    assert_eq!(
        status.code(),
        Some(130),
        "the run's own exit code: {stderr}"
    );
}

#[test]
fn a_hold_of_seconds_ends_by_itself() {
    let dir = Scratch::new("live-hold-secs");
    let scenario = scenario_path("fig6-modified-single");
    let mut args = vec![scenario.as_os_str()];
    args.extend(os(&[
        "--agents",
        "in-process",
        "--no-record",
        "--live-hold",
        "1",
    ]));
    let started = Instant::now();
    let run = LiveRun::start(&args, &dir.path("runs"));
    let (status, stderr) = run.wait();
    assert!(status.success(), "{stderr}");
    assert!(
        started.elapsed() >= Duration::from_secs(1),
        "it held for its second"
    );
    assert!(stderr.contains("still serving its final state"), "{stderr}");
    assert!(stderr.contains("live view closed"), "{stderr}");
}
