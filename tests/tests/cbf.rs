//! The `cbf` controller (safety barrier certificates) and the safety filter that ends
//! `robust-nsb`: parameters parse and are refused where they break the guarantee, runs
//! repeat, one robot-agent process per robot gives the in-process digest, and crowds come in
//! without a contact.

use rendezvous_engine::scenario::{Overrides, Scenario};
use rendezvous_lab::benchmark::Outcome;
use rendezvous_tests::{Scratch, load, run_in_process, scenario_path, succeed, tool};
use shared_types::{ControllerKind, DEFAULT_GAMMA};
use std::path::Path;

fn cbf(duration: f64) -> Overrides {
    Overrides {
        controller: Some(ControllerKind::Cbf),
        duration: Some(duration),
        ..Overrides::default()
    }
}

fn convoy_with(controller: &str) -> String {
    std::fs::read_to_string(scenario_path("failure-frozen-convoy"))
        .unwrap()
        .replace("kind = \"robust-nsb\"", controller)
        .replace("kind = \"modified-nsb\"", controller)
}

fn parse(text: &str) -> Result<Scenario, String> {
    Scenario::parse(text, Path::new("convoy.toml"), &Overrides::default())
        .map_err(|e| e.to_string())
}

#[test]
fn cbf_parses_with_its_parameters_and_their_defaults() {
    let s = parse(&convoy_with("kind = \"cbf\"")).unwrap();
    assert_eq!(s.controller.kind, ControllerKind::Cbf);
    assert_eq!(s.controller.gamma, DEFAULT_GAMMA);
    assert_eq!(s.controller.barrier_distance, s.robot.safe_distance);
    let s = parse(&convoy_with(
        "kind = \"cbf\"\ngamma = 2.5\nbarrier_distance = 1.5",
    ))
    .unwrap();
    assert_eq!(
        (s.controller.gamma, s.controller.barrier_distance),
        (2.5, 1.5)
    );
}

#[test]
fn barrier_parameters_that_break_the_guarantee_are_refused_by_name() {
    // dt = 0.01 in the convoy: gamma 150 makes gamma * dt = 1.5.
    for (line, field, says) in [
        (
            "gamma = 150.0",
            "controller.gamma",
            "gamma * dt must be at most 1",
        ),
        ("gamma = 0.0", "controller.gamma", "must be greater than 0"),
        (
            "barrier_distance = -1.0",
            "controller.barrier_distance",
            "greater than 0",
        ),
        (
            "barrier_distance = 4.0",
            "controller.barrier_distance",
            "sensing_range",
        ),
    ] {
        let e = parse(&convoy_with(&format!("kind = \"cbf\"\n{line}"))).unwrap_err();
        assert!(e.contains(field) && e.contains(says), "{line}: {e}");
    }
}

/// Four robots in a line behind each other, 1.8 apart, inside `D = 2` from the start: the
/// barrier never lets a pair come closer than it started, and while `h < 0` asks for more
/// than `max_speed` the QP is infeasible, the robot stops, and the summary counts it. (Not
/// all come in: a robot whose goal lies straight behind the one ahead is held with nothing
/// to turn it aside, the deadlock Wang et al. describe.)
#[test]
fn cbf_keeps_a_convoy_apart_and_repeats() {
    let sc = load("failure-frozen-convoy", &cbf(40.0));
    let a = run_in_process(&sc);
    assert_eq!(
        a.controller.0,
        rendezvous_engine::run::summary::RunController::Builtin(ControllerKind::Cbf)
    );
    assert!(a.reached >= 1, "reached {}/{}", a.reached, a.robots);
    assert_eq!(a.collisions.robot_robot + a.collisions.robot_obstacle, 0);
    assert!(a.min_robot_distance.unwrap() > 1.8 - 1e-9, "{a:?}");
    let stops: u64 = a
        .per_robot
        .iter()
        .map(|r| r.mode_ticks["barrier-stop"])
        .sum();
    assert!(stops > 0, "starting inside D makes some QP infeasible");
    assert_eq!(a.barrier_stops, stops);
    assert_eq!(run_in_process(&sc).trajectory_digest, a.trajectory_digest);
}

#[test]
fn cbf_processes_give_the_in_process_digest() {
    let runs = Scratch::new("cbf-proc");
    let out = runs.path("cbf.json");
    let run_id = "cbf-digest";
    succeed(
        tool("world-server")
            .env(shared_types::services::RUNS_DIR_ENV, runs.path("runs"))
            .arg("run")
            .arg(scenario_path("sec7-comparison"))
            .args(["--controller", "cbf", "--duration", "20"])
            .args(["--gamma", "4", "--barrier-distance", "1.8"])
            .args(["--no-record", "--quiet", "--run-id", run_id, "--summary"])
            .arg(&out),
    );
    let p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(p["agents"], "process");
    assert_eq!(p["controller"], "cbf");
    assert_eq!(p["missed_commands"], 0);
    let overrides = Overrides {
        gamma: Some(4.0),
        barrier_distance: Some(1.8),
        ..cbf(20.0)
    };
    let solo = run_in_process(&load("sec7-comparison", &overrides));
    assert_eq!(p["trajectory_digest"], solo.trajectory_digest.as_str());
    // The flags reached the agents: the default parameters give another trajectory.
    let default = run_in_process(&load("sec7-comparison", &cbf(20.0)));
    assert_ne!(default.trajectory_digest, solo.trajectory_digest);
    let prefix = format!("rdv_{}_", run_id.replace('-', "_"));
    let left = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .count();
    assert_eq!(left, 0, "shared memory left");
    assert!(!Path::new("/tmp/rdv").join(run_id).exists());
}

/// The crowd of the issue that found robust-nsb's contacts (`world-server maps --family crowd
/// --seed 4242`, map 0: 32 robots). Before its safety filter robust-nsb brought all 32 in
/// with 808 robot-robot contact events, closest centres 0.87, never at rest.
/// robust-nsb on the first crowd map `world-server maps --family crowd ARGS` writes,
/// in-process: the run's summary, after checking it has `robots` robots and no contact.
fn robust_nsb_on_a_crowd(
    args: &[&str],
    robots: usize,
) -> rendezvous_engine::run::summary::RunSummary {
    let tmp = Scratch::new("cbf-crowd");
    let maps = tmp.path("maps");
    succeed(
        tool("world-server")
            .args(["maps", "--family", "crowd", "--count", "1"])
            .args(args)
            .arg("--out")
            .arg(&maps),
    );
    let overrides = Overrides {
        controller: Some(ControllerKind::RobustNsb),
        ..Overrides::default()
    };
    let sc = Scenario::load(&maps.join("crowd-000.toml"), &overrides).unwrap();
    let s = run_in_process(&sc);
    assert_eq!(s.robots, robots);
    assert_eq!(
        (s.collisions.robot_robot, s.collisions.robot_obstacle),
        (0, 0),
        "contacts"
    );
    s
}

#[test]
fn robust_nsb_brings_a_crowd_in_without_contact_and_at_rest() {
    let s = robust_nsb_on_a_crowd(&["--seed", "4242"], 32);
    // The filter keeps centres 0.6 d = 1.2 apart (contact is below 1.0).
    assert!(
        s.min_robot_distance.unwrap() > 1.2 - 1e-6,
        "{:?}",
        s.min_robot_distance
    );
    assert!(s.all_reached && s.settling.settled, "{} in", s.reached);
    assert_eq!(s.outcome, Outcome::Success);
}

/// A 128-robot crowd (`world-server maps --family crowd --robots 128 --seed 1`, map 0; the
/// `crowd-128` family's first map): every robot in, no contact, and at rest. Before
/// 2026-12-24 robust-nsb brought all 128 in but never settled: the crowd at rest reaches past
/// the fixed `4 d` zone in which the goal velocity is summed, and 30 robots at its rim kept
/// sliding round it (docs/controllers.md, rule 8).
#[test]
fn a_128_robot_crowd_comes_to_rest_with_robust_nsb() {
    let s = robust_nsb_on_a_crowd(&["--robots", "128", "--seed", "1"], 128);
    assert!(s.all_reached, "{} in", s.reached);
    assert!(s.settling.settled, "the crowd did not come to rest");
    assert_eq!(s.outcome, Outcome::Success);
}
