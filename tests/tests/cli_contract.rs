//! `world-server run` as `docs/run-contract.md` specifies it: flags, exit codes and
//! the summary JSON field for field.

use rendezvous_tests::{
    Scratch, read_json, run_summary, scenario_file, scenario_path, stderr, succeed, tool,
    world_server,
};
use serde_json::Value;
use std::process::Command;

#[test]
fn comparison_summary_matches_the_contract() {
    let dir = Scratch::new("contract");
    let s = run_summary(&dir, "sec7-comparison", &["--agents", "in-process"]);
    let text = s.to_string();
    assert!(!text.contains("NaN") && !text.contains("Infinity"));

    assert_eq!(s["format"], "rendezvous-run-summary/1");
    assert_eq!(s["scenario"], "sec7-comparison");
    assert_eq!(s["controller"], "modified-nsb");
    assert_eq!(s["agents"], "in-process");
    assert_eq!(s["mode"], "lockstep");
    assert_eq!(s["robots"], 10);
    assert_eq!(s["ticks"], 30_000);
    assert!((s["sim_time"].as_f64().unwrap() - 300.0).abs() < 1e-9);
    assert!(s["wall_time_s"].as_f64().unwrap() > 0.0);
    assert!(s["reached"].is_u64());
    assert_eq!(s["all_reached"], s["reached"].as_u64() == Some(10));
    assert!(s["time_to_consensus"].is_f64() || s["time_to_consensus"].is_null());
    assert!(s["min_obstacle_distance"].is_f64());
    assert!(s["min_robot_distance"].is_f64());
    assert!(s["collisions"]["robot_obstacle"].is_u64());
    assert!(s["collisions"]["robot_robot"].is_u64());
    assert!(s["trajectory_digest"].as_str().unwrap().len() > 8);
    for k in ["p50", "p99", "max"] {
        assert!(s["tick_latency_us"][k].is_number(), "tick_latency_us.{k}");
    }
    let robots = s["per_robot"].as_array().unwrap();
    assert_eq!(robots.len(), 10);
    for (i, r) in robots.iter().enumerate() {
        assert_eq!(r["id"], i as u64);
        for k in ["start", "final"] {
            let p = r[k].as_array().unwrap();
            assert_eq!(p.len(), 2);
            assert!(p.iter().all(Value::is_f64));
        }
        assert!(r["distance_to_goal"].is_f64());
        assert!(r["reached"].is_boolean());
        assert!(r["path_length"].as_f64().unwrap() > 0.0);
        let modes = r["mode_ticks"].as_object().unwrap();
        for m in [
            "go-to-goal",
            "follow-wall",
            "follow-wall-avoid-robot",
            "avoid-robot",
        ] {
            assert!(modes[m].is_u64(), "mode {m}");
        }
        let total: u64 = modes.values().map(|v| v.as_u64().unwrap()).sum();
        assert_eq!(total, 30_000, "every tick is in exactly one mode");
        assert_eq!(r["missed_commands"], 0);
    }
    // Start positions are the paper's.
    assert_eq!(robots[0]["start"], serde_json::json!([6.0, 34.0]));
}

#[test]
fn overrides_apply() {
    let dir = Scratch::new("overrides");
    let s = run_summary(
        &dir,
        "sec7-comparison",
        &[
            "--agents",
            "in-process",
            "--controller",
            "nsb",
            "--duration",
            "2.5",
            "--seed",
            "5",
        ],
    );
    assert_eq!(s["controller"], "nsb");
    assert_eq!(s["ticks"], 250);
    assert_eq!(s["seed"], 5);
}

#[test]
fn table_and_progress_are_shown_unless_quiet() {
    let sc = scenario_file("fig4-nsb-single");
    let run = |extra: &[&str]| {
        succeed(
            tool("world-server")
                .args(["run", &sc, "--agents", "in-process", "--no-record"])
                .args(["--duration", "1"])
                .args(extra),
        )
    };
    let out = run(&[]);
    let table = String::from_utf8_lossy(&out.stdout);
    for row in [
        "robots reached",
        "time to consensus",
        "collisions",
        "min distance",
        "tick latency",
    ] {
        assert!(table.contains(row), "table lacks {row}:\n{table}");
    }
    assert!(run(&["--quiet"]).stdout.is_empty());
}

#[test]
fn bad_scenario_exits_2_with_file_line_and_field() {
    let dir = Scratch::new("bad");
    let bad = dir.path("bad.toml");
    let text = std::fs::read_to_string(scenario_path("fig4-nsb-single"))
        .unwrap()
        .replace("max_speed = 3.0", "max_speed = -3.0");
    std::fs::write(&bad, text).unwrap();
    let out = world_server(&[
        "run",
        bad.to_str().unwrap(),
        "--agents",
        "in-process",
        "--no-record",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(
        err.contains("bad.toml:") && err.contains("robots.max_speed"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_flags_and_missing_files_exit_2() {
    let sc = scenario_file("fig4-nsb-single");
    let out = world_server(&["run", &sc, "--controller", "pid"]);
    assert_eq!(out.status.code(), Some(2));
    let out = world_server(&["run", "no/such/file.toml", "--agents", "in-process"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("cannot read"), "{}", stderr(&out));
    let out = world_server(&["run", &sc, "--agents", "in-process", "--duration", "-1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--duration"), "{}", stderr(&out));
    let out = world_server(&[
        "run",
        &sc,
        "--agents",
        "in-process",
        "--summary",
        "no/such/dir/s.json",
    ]);
    assert_eq!(out.status.code(), Some(2));
}

/// Small mistakes get plain words: a negative seed is called a bad seed (not clap's tip
/// "use '-- -5'"), and a fault flag's bad value names the flag, not a scenario key.
#[test]
fn a_negative_seed_and_a_bad_fault_flag_are_named_plainly() {
    let sc = scenario_file("fig4-nsb-single");
    let out = world_server(&["run", &sc, "--agents", "in-process", "--seed", "-5"]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(
        err.contains("--seed") && err.contains("whole number"),
        "{err}"
    );
    assert!(!err.contains("-- -5"), "no clap tip: {err}");
    let out = world_server(&["run", &sc, "--agents", "in-process", "--drop", "2"]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(err.contains("field `--drop`"), "{err}");
    assert!(!err.contains("faults.drop"), "{err}");
}

#[test]
fn out_of_range_flags_exit_2_before_anything_starts() {
    let sc = scenario_file("fig4-nsb-single");
    for (flag, value) in [
        ("--tick-timeout-ms", "0"),
        ("--record-rate-hz", "0"),
        ("--record-rate-hz", "-5"),
        ("--join-timeout-s", "0"),
    ] {
        // Process agents with an agent binary that does not exist: a plan that got past
        // the flag checks would fail with exit 1 instead.
        let out = world_server(&[
            "run",
            &sc,
            "--agent-bin",
            "/no/such/robot-agent",
            "--no-record",
            flag,
            value,
        ]);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{flag} {value}: {}",
            stderr(&out)
        );
        assert!(stderr(&out).contains(flag), "{flag}: {}", stderr(&out));
    }
}

#[test]
fn agents_are_processes_by_default_and_a_missing_agent_binary_exits_1() {
    let dir = Scratch::new("default-agents");
    let summary = dir.path("s.json");
    let sc = scenario_file("fig4-nsb-single");
    let runs = dir.path("runs");
    succeed(
        tool("world-server")
            .args(["run", &sc, "--no-record", "--quiet", "--duration", "1"])
            .arg("--summary")
            .arg(&summary)
            .env(shared_types::services::RUNS_DIR_ENV, &runs),
    );
    assert_eq!(read_json(&summary)["agents"], "process");
    let out = rendezvous_tests::output(
        tool("world-server")
            .args([
                "run",
                &sc,
                "--no-record",
                "--agent-bin",
                "/no/such/robot-agent",
            ])
            .env(shared_types::services::RUNS_DIR_ENV, &runs),
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("not found"), "{}", stderr(&out));
}

#[test]
fn check_describes_a_valid_scenario() {
    let out = world_server(&["check", &scenario_file("sec7-comparison")]);
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("robots        10") && text.contains("circle, circle, rectangle, polygon"),
        "{text}"
    );
}

#[test]
fn sigterm_stops_the_run_and_still_writes_the_summary() {
    let dir = Scratch::new("sigterm");
    let summary = dir.path("s.json");
    let sc = scenario_file("sec7-comparison");
    // Realtime pacing makes the run long enough (300 s) to be stopped mid-way.
    let mut child = tool("world-server")
        .args([
            "run",
            &sc,
            "--agents",
            "in-process",
            "--mode",
            "realtime",
            "--no-record",
            "--quiet",
            "--summary",
            summary.to_str().unwrap(),
        ])
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(700));
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(143));
    let s = read_json(&summary);
    assert_eq!(s["interrupted"], true);
    assert!(s["ticks"].as_u64().unwrap() < 30_000);
    assert_eq!(s["per_robot"].as_array().unwrap().len(), 10);
}

/// `compare` was called `benchmark`, one word away from `bench` (the speed goals): the old
/// name still runs the same comparison, and `--help` shows both.
#[test]
fn benchmark_is_still_the_old_name_of_compare() {
    let tmp = Scratch::new("compare-alias");
    let csv = |name: &str| {
        let out = tmp.path(name);
        succeed(
            tool("world-server")
                .args([name, "--families", "narrow", "--count", "1"])
                .args(["--variants", "orca", "--duration", "2", "--quiet", "--out"])
                .arg(&out),
        );
        std::fs::read_to_string(out.join("families.csv")).unwrap()
    };
    let compared = csv("compare");
    assert!(compared.lines().count() > 1, "{compared}");
    assert_eq!(csv("benchmark"), compared);
    let help = succeed(tool("world-server").arg("--help"));
    let help = String::from_utf8_lossy(&help.stdout);
    let line = help
        .lines()
        .find(|l| l.trim_start().starts_with("compare"))
        .unwrap_or_else(|| panic!("no compare in --help:\n{help}"));
    assert!(line.contains("[alias: benchmark]"), "{line}");
}

/// A command line that ran before the transport table: `--transport iceoryx2` (the default
/// transport, written out) with `--agents in-process` still runs the agents in-process.
#[test]
fn the_default_transport_written_out_still_goes_with_in_process_agents() {
    let dir = Scratch::new("iox-in-process");
    let args = [
        "--transport",
        "iceoryx2",
        "--agents",
        "in-process",
        "--duration",
        "1",
    ];
    let s = run_summary(&dir, "fig6-modified-single", &args);
    assert_eq!(s["agents"], "in-process");
    assert_eq!(s["ticks"], 100);
}
