//! Runs a scenario from code with the engine and reads its summary: the smallest program
//! that uses `rendezvous-engine` as a library.
//!
//! ```sh
//! cargo run --release -p rendezvous-engine --example run-scenario -- scenarios/fig6-modified-single.toml
//! ```
//!
//! The run is lockstep and in-process (the controllers called directly, no agent processes,
//! no recording): the same trajectory, to the bit, as `world-server run FILE --agents
//! in-process --no-record`, so the digest printed here equals that run's.

use rendezvous_engine::run::{RunPlan, Silent, run};
use rendezvous_engine::scenario::{Overrides, Scenario};
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let Some(path) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: run-scenario SCENARIO.toml");
        return ExitCode::from(2);
    };
    // Overrides are what `world-server run`'s flags change; none here.
    let scenario = match Scenario::load(&path, &Overrides::default()) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let summary = match run(&RunPlan::in_process(scenario), &mut Silent) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    println!(
        "robots reached      {} of {}",
        summary.reached, summary.robots
    );
    match summary.time_to_consensus {
        Some(t) => println!("time to consensus   {t:.2} s"),
        None => println!("time to consensus   not reached"),
    }
    println!("trajectory_digest   {}", summary.trajectory_digest);
    ExitCode::SUCCESS
}
