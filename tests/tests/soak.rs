//! The soak's short version, as CI runs it: `world-server soak --duration 60 --agents 32`,
//! every check passed (leaks and losses; realtime misses on a loaded machine are no check),
//! and a soak that could not check what it claims refused before it starts.

use rendezvous_tests::{Scratch, assert_nothing_left, output, read_json, stderr, stdout, tool};
use shared_types::services::RUNS_DIR_ENV;

const CHECKS: [&str; 12] = [
    "the run went on to its end",
    "server RSS flat",
    "recorder RSS flat",
    "server open files flat",
    "recorder open files flat",
    "/dev/shm bytes flat",
    "every agent kill in the summary",
    "every killed agent restarted",
    "the bursts dropped at their rate",
    "the recorder's death reported",
    "the partial recording salvaged, <= 1 s lost",
    "nothing left in /dev/shm, the run root or the process table",
];

#[test]
fn a_one_minute_soak_of_32_agents_passes_every_check() {
    let dir = Scratch::new("soak");
    let (out_dir, runs) = (dir.path("out"), dir.path("runs"));
    let out = output(
        tool("world-server")
            .args(["soak", "--duration", "60", "--agents", "32", "--out"])
            .arg(&out_dir)
            .env(RUNS_DIR_ENV, &runs),
    );
    let (so, se) = (stdout(&out), stderr(&out));
    let report = read_json(&out_dir.join("soak.json"));
    assert_eq!(out.status.code(), Some(0), "{so}\n{se}");
    assert_eq!(report["format"], "rendezvous-soak/1");
    let checks = report["checks"].as_array().unwrap();
    let names: Vec<&str> = checks.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(names, CHECKS, "the checks, in order");
    for c in checks {
        assert_eq!(c["ok"], true, "{c}");
        assert!(
            so.contains(&format!("PASS  {}", c["name"].as_str().unwrap())),
            "{so}"
        );
    }
    let f = &report["figures"];
    // One kill every 5 s from 5 s, none in the last 5 s: 5, 10, ... 55.
    assert_eq!(report["kills"].as_array().unwrap().len(), 11, "{report}");
    assert_eq!(f["agent_down"], 11);
    assert_eq!(f["agent_restarts"], 11);
    assert_eq!(f["ticks"], 6000);
    // One burst, 30 s to 40 s at 50%: about 32 x 1000 x 0.5 commands.
    assert_eq!(f["burst_expected"], 16000.0);
    let killed = report["recorder_killed_at"].as_f64().unwrap();
    assert!((45.0..50.0).contains(&killed), "3/4 of the run: {killed}");
    let last = f["salvaged"]["last_message_s"].as_f64().unwrap();
    assert!(
        last > 40.0,
        "the salvaged file reaches the recorder's death: {last}"
    );
    assert!(out_dir.join("salvaged.mcap").is_file());
    assert!(
        so.contains("scheduling: SCHED_FIFO"),
        "the table says what became of it: {so}"
    );
    assert!(se.contains("soak "), "a progress line: {se}");
    let run_id = report["run_id"].as_str().unwrap();
    assert_nothing_left(&runs, &[run_id]);
}

#[test]
fn a_soak_too_short_to_check_is_refused_naming_the_flag() {
    let dir = Scratch::new("soak-bad");
    for (args, flag) in [
        (&["--duration", "5"][..], "--duration"),
        (&["--kill-every", "0.1"][..], "--kill-every"),
        (&["--burst-drop", "2"][..], "drop"),
        (&["--burst-for", "90"][..], "every_s"),
    ] {
        let out = output(
            tool("world-server")
                .arg("soak")
                .args(args)
                .arg("--out")
                .arg(dir.path("out")),
        );
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(flag), "{args:?}: {}", stderr(&out));
    }
    assert!(!dir.path("out").join("soak.json").exists(), "nothing ran");
}
