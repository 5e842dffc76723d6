//! `world-server bench --quick`: every measurement runs and the report has its structure.
//! Timings are never asserted (the machine is shared and noisy).

use rendezvous_tests::{Scratch, bin};
use serde_json::Value;
use std::process::Command;

#[test]
fn a_quick_bench_reports_every_measurement() {
    let dir = Scratch::new("bench");
    let json = dir.path("bench.json");
    let o = Command::new(bin("world-server"))
        .args(["bench", "--quick", "--json", json.to_str().unwrap()])
        .env(shared_types::services::RUNS_DIR_ENV, dir.path("runs"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&o.stdout);
    for head in [
        "| lockstep, agent processes |",
        "| realtime |",
        "| in-process |",
        "| recorder |",
    ] {
        assert!(table.contains(head), "{head} missing:\n{table}");
    }
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let lockstep = r["lockstep"].as_array().unwrap();
    assert_eq!(lockstep.len(), 2);
    for l in lockstep {
        for k in ["p50", "p99", "max"] {
            assert!(l["project_us"][k].as_f64().unwrap() > 0.0);
            assert!(l["floor_us"][k].as_f64().unwrap() > 0.0);
        }
        assert!(l["ratio_p50"].as_f64().unwrap() > 0.0);
    }
    let rt = &r["realtime"];
    assert!((0.0..=1.0).contains(&rt["overrun_share"].as_f64().unwrap()));
    assert!(rt["staleness_us"]["p50"].as_f64().unwrap() >= 0.0);
    assert!(r["inprocess"][0]["ticks_per_s"].as_f64().unwrap() > 0.0);
    assert_eq!(r["recorder"]["frames"], 50);
    assert!(r["recorder"]["bytes_per_robot_frame"].as_f64().unwrap() > 0.0);
    // Nothing of the bench's runs is left behind.
    let left: Vec<_> = std::fs::read_dir(dir.path("runs"))
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "{left:?}");
}
