//! The `orca` controller: the kind parses from a scenario, runs deterministically, and one
//! robot-agent process per robot gives the in-process digest.

use rendezvous_engine::run::summary::RunController;
use rendezvous_engine::scenario::{Overrides, Scenario};
use rendezvous_tests::{Scratch, load, run_in_process, scenario_path, succeed, tool};
use shared_types::ControllerKind;
use std::path::Path;

fn orca(duration: f64) -> Overrides {
    Overrides {
        controller: Some(ControllerKind::Orca),
        duration: Some(duration),
        ..Overrides::default()
    }
}

#[test]
fn orca_parses_from_a_scenario_file() {
    let text = std::fs::read_to_string(scenario_path("failure-frozen-convoy"))
        .unwrap()
        .replace("kind = \"robust-nsb\"", "kind = \"orca\"")
        .replace("kind = \"modified-nsb\"", "kind = \"orca\"");
    let s = Scenario::parse(&text, Path::new("convoy.toml"), &Overrides::default()).unwrap();
    assert_eq!(s.controller.kind, ControllerKind::Orca);
}

#[test]
fn orca_brings_a_convoy_in_without_contact_and_repeats() {
    // Four robots in a line behind each other, no obstacle: ORCA's home ground.
    let sc = load("failure-frozen-convoy", &orca(40.0));
    let a = run_in_process(&sc);
    assert_eq!(a.controller.0, RunController::Builtin(ControllerKind::Orca));
    assert!(a.all_reached, "reached {}/{}", a.reached, a.robots);
    assert_eq!(a.collisions.robot_robot + a.collisions.robot_obstacle, 0);
    assert_eq!(run_in_process(&sc).trajectory_digest, a.trajectory_digest);
}

#[test]
fn orca_processes_give_the_in_process_digest() {
    let runs = Scratch::new("orca-proc");
    let out = runs.path("orca.json");
    let run_id = "orca-digest";
    succeed(
        tool("world-server")
            .env(shared_types::services::RUNS_DIR_ENV, runs.path("runs"))
            .arg("run")
            .arg(scenario_path("sec7-comparison"))
            .args([
                "--controller",
                "orca",
                "--duration",
                "20",
                "--no-record",
                "--quiet",
            ])
            .args(["--run-id", run_id, "--summary"])
            .arg(&out),
    );
    let p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(p["agents"], "process");
    assert_eq!(p["controller"], "orca");
    assert_eq!(p["missed_commands"], 0);
    let solo = run_in_process(&load("sec7-comparison", &orca(20.0)));
    assert_eq!(p["trajectory_digest"], solo.trajectory_digest.as_str());
    // Nothing of the run is left behind.
    let prefix = format!("rdv_{}_", run_id.replace('-', "_"));
    let left = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .count();
    assert_eq!(left, 0, "shared memory left");
    assert!(!Path::new("/tmp/rdv").join(run_id).exists());
    let runs_left = std::fs::read_dir(runs.path("runs"))
        .map(|d| d.count())
        .unwrap_or(0);
    assert_eq!(runs_left, 0, "run folders left");
}
