//! The map benchmark and the robust variant: maps are reproducible, the benchmark's table
//! has its structure, and for each failure mode of the paper's rule a small case that
//! `robust-nsb` gets through.

use rendezvous_engine::run::summary::RunSummary;
use rendezvous_engine::scenario::Overrides;
use rendezvous_lab::benchmark::Outcome;
use rendezvous_tests::{Scratch, load, output, run_in_process, succeed, tool};
use serde_json::Value;
use shared_types::{Circulation, ControllerKind};

fn run(name: &str, kind: ControllerKind, circulation: Circulation) -> RunSummary {
    run_in_process(&load(
        name,
        &Overrides {
            controller: Some(kind),
            circulation: Some(circulation),
            ..Overrides::default()
        },
    ))
}

/// Every robot in, no contact, and (robust-nsb) at rest: the benchmark's success.
fn assert_all_in(s: &RunSummary) {
    assert_eq!(
        s.outcome,
        Outcome::Success,
        "{} {}",
        s.scenario,
        s.controller
    );
    assert!(s.settling.settled, "{}: settled", s.scenario);
    assert!(
        s.all_reached,
        "{} {}: {} of {}",
        s.scenario, s.controller, s.reached, s.robots
    );
    assert_eq!(
        s.collisions.robot_obstacle + s.collisions.robot_robot,
        0,
        "{}: contacts",
        s.scenario
    );
}

#[test]
fn head_on_deadlock_of_the_paper_rule() {
    let paper = run(
        "deadlock-paper-circulation",
        ControllerKind::ModifiedNsb,
        Circulation::Paper,
    );
    assert_eq!(paper.outcome, Outcome::Deadlock);
    assert_all_in(&run(
        "deadlock-paper-circulation",
        ControllerKind::RobustNsb,
        Circulation::Paper,
    ));
}

#[test]
fn frozen_convoy_behind_the_last_robot() {
    for rule in [Circulation::Paper, Circulation::Clockwise] {
        let m = run("failure-frozen-convoy", ControllerKind::ModifiedNsb, rule);
        assert_eq!(m.reached, 0);
        assert_eq!(
            m.outcome,
            Outcome::Deadlock,
            "every robot stopped on the d boundary"
        );
    }
    assert_all_in(&run(
        "failure-frozen-convoy",
        ControllerKind::RobustNsb,
        Circulation::Paper,
    ));
}

#[test]
fn squeezed_robots_touch_when_only_the_nearest_repels() {
    for rule in [Circulation::Paper, Circulation::Clockwise] {
        let m = run("failure-squeeze-contact", ControllerKind::ModifiedNsb, rule);
        assert_eq!(m.outcome, Outcome::Contact);
    }
    let r = run(
        "failure-squeeze-contact",
        ControllerKind::RobustNsb,
        Circulation::Paper,
    );
    assert_all_in(&r);
    assert!(r.min_robot_distance.unwrap() > 1.0, "bodies stay apart");
}

#[test]
fn robust_brings_every_paper_scenario_in() {
    for name in [
        "fig6-modified-single",
        "fig7-modified-swarm",
        "fig8-modified-concave",
        "sec7-comparison",
    ] {
        assert_all_in(&run(name, ControllerKind::RobustNsb, Circulation::Paper));
    }
}

/// Issue 11's criterion: the Fig. 7 swarm comes to rest, at the default duration and at
/// twice it (nothing starts moving again), and the paper's law does not.
#[test]
fn robust_fig7_comes_to_rest() {
    for duration in [200.0, 400.0] {
        let s = run_in_process(&load(
            "fig7-modified-swarm",
            &Overrides {
                controller: Some(ControllerKind::RobustNsb),
                duration: Some(duration),
                ..Overrides::default()
            },
        ));
        assert_all_in(&s);
        let lag = s.settling.time_to_settle.unwrap() - s.time_to_consensus.unwrap();
        assert!(lag < 30.0, "{duration} s: settled {lag} s after consensus");
        for r in &s.per_robot {
            assert!(r.settling.mean_speed_window < 0.15, "{duration} s: {r:?}");
            assert!(r.settling.chatter < 0.01, "{duration} s: {r:?}");
        }
    }
    let paper = run(
        "fig7-modified-swarm",
        ControllerKind::ModifiedNsb,
        Circulation::Clockwise,
    );
    assert!(paper.all_reached);
    assert_eq!(paper.outcome, Outcome::NotSettled, "the paper's law churns");
    assert!(
        paper
            .per_robot
            .iter()
            .all(|r| r.settling.mean_speed_window > 1.0)
    );
}

/// `--stop-when settled` ends the run at rest, deterministically: the same tick twice, and
/// the same trajectory as the full run up to there (the full run's settle time).
#[test]
fn stop_when_settled_is_deterministic() {
    use rendezvous_engine::run::{RunPlan, Silent};
    use rendezvous_engine::sim::settling::StopWhen;
    let sc = load(
        "fig7-modified-swarm",
        &Overrides {
            controller: Some(ControllerKind::RobustNsb),
            ..Overrides::default()
        },
    );
    let stop = |w: StopWhen| {
        let plan = RunPlan {
            stop_when: w,
            ..RunPlan::in_process(sc.clone())
        };
        rendezvous_engine::run::run(&plan, &mut Silent).unwrap()
    };
    let (a, b) = (stop(StopWhen::Settled), stop(StopWhen::Settled));
    assert_eq!(a.trajectory_digest, b.trajectory_digest);
    assert!(a.settling.settled && !a.interrupted);
    let full = run_in_process(&sc);
    let t_settle = full.settling.time_to_settle.unwrap();
    assert!(
        (a.sim_time - (t_settle + 5.0)).abs() < 0.02,
        "{} vs {t_settle}",
        a.sim_time
    );
    let c = stop(StopWhen::Consensus);
    assert_eq!(c.sim_time, full.time_to_consensus.unwrap());
    assert!(c.all_reached && !c.settling.settled);
}

#[test]
fn maps_are_the_same_files_for_the_same_seed() {
    let dir = Scratch::new("maps");
    let write = |sub: &str, seed: &str| {
        let out = dir.path(sub);
        succeed(tool("world-server").args([
            "maps",
            "--count",
            "6",
            "--seed",
            seed,
            "--out",
            out.to_str().unwrap(),
        ]));
        let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(&out)
            .unwrap()
            .flatten()
            .map(|e| {
                (
                    e.file_name().to_string_lossy().into_owned(),
                    std::fs::read(e.path()).unwrap(),
                )
            })
            .collect();
        files.sort();
        files
    };
    let (a, b, c) = (write("a", "1"), write("b", "1"), write("c", "2"));
    assert_eq!(a.len(), 6);
    assert_eq!(a, b, "same seed, same bytes");
    assert_ne!(a, c);
    for (name, text) in &a {
        let s = rendezvous_engine::scenario::Scenario::parse(
            std::str::from_utf8(text).unwrap(),
            std::path::Path::new(name),
            &Overrides::default(),
        )
        .unwrap();
        assert_eq!(s.positions.len(), 10);
        assert!((1..=3).contains(&s.obstacles.len()));
    }
}

#[test]
fn a_five_map_benchmark_reports_every_variant() {
    let dir = Scratch::new("bench");
    let maps = dir.path("maps");
    let o = output(tool("world-server").args([
        "maps",
        "--count",
        "5",
        "--seed",
        "1",
        "--out",
        maps.to_str().unwrap(),
    ]));
    assert!(o.status.success());
    let out = dir.path("out");
    let o = succeed(tool("world-server").args([
        "compare",
        maps.to_str().unwrap(),
        "--quiet",
        "--jobs",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]));
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(
        table.starts_with("| variant | success (in, settled, no contact) | in, no contact |"),
        "{table}"
    );
    for v in [
        "| nsb |",
        "| modified-nsb:paper |",
        "| modified-nsb:clockwise |",
        "| robust-nsb |",
    ] {
        assert!(table.contains(v), "{v} missing:\n{table}");
    }
    let csv = std::fs::read_to_string(out.join("benchmark.csv")).unwrap();
    assert!(csv.starts_with(
        "map,variant,outcome,reached,robots,contacts,time_to_consensus,min_robot_distance,settled,time_to_settle,contact_ticks,contact_pairs\n"
    ));
    assert_eq!(csv.lines().count(), 1 + 5 * 4);
    assert!(
        std::fs::read_to_string(out.join("benchmark.svg"))
            .unwrap()
            .starts_with("<svg")
    );
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("benchmark.json")).unwrap())
            .unwrap();
    let success = |name: &str| {
        json["variants"]
            .as_array()
            .unwrap()
            .iter()
            .find(|v| v["variant"] == name)
            .unwrap()["success"]
            .as_u64()
            .unwrap()
    };
    assert!(
        success("robust-nsb") >= success("modified-nsb:paper"),
        "robust does at least as well as the paper's rule"
    );
    assert_eq!(success("robust-nsb"), 5);
}

/// `--stop-when consensus` judges the starting state too: a robot that starts at the goal
/// ends the run at tick 0, which then is the whole trajectory.
#[test]
fn stop_when_consensus_at_the_start_stops_at_tick_zero() {
    use rendezvous_engine::run::{RunPlan, Silent};
    use rendezvous_engine::sim::settling::StopWhen;
    let mut sc = load("fig4-nsb-single", &Overrides::default());
    sc.rendezvous = sc.positions[0];
    let plan = RunPlan {
        stop_when: StopWhen::Consensus,
        ..RunPlan::in_process(sc)
    };
    let s = rendezvous_engine::run::run(&plan, &mut Silent).unwrap();
    assert_eq!((s.ticks, s.time_to_consensus), (0, Some(0.0)));
    assert!(s.all_reached && !s.interrupted);
}
