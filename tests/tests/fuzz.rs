//! Fuzzed readers of outside data (issue 25, part 3): the scenario parser and validator, the
//! Zenoh wire codec's decoders (and the agent and world that act on what they decode), and
//! the MCAP readers behind `recorder info|plot|salvage`. Each is fed mutants of the shipped
//! files (see `rendezvous_tests::fuzz`): no input may panic or take longer than 1 s.
//!
//! The normal test run fuzzes a few thousand inputs per target; the 100,000-input run is
//!
//! ```text
//! RDV_FUZZ_CASES=100000 cargo test --release -p rendezvous-tests --test fuzz -- --nocapture
//! ```
//!
//! (`RDV_FUZZ_SEED=N` picks another sequence of mutants.) Regression inputs live in
//! `tests/fuzz/<target>/` and are replayed first.

use recorder::read::McapFile;
use rendezvous_engine::scenario::{Overrides, Scenario};
use rendezvous_tests::fuzz::{self, Target, Verdict};
use rendezvous_tests::{Scratch, root, scenario_file, stderr, world_server};
use shared_types::wire;
use shared_types::{
    AgentConfig, Command, ControllerKind, ControllerParams, MAX_NEIGHBOURS, Mode, Point2,
    SensedObstacle, Sensing,
};
use std::path::{Path, PathBuf};

/// The shipped scenario files: `scenarios/` and the examples.
fn scenario_seeds() -> Vec<Vec<u8>> {
    let mut files = Vec::new();
    for dir in ["scenarios", "examples/python"] {
        for e in std::fs::read_dir(root().join(dir)).unwrap().flatten() {
            if e.path().extension().is_some_and(|x| x == "toml") {
                files.push(e.path());
            }
        }
    }
    files.sort();
    files.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

/// Parses and validates; an accepted scenario of modest size is also run for a few ticks,
/// whose summary must hold only finite numbers (the contract says no `NaN`, no infinity).
fn scenario_check(bytes: &[u8]) -> Verdict {
    let text = String::from_utf8_lossy(bytes);
    match Scenario::parse(&text, Path::new("fuzz.toml"), &Overrides::default()) {
        Err(e) => {
            assert!(!e.message.is_empty());
            Verdict::Refused
        }
        Ok(mut s) => {
            if s.robot_count() <= 64 && s.obstacles.len() <= 64 {
                s.duration = s.dt * 8.0;
                let summary = rendezvous_lab::benchmark::run_in_process(&s);
                for r in &summary.per_robot {
                    assert!(
                        r.settling.tail_progress.is_finite() && r.path_length.is_finite(),
                        "robot {}: {r:?}",
                        r.id
                    );
                }
            }
            Verdict::Accepted
        }
    }
}

#[test]
fn fuzz_scenario_parser_and_validator() {
    let report = fuzz::run(
        &Target {
            name: "scenario",
            seeds: scenario_seeds(),
            text: true,
            check: &scenario_check,
        },
        fuzz::cases(3_000),
    );
    assert!(report.accepted > 0 && report.refused > 0, "{report:?}");
}

fn params(kind: ControllerKind) -> ControllerParams {
    // The defaults are the paper's gains (k_gtg 1, lambda_ob 5, k_fw 2, d 2, 3 m/s).
    ControllerParams {
        kind,
        ..ControllerParams::default()
    }
}

fn config(kind: ControllerKind) -> AgentConfig {
    AgentConfig {
        robot_id: 3,
        _reserved: 0,
        goal: Point2 { x: 90.0, y: 65.0 },
        params: params(kind),
    }
}

/// A sensing with an obstacle and three neighbours, as the world sends one.
fn sensing() -> Sensing {
    let mut s = Sensing {
        tick: 41,
        sim_time: 0.41,
        robot_id: 3,
        has_obstacle: 1,
        position: Point2 { x: 10.0, y: 30.0 },
        obstacle: SensedObstacle {
            point: Point2 { x: 12.0, y: 30.0 },
            normal: Point2 { x: -1.0, y: 0.0 },
            distance: 2.0,
        },
        neighbour_count: 3,
        ..Sensing::default()
    };
    for k in 0..3 {
        s.neighbours[k] = Point2 {
            x: 9.0 + k as f64,
            y: 32.0,
        };
        s.neighbour_velocities[k] = Point2 { x: 0.5, y: -0.1 };
    }
    s
}

fn wire_seeds() -> Vec<Vec<u8>> {
    let mut seeds = Vec::new();
    let mut buf = Vec::new();
    wire::encode_sensing(&sensing(), &mut buf);
    seeds.push(buf.clone());
    let mut far = sensing();
    far.has_obstacle = 0;
    far.neighbour_count = MAX_NEIGHBOURS as u32;
    wire::encode_sensing(&far, &mut buf);
    seeds.push(buf.clone());
    let cmd = Command::new(3, 41, Point2 { x: 0.5, y: 1.0 }, Mode::FollowWall);
    wire::encode_command(&cmd, &mut buf);
    seeds.push(buf.clone());
    for kind in ControllerKind::ALL {
        wire::encode_config(&config(kind), &mut buf);
        seeds.push(buf.clone());
    }
    seeds.push(wire::encode_stop());
    seeds
}

/// Decodes as every kind; what decodes is acted on as the agent and the world would: a
/// sensing is answered by every controller, a configuration answers a sensing, a command
/// is validated and saturated.
fn wire_check(bytes: &[u8]) -> Verdict {
    let mut accepted = false;
    if let Ok(s) = wire::decode_sensing(bytes) {
        accepted = true;
        for kind in ControllerKind::ALL {
            let c = robot_agent::Agent::new(config(kind)).step(&s);
            assert_eq!(c.robot_id, 3);
        }
    }
    if let Ok(c) = wire::decode_config(bytes) {
        accepted = true;
        let mut agent = robot_agent::Agent::new(c);
        agent.step(&sensing());
        agent.step(&sensing());
    }
    if let Ok(c) = wire::decode_command(bytes) {
        accepted = true;
        let (v, _) =
            rendezvous_engine::sim::world::validate_command(c.robot_id, c.tick, Some(&c), true);
        let v = rendezvous_engine::sim::world::saturate(v, 3.0);
        // A refused command holds the robot still; an applied one is finite and capped.
        assert!(
            v.x.is_finite() && v.y.is_finite() && v.norm() <= 3.0 + 1e-9,
            "{c:?}"
        );
    }
    accepted |= wire::decode_stop(bytes).is_ok();
    if accepted {
        Verdict::Accepted
    } else {
        Verdict::Refused
    }
}

#[test]
fn fuzz_wire_decoders() {
    let report = fuzz::run(
        &Target {
            name: "wire",
            seeds: wire_seeds(),
            text: false,
            check: &wire_check,
        },
        fuzz::cases(5_000),
    );
    assert!(report.accepted > 0 && report.refused > 0, "{report:?}");
}

/// Small recordings to start from: a one-robot run and a three-robot run with an obstacle
/// (world-server's own recorder), and the salvaged copy of the first (salvage's writer).
fn mcap_seeds(dir: &Scratch) -> Vec<Vec<u8>> {
    let mut seeds = Vec::new();
    for (name, duration) in [
        ("fig6-modified-single", "0.3"),
        ("fig8-modified-concave", "0.1"),
    ] {
        let out = dir.path(&format!("{name}.mcap"));
        let run = world_server(&[
            "run",
            &scenario_file(name),
            "--agents",
            "in-process",
            "--duration",
            duration,
            "--quiet",
            "--record",
            out.to_str().unwrap(),
        ]);
        assert!(run.status.success(), "{}", stderr(&run));
        seeds.push(std::fs::read(&out).unwrap());
    }
    let first = dir.path("fig6-modified-single.mcap");
    let salvaged = dir.path("salvaged.mcap");
    recorder::salvage::salvage(&first, &salvaged, recorder::Existing::Refuse).unwrap();
    seeds.push(std::fs::read(&salvaged).unwrap());
    seeds
}

/// What `recorder info`, `plot` (its reading) and `salvage` (its reading and writing) do
/// with the bytes.
fn mcap_check(bytes: &[u8], scratch: &Path) -> Verdict {
    let file = McapFile {
        path: PathBuf::from("fuzz.mcap"),
        data: bytes.to_vec(),
    };
    let described = recorder::describe::describe_file(&file);
    let tracks = recorder::plot::tracks_of(&file);
    // Salvage reads the file by path and writes a new one.
    let input = scratch.join("in.mcap");
    let output = scratch.join("out.mcap");
    std::fs::write(&input, bytes).unwrap();
    let salvaged = recorder::salvage::salvage(&input, &output, recorder::Existing::Replace);
    if let Err(e) = &salvaged {
        assert!(
            e.is_bad_input(),
            "salvage failed on bad input as if not: {e}"
        );
    }
    if described.problems.is_empty() && tracks.is_ok_and(|t| t.damage.is_none()) {
        Verdict::Accepted
    } else {
        Verdict::Refused
    }
}

#[test]
fn fuzz_mcap_readers() {
    let dir = Scratch::new("fuzz-mcap");
    let scratch = dir.0.clone();
    let check = move |b: &[u8]| mcap_check(b, &scratch);
    let report = fuzz::run(
        &Target {
            name: "mcap",
            seeds: mcap_seeds(&dir),
            text: false,
            check: &check,
        },
        fuzz::cases(2_000),
    );
    assert!(report.accepted > 0 && report.refused > 0, "{report:?}");
}
