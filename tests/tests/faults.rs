//! Fault injection: seeded, reproducible, per robot, shown in the summary, and applied in the
//! world server so process and in-process runs still agree.

use rendezvous_engine::scenario::{Overrides, Scenario};
use rendezvous_tests::{Scratch, load, read_json, run_in_process, scenario_path, succeed, tool};
use std::path::Path;

fn ov() -> Overrides {
    Overrides {
        duration: Some(20.0),
        ..Overrides::default()
    }
}

#[test]
fn noise_and_drops_are_reproducible_from_the_seed() {
    let noisy = Overrides {
        noise: Some(0.2),
        drop: Some(0.2),
        ..ov()
    };
    let a = run_in_process(&load("sec7-comparison", &noisy));
    let b = run_in_process(&load("sec7-comparison", &noisy));
    assert_eq!(a.trajectory_digest, b.trajectory_digest);
    let clean = run_in_process(&load("sec7-comparison", &ov()));
    assert_ne!(a.trajectory_digest, clean.trajectory_digest);
    let other_seed = run_in_process(&load(
        "sec7-comparison",
        &Overrides {
            seed: Some(9),
            ..noisy.clone()
        },
    ));
    assert_ne!(a.trajectory_digest, other_seed.trajectory_digest);
    assert!(a.dropped_commands > 0);
    assert_eq!(a.faults.drop, 0.2);
    assert_eq!(
        a.per_robot.iter().map(|r| r.dropped_commands).sum::<u64>(),
        a.dropped_commands
    );
    // Dropped commands are not missed: the agent did answer.
    assert_eq!(a.missed_commands, 0);
}

#[test]
fn delays_slow_the_approach() {
    let base = run_in_process(&load("fig6-modified-single", &Overrides::default()));
    let late = run_in_process(&load(
        "fig6-modified-single",
        &Overrides {
            command_delay_ticks: Some(50),
            ..Overrides::default()
        },
    ));
    // Half a second of command delay: the robot overshoots along the wall and arrives later
    // (measured 30.67 s without, 37.38 s with).
    let t =
        |s: &rendezvous_engine::run::summary::RunSummary| s.time_to_consensus.expect("it arrives");
    assert!(
        t(&late) > t(&base) + 2.0,
        "command delay: {} vs {}",
        t(&late),
        t(&base)
    );
    assert!(late.per_robot[0].path_length > base.per_robot[0].path_length + 10.0);
    assert_ne!(late.trajectory_digest, base.trajectory_digest);
    let blind = run_in_process(&load(
        "fig6-modified-single",
        &Overrides {
            sensing_delay_ticks: Some(50),
            ..Overrides::default()
        },
    ));
    assert_ne!(blind.trajectory_digest, base.trajectory_digest);
    assert!(
        t(&blind) > t(&base) + 2.0,
        "sensing delay: {} vs {}",
        t(&blind),
        t(&base)
    );
    assert_eq!(blind.faults.sensing_delay_ticks, 50);
}

#[test]
fn per_robot_faults_from_the_scenario() {
    let text = std::fs::read_to_string(scenario_path("sec7-comparison")).unwrap()
        + "\n[faults]\nnoise = 0.0\n\n[[faults.robot]]\nid = 3\ndrop = 1.0\n";
    let sc = Scenario::parse(&text, Path::new("faults.toml"), &ov()).unwrap();
    assert_eq!(sc.faults[3].drop, 1.0);
    assert_eq!(sc.faults[2].drop, 0.0);
    let s = run_in_process(&sc);
    assert_eq!(
        s.per_robot[3].final_position, s.per_robot[3].start,
        "every command of robot 3 dropped"
    );
    assert_eq!(s.per_robot[3].dropped_commands, 2000);
    assert!(
        s.per_robot
            .iter()
            .enumerate()
            .all(|(i, r)| i == 3 || r.dropped_commands == 0 && r.path_length > 1.0)
    );

    for (bad, field) in [
        ("\n[faults]\ndrop = 1.5\n", "faults.drop"),
        ("\n[faults]\nnoise = -1.0\n", "faults.noise"),
        ("\n[faults]\nsensing_range = 1.0\n", "faults.sensing_range"),
        ("\n[faults]\nsensing_range = 9.0\n", "faults.sensing_range"),
        ("\n[[faults.robot]]\nid = 10\n", "faults.robot[0].id"),
        ("\n[faults]\njitter = 1.0\n", "faults.jitter"),
    ] {
        let text = std::fs::read_to_string(scenario_path("sec7-comparison")).unwrap() + bad;
        let e = Scenario::parse(&text, Path::new("faults.toml"), &ov()).unwrap_err();
        assert_eq!(e.field, field, "{e}");
        assert!(e.line.is_some(), "{e}");
    }
}

#[test]
fn faults_are_applied_in_the_world_so_processes_agree() {
    let dir = Scratch::new("faults-proc");
    let out = dir.path("s.json");
    succeed(
        tool("world-server")
            .args([
                "run",
                scenario_path("sec7-comparison").to_str().unwrap(),
                "--duration",
                "10",
                "--noise",
                "0.1",
                "--drop",
                "0.1",
                "--sensing-delay-ticks",
                "3",
                "--no-record",
                "--quiet",
                "--summary",
                out.to_str().unwrap(),
            ])
            .env(shared_types::services::RUNS_DIR_ENV, dir.path("runs")),
    );
    let p = read_json(&out);
    let solo = run_in_process(&load(
        "sec7-comparison",
        &Overrides {
            duration: Some(10.0),
            noise: Some(0.1),
            drop: Some(0.1),
            sensing_delay_ticks: Some(3),
            ..Overrides::default()
        },
    ));
    assert_eq!(p["trajectory_digest"], solo.trajectory_digest.as_str());
    assert_eq!(p["faults"]["noise"], 0.1);
    assert!(p["dropped_commands"].as_u64().unwrap() > 0);
}

/// The netem-grade faults (jittered normal sensing delay with reorder, Gilbert-Elliott
/// command loss with hold-last, correlated sensing loss, detection misses) are drawn in the
/// world server: a run with one agent process per robot gives the in-process digest.
#[test]
fn latency_and_loss_faults_agree_across_transports() {
    let dir = Scratch::new("faults-netem-proc");
    let out = dir.path("s.json");
    let flags = [
        ("--sensing-delay-ticks", "5"),
        ("--sensing-jitter-ticks", "2"),
        ("--sensing-delay-distribution", "normal"),
        ("--reorder", "deliver"),
        ("--command-ge-p", "0.0222"),
        ("--command-ge-r", "0.2"),
        ("--on-command-loss", "hold-last"),
        ("--command-timeout-ms", "200"),
        ("--sensing-loss", "0.1"),
        ("--sensing-loss-correlation", "0.3"),
        ("--neighbour-miss", "0.1"),
        ("--obstacle-miss", "0.05"),
    ];
    let mut args = vec![
        "run".to_string(),
        scenario_path("sec7-comparison")
            .to_str()
            .unwrap()
            .to_string(),
        "--duration".into(),
        "10".into(),
    ];
    for (f, v) in flags {
        args.push(f.into());
        args.push(v.into());
    }
    args.extend(["--no-record", "--quiet", "--summary"].map(String::from));
    args.push(out.to_str().unwrap().into());
    succeed(
        tool("world-server")
            .args(&args)
            .env(shared_types::services::RUNS_DIR_ENV, dir.path("runs")),
    );
    let p = read_json(&out);
    let netem = Overrides {
        duration: Some(10.0),
        sensing_delay_ticks: Some(5),
        sensing_jitter_ticks: Some(2.0),
        sensing_delay_distribution: Some(rendezvous_engine::scenario::DelayDistribution::Normal),
        reorder: Some(rendezvous_engine::scenario::Reorder::Deliver),
        command_ge_p: Some(0.0222),
        command_ge_r: Some(0.2),
        on_command_loss: Some(rendezvous_engine::scenario::OnCommandLoss::HoldLast),
        command_timeout_ms: Some(200.0),
        sensing_loss: Some(0.1),
        sensing_loss_correlation: Some(0.3),
        neighbour_miss: Some(0.1),
        obstacle_miss: Some(0.05),
        ..Overrides::default()
    };
    let solo = run_in_process(&load("sec7-comparison", &netem));
    assert_eq!(p["trajectory_digest"], solo.trajectory_digest.as_str());
    assert_eq!(p["faults"]["on_command_loss"], "hold-last");
    assert!(p["dropped_commands"].as_u64().unwrap() > 0);
    let plain = run_in_process(&load(
        "sec7-comparison",
        &Overrides {
            duration: Some(10.0),
            sensing_delay_ticks: Some(5),
            ..Overrides::default()
        },
    ));
    assert_ne!(solo.trajectory_digest, plain.trajectory_digest);
}
