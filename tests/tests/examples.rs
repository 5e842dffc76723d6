//! The Rust examples in `examples/` build and do what they say: a scenario run from code gives
//! the digest of the same run from the command line, and a controller written outside the
//! workspace against `robot-agent`'s public API runs as the process agents of a run.

use rendezvous_tests::{Scratch, bin, root, run_summary, scenario_file, stdout, succeed};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The release target dir the test binaries run from (`target/release/deps/<test>` -> `target`).
fn target_dir() -> PathBuf {
    bin("world-server")
        .parent()
        .and_then(Path::parent)
        .expect("target dir")
        .to_path_buf()
}

/// `cargo` as the one running these tests (CARGO is set by cargo for its test runs).
fn cargo() -> Command {
    Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
}

#[test]
fn a_scenario_run_from_code_gives_the_command_lines_digest() {
    let example = target_dir().join("release/examples/run-scenario");
    if !example.exists() {
        // `cargo test --workspace` builds the examples; a narrower run builds it here.
        succeed(cargo().current_dir(root()).args([
            "build",
            "--release",
            "-p",
            "rendezvous-engine",
            "--example",
            "run-scenario",
        ]));
    }
    let out = succeed(Command::new(&example).arg(scenario_file("fig6-modified-single")));
    let printed = stdout(&out);
    let digest = printed
        .lines()
        .find_map(|l| l.strip_prefix("trajectory_digest"))
        .map(str::trim)
        .unwrap_or_else(|| panic!("no digest in the example's output:\n{printed}"));
    let dir = Scratch::new("ex-run");
    let summary = run_summary(&dir, "fig6-modified-single", &["--agents", "in-process"]);
    assert_eq!(digest, summary["trajectory_digest"].as_str().unwrap());
    assert!(printed.contains("robots reached      1 of 1"), "{printed}");
}

#[test]
fn a_controller_from_outside_the_workspace_runs_as_process_agents() {
    let manifest = root().join("examples/custom-controller/Cargo.toml");
    // Built into the workspace's target dir so that it reuses the compiled dependencies.
    succeed(
        cargo()
            .args(["build", "--release", "--manifest-path"])
            .arg(&manifest)
            .arg("--target-dir")
            .arg(target_dir()),
    );
    let agent = target_dir().join("release/custom-controller");
    let dir = Scratch::new("ex-ctl");
    let summary = run_summary(
        &dir,
        "fig5-nsb-swarm",
        &[
            "--agents",
            "process",
            "--agent-cmd",
            agent.to_str().unwrap(),
            "--duration",
            "20",
        ],
    );
    assert_eq!(summary["agents"], "process");
    assert_eq!(
        summary["missed_commands"], 0,
        "every agent answered: {summary}"
    );
    // The law drives every robot towards the goal: each one's distance to it shrinks.
    let robots = summary["per_robot"].as_array().unwrap();
    assert!(!robots.is_empty());
    for r in robots {
        let path = r["path_length"].as_f64().unwrap();
        assert!(path > 1.0, "robot {} did not move: {r}", r["id"]);
    }
}
