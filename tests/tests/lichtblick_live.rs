//! The live view in the real app: Lichtblick 1.10.8 (web build, headless Chromium) opens
//! `?ds=foxglove-websocket&ds.url=ws://127.0.0.1:PORT` of a realtime `world-server run
//! --live`, with the shipped `foxglove/layout.json` imported, and shows the robots in their
//! mode colours with "No problems found" in its Problems tab.
//!
//! Needs what tests/tests/lichtblick.rs needs (the vendored bundle, chromium, npm); without
//! them the test says what is missing and passes, except in CI (`CI=true`), where it fails.

use rendezvous_tests::lichtblick::{app_or_skip, assert_plays, open_in_app, target_dir};
use rendezvous_tests::{LiveRun, Scratch, kill, root, scenario_path};
use serde_json::{Value, json};
use std::ffi::OsStr;

#[test]
fn the_live_view_plays_in_lichtblick() {
    let Some(app) = app_or_skip("the live real-app test") else {
        return;
    };
    let dir = Scratch::new("lichtblick-live");
    let sum = dir.path("summary.json");
    let scenario = scenario_path("sec7-comparison");
    // Long enough for the app to load and look; stopped with SIGINT once it has looked.
    let mut args: Vec<&OsStr> = vec![scenario.as_os_str()];
    for a in [
        "--agents",
        "process",
        "--mode",
        "realtime",
        "--duration",
        "600",
    ] {
        args.push(OsStr::new(a));
    }
    for a in ["--quiet", "--no-record", "--summary"] {
        args.push(OsStr::new(a));
    }
    args.push(sum.as_os_str());
    let run = LiveRun::start(&args, &dir.path("runs"));
    let job = json!({
        "name": "live-sec7",
        "ws": run.url,
        "layout": root().join("foxglove/layout.json"),
        "shot": target_dir().join("lichtblick").join("live-sec7.png"),
        "wait_s": 60,
    });
    let reports = open_in_app(&app, vec![job], &dir);
    kill(run.child.id(), "INT");
    let (status, stderr) = run.wait();
    assert_eq!(status.code(), Some(130), "the run: {stderr}");
    assert_plays(&reports[0]);
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&sum).unwrap()).unwrap();
    assert!(s["live"]["clients"].as_u64().unwrap() >= 1, "{}", s["live"]);
    eprintln!("live view in Lichtblick: live {}", s["live"]);
}
