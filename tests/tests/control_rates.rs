//! Control rates (`control_period_ticks`) and delays given in milliseconds: applied in the
//! world server, so a run with agent processes gives the in-process digest; ms converted
//! with the scenario's dt, refused when not a whole number of ticks.

use rendezvous_engine::scenario::{Overrides, Scenario};
use rendezvous_tests::{
    Scratch, load, read_json, run_in_process, scenario_path, stderr, succeed, tool, world_server,
};
use std::path::Path;

fn short() -> Overrides {
    Overrides {
        duration: Some(10.0),
        ..Overrides::default()
    }
}

/// A control period of 7 ticks with delays in ms: one agent process per robot gives the
/// in-process digest, and the period changes the trajectory.
#[test]
fn control_period_agrees_across_transports() {
    let dir = Scratch::new("ctl-period-proc");
    let out = dir.path("s.json");
    let scenario = scenario_path("sec7-comparison");
    succeed(
        tool("world-server")
            .arg("run")
            .arg(&scenario)
            .args([
                "--duration",
                "10",
                "--control-period-ticks",
                "7",
                "--sensing-delay-ms",
                "30",
                "--command-delay-ms",
                "20",
                "--no-record",
                "--quiet",
                "--summary",
            ])
            .arg(&out)
            .env(shared_types::services::RUNS_DIR_ENV, dir.path("runs")),
    );
    let p = read_json(&out);
    let slow = Overrides {
        control_period_ticks: Some(7),
        sensing_delay_ms: Some(30.0),
        command_delay_ms: Some(20.0),
        ..short()
    };
    let solo = run_in_process(&load("sec7-comparison", &slow));
    assert_eq!(p["trajectory_digest"], solo.trajectory_digest.as_str());
    assert_eq!(p["faults"]["control_period_ticks"], 7);
    assert_eq!(p["faults"]["sensing_delay_ticks"], 3);
    assert_eq!(p["faults"]["sensing_delay_ms"], 30.0);
    let every_tick = run_in_process(&load(
        "sec7-comparison",
        &Overrides {
            control_period_ticks: None,
            ..slow
        },
    ));
    assert_ne!(solo.trajectory_digest, every_tick.trajectory_digest);
}

/// A period of 1 is today's behaviour, digest for digest; ms are the same fault as ticks.
#[test]
fn period_one_and_ms_delays_are_the_ticks_faults() {
    let plain = run_in_process(&load("sec7-comparison", &short()));
    let one = run_in_process(&load(
        "sec7-comparison",
        &Overrides {
            control_period_ticks: Some(1),
            ..short()
        },
    ));
    assert_eq!(plain.trajectory_digest, one.trajectory_digest);
    let ticks = Overrides {
        sensing_delay_ticks: Some(5),
        sensing_jitter_ticks: Some(1.0),
        command_delay_ticks: Some(2),
        ..short()
    };
    let ms = Overrides {
        sensing_delay_ms: Some(50.0),
        sensing_jitter_ms: Some(10.0),
        command_delay_ms: Some(20.0),
        ..short()
    };
    let a = run_in_process(&load("sec7-comparison", &ticks));
    let b = run_in_process(&load("sec7-comparison", &ms));
    assert_eq!(a.trajectory_digest, b.trajectory_digest);
    assert_ne!(a.trajectory_digest, plain.trajectory_digest);
}

/// Per robot: `[[faults.robot]]` overrides `[faults]`; a robot deciding every 100,000 ticks
/// keeps its first decision, so it moves in a straight line at one velocity.
#[test]
fn per_robot_control_period() {
    let text = std::fs::read_to_string(scenario_path("sec7-comparison")).unwrap()
        + "\n[faults]\ncontrol_period_ticks = 3\n\n[[faults.robot]]\nid = 2\ncontrol_period_ticks = 100000\n";
    let sc = Scenario::parse(&text, Path::new("rates.toml"), &short()).unwrap();
    assert_eq!(sc.faults[0].control_period_ticks, 3);
    assert_eq!(sc.faults[2].control_period_ticks, 100_000);
    let s = run_in_process(&sc);
    let r = &s.per_robot[2];
    let straight = (r.final_position[0] - r.start[0]).hypot(r.final_position[1] - r.start[1]);
    assert!(
        (r.path_length - straight).abs() < 1e-6,
        "held decision: path {} vs straight {straight}",
        r.path_length
    );
    assert!(r.path_length > 0.0, "the first decision moved it");
}

/// Bad values: the flag or key named, exit 2.
#[test]
fn bad_rates_and_ms_are_refused() {
    let scenario = scenario_path("sec7-comparison");
    for (flags, named, says) in [
        (
            vec!["--sensing-delay-ms", "25"],
            "--sensing-delay-ms",
            "whole number of ticks",
        ),
        (
            vec!["--sensing-delay-ms", "20", "--sensing-delay-ticks", "2"],
            "--sensing-delay-ms",
            "give the fault once",
        ),
        (vec!["--command-delay-ms=-10"], "--command-delay-ms", ">= 0"),
        (
            vec!["--control-period-ticks", "0"],
            "--control-period-ticks",
            "from 1",
        ),
    ] {
        let mut args = vec!["run", scenario.to_str().unwrap(), "--no-record", "--quiet"];
        args.extend(flags.iter().copied());
        let out = world_server(&args);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(
            err.contains(named) && err.contains(says),
            "{flags:?}: {err}"
        );
    }
    let text = std::fs::read_to_string(&scenario).unwrap()
        + "\n[[faults.robot]]\nid = 1\ncommand_delay_ms = 15\n";
    let e = Scenario::parse(&text, Path::new("bad.toml"), &short()).unwrap_err();
    assert_eq!(e.field, "faults.robot[0].command_delay_ms");
    assert!(e.message.contains("e.g. 10 or 20 ms"), "{}", e.message);
}
