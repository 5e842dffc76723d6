//! Recordings play in the real app: fresh process-mode recordings of a paper scenario and of a
//! 64-robot run, opened in the Lichtblick 1.10.8 web build (the open-source Foxglove fork;
//! both read MCAP with `@mcap/core`) in headless Chromium, with the per-run layout imported
//! through the Layouts sidebar, at a time where the robots move. And a file in the layout the
//! recorder wrote before (a first chunk without messages) is rejected by the app, so the
//! check is known to bite.
//!
//! Needs the vendored bundle `<repo>/../shared/vendor/lichtblick-web-1.10.8.tar.gz` (or
//! `RDV_LICHTBLICK_BUNDLE`), Debian's `chromium` and npm; without them the test says what is
//! missing and passes, except in CI (`CI=true`), where it fails.

mod common;

use rendezvous_tests::lichtblick::{app_or_skip, assert_plays, open_in_app, target_dir};
use rendezvous_tests::{Scratch, bin, scenario_path};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Records `scenario` with agent processes into `dir/name.mcap` (and its layout beside it).
fn record(dir: &Scratch, scenario: &Path, name: &str, duration: &str) -> PathBuf {
    let mcap = dir.path(&format!("{name}.mcap"));
    let out = Command::new(bin("world-server"))
        .arg("run")
        .arg(scenario)
        .args(["--duration", duration, "--quiet", "--record"])
        .arg(&mcap)
        .env(shared_types::services::RUNS_DIR_ENV, dir.path("runs"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        recorder::layout::path_beside(&mcap).is_file(),
        "layout beside {name}"
    );
    mcap
}

fn job(name: &str, mcap: &Path, layout: &Path, at_s: u32, wait_s: u32) -> Value {
    json!({
        "name": name,
        "mcap": mcap,
        "layout": layout,
        "time": format!("2000-01-01T00:00:{at_s:02}Z"),
        "shot": target_dir().join("lichtblick").join(format!("{name}.png")),
        "wait_s": wait_s,
    })
}

#[test]
fn recordings_play_in_lichtblick_and_the_old_layout_is_rejected() {
    let Some(app) = app_or_skip("the real-app test") else {
        return;
    };
    let dir = Scratch::new("lichtblick");
    let paper = record(&dir, &scenario_path("sec7-comparison"), "sec7", "16");
    let grid = dir.path("grid-64.toml");
    std::fs::write(&grid, grid_scenario(8)).unwrap();
    let big = record(&dir, &grid, "grid-64", "6");
    let old = dir.path("old-layout.mcap");
    common::write_with_messageless_first_chunk(&paper, &old);
    let layout = |m: &Path| recorder::layout::path_beside(m);
    let reports = open_in_app(
        &app,
        vec![
            job("sec7-comparison", &paper, &layout(&paper), 12, 45),
            job("grid-64", &big, &layout(&big), 4, 45),
            job("old-layout", &old, &layout(&paper), 12, 8),
        ],
        &dir,
    );
    // Kept beside the screenshots, for people to open by hand.
    for f in [&paper, &big, &old] {
        let keep = target_dir().join("lichtblick").join(f.file_name().unwrap());
        std::fs::copy(f, keep).unwrap();
    }
    assert_plays(&reports[0]);
    assert_plays(&reports[1]);
    let rejected = reports[2]["problems"].as_str().unwrap_or_default();
    eprintln!("old-layout: Problems tab {rejected:?}");
    assert!(
        rejected.contains("Chunks without message indexes"),
        "the app accepted a file with a message-less first chunk: {rejected:?}"
    );
}

/// A scenario of `side` x `side` robots on a grid, spaced 4 apart, heading for the far corner
/// of a 120 x 120 world past one circle.
pub fn grid_scenario(side: usize) -> String {
    let positions: Vec<String> = (0..side * side)
        .map(|k| format!("[{}.0, {}.0]", 8 + 4 * (k % side), 8 + 4 * (k / side)))
        .collect();
    format!(
        r#"name = "grid-{n}"
description = "{n} robots on a grid (recording tests)"

[world]
bounds = [[0.0, 0.0], [120.0, 120.0]]
duration = 10.0

[robots]
radius = 0.5
safe_distance = 2.0
sensing_range = 4.0
max_speed = 3.0
positions = [{}]

[rendezvous]
point = [100.0, 100.0]
reach_radius = 14.0

[controller]
kind = "modified-nsb"

[[obstacles]]
kind = "circle"
center = [62.0, 62.0]
radius = 6.0
"#,
        positions.join(", "),
        n = side * side
    )
}
