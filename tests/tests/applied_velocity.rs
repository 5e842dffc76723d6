//! The recorded velocity (`/robots/state` `vx, vy`, the black arrow) is the one the world
//! integrated: under dropped commands every recorded step is `dt *` the recorded velocity.

use rendezvous_tests::{Scratch, scenario_path, succeed, tool};
use serde_json::Value;

/// Every `/robots/state` message of a recording, in file order.
fn states(path: &std::path::Path) -> Vec<Value> {
    let data = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&data)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == "/robots/state")
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect()
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is a number in {v}"))
}

#[test]
fn recorded_velocity_is_what_the_world_integrated_under_drops() {
    let dir = Scratch::new("applied-vel");
    let mcap = dir.path("drop.mcap");
    let sc = scenario_path("sec7-comparison");
    succeed(
        tool("world-server")
            .args([
                "run",
                sc.to_str().unwrap(),
                "--agents",
                "in-process",
                "--quiet",
            ])
            .args([
                "--duration",
                "5",
                "--drop",
                "0.5",
                "--record-rate-hz",
                "100",
            ])
            .arg("--record")
            .arg(&mcap),
    );
    let states = states(&mcap);
    assert_eq!(
        states.len(),
        501,
        "a snapshot every tick at 100 Hz, the end included"
    );
    let dt = 0.01;
    let (mut checked, mut dropped_moving) = (0, 0);
    for w in states.windows(2) {
        assert_eq!(w[1]["tick"].as_u64(), w[0]["tick"].as_u64().map(|t| t + 1));
        let (now, next) = (
            w[0]["robots"].as_array().unwrap(),
            w[1]["robots"].as_array().unwrap(),
        );
        for (a, b) in now.iter().zip(next) {
            for (x, v) in [("x", "vx"), ("y", "vy")] {
                let step = num(b, x) - num(a, x);
                assert!(
                    (step - dt * num(a, v)).abs() < 1e-9,
                    "tick {} robot {}: moved {step} in {x}, recorded {v} {} * dt",
                    w[0]["tick"],
                    a["id"],
                    num(a, v)
                );
                checked += 1;
            }
            let commanded = num(a, "cmd_vx").hypot(num(a, "cmd_vy")) > 0.0;
            if a["dropped"] == true && commanded {
                dropped_moving += 1;
                assert_eq!(
                    (num(a, "vx"), num(a, "vy")),
                    (0.0, 0.0),
                    "a dropped command moves nothing"
                );
            }
        }
    }
    assert_eq!(checked, 500 * 10 * 2);
    assert!(
        dropped_moving > 1000,
        "about half the commands were dropped: {dropped_moving}"
    );
}
