//! `run --live --live-hold`: after the run the live view keeps serving the run's final state.
//! A viewer that connects only after the run ended gets every topic's last message (the
//! robots where the run left them); Ctrl-C ends the hold with the run's own exit code (0),
//! and nothing of the run is left behind.

use rendezvous_tests::{
    LiveRun, Scratch, assert_nothing_left, kill, read_json, scenario_path, wait_until, ws_client,
    ws_client_report,
};
use std::ffi::OsStr;
use std::time::{Duration, Instant};

#[test]
fn a_viewer_that_comes_after_the_run_gets_its_final_state() {
    let dir = Scratch::new("live-hold");
    let sum = dir.path("summary.json");
    let run_id = format!("lh{}", std::process::id());
    let scenario = scenario_path("sec7-comparison");
    let args: Vec<&OsStr> = [
        scenario.as_os_str(),
        OsStr::new("--duration"),
        OsStr::new("2"),
        OsStr::new("--no-record"),
        OsStr::new("--quiet"),
        OsStr::new("--run-id"),
        OsStr::new(&run_id),
        OsStr::new("--live-hold"),
        OsStr::new("120"),
        OsStr::new("--summary"),
        sum.as_os_str(),
    ]
    .to_vec();
    rendezvous_tests::ws_client_dir();
    let run = LiveRun::start(&args, &dir.path("runs"));
    // The summary is written when the run ends, before the hold.
    let written = || {
        std::fs::read_to_string(&sum)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some()
    };
    assert!(
        wait_until(Duration::from_secs(60), written),
        "the run never ended"
    );
    let s = read_json(&sum);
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
    let end = ticks as f64 * 0.01;
    assert!(
        (end - last).abs() <= 0.0101,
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
