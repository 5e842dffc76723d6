//! Recordings: every topic present at its rate, decodable by our reader and by the outside
//! readers (PyPI mcap, npm @mcap/core), reproducible, crash-safe, salvageable and plottable.

use foxglove::messages::{FrameTransforms, SceneUpdate};
use prost::Message;
use rendezvous_tests::{
    Scratch, bin, children_named, kill, outside_readers, scenario_path, wait_until,
};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Records `scenario` for `duration` simulated seconds; returns the file and the summary.
fn record(dir: &Scratch, scenario: &str, name: &str, extra: &[&str]) -> (PathBuf, Value) {
    let mcap = dir.path(&format!("{name}.mcap"));
    let summary = dir.path(&format!("{name}.json"));
    let sc = scenario_path(scenario);
    let mut args = vec![
        "run",
        s(&sc),
        "--record",
        s(&mcap),
        "--quiet",
        "--summary",
        s(&summary),
    ];
    args.extend_from_slice(extra);
    let out = Command::new(bin("world-server"))
        .args(&args)
        .env(shared_types::services::RUNS_DIR_ENV, dir.path("runs"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    (mcap, v)
}

/// Messages per topic, in file order.
fn messages(path: &Path) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let data = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        out.entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.data.into_owned()));
    }
    out
}

const TOPICS: [&str; 8] = [
    "/world/static",
    "/tf",
    "/robots/markers",
    "/robots/sensing",
    "/robots/trails",
    "/robots/state",
    "/metrics",
    "/events",
];

#[test]
fn a_recorded_comparison_run_reads_back_whole() {
    let dir = Scratch::new("rec-read");
    let (mcap, summary) = record(
        &dir,
        "sec7-comparison",
        "sec7",
        &["--agents", "in-process", "--duration", "20"],
    );
    let rec = &summary["recorder"];
    assert_eq!(
        rec["frames"], 2001,
        "one frame per tick, the final state included"
    );
    assert_eq!(rec["dropped"], 0);
    let msgs = messages(&mcap);
    for t in TOPICS {
        assert!(msgs.contains_key(t), "topic {t} missing");
    }
    // 2000 ticks at dt 0.01: snapshots at 20 Hz (every 5 ticks, tick 0 and the end included),
    // sensing at 5 Hz, trails at 2 Hz.
    for t in ["/tf", "/robots/markers", "/robots/state", "/metrics"] {
        assert_eq!(msgs[t].len(), 401, "{t}");
    }
    assert_eq!(msgs["/robots/sensing"].len(), 101);
    assert_eq!(msgs["/robots/trails"].len(), 41);
    assert_eq!(msgs["/world/static"].len(), 1);
    let world = SceneUpdate::decode(msgs["/world/static"][0].1.as_slice()).unwrap();
    assert_eq!(
        world.entities.len(),
        5,
        "4 obstacles and the rendezvous point"
    );
    let cup = world
        .entities
        .iter()
        .find(|e| e.id.starts_with("obstacle/poly"))
        .unwrap();
    assert_eq!(
        cup.triangles[0].points.len(),
        18,
        "the U-cup is triangulated into 6 triangles"
    );
    for (t, data) in &msgs["/robots/markers"] {
        let su = SceneUpdate::decode(data.as_slice()).unwrap();
        assert_eq!(su.entities.len(), 10, "every robot in every marker message");
        assert!(
            su.entities
                .iter()
                .all(|e| e.timestamp.is_some() && !e.cylinders.is_empty())
        );
        let _ = t;
    }
    for (_, data) in &msgs["/tf"] {
        let tf = FrameTransforms::decode(data.as_slice()).unwrap();
        assert_eq!(tf.transforms.len(), 10);
        assert!(tf.transforms.iter().all(|x| x.parent_frame_id == "world"));
    }
    let state: Value = serde_json::from_slice(&msgs["/robots/state"].last().unwrap().1).unwrap();
    assert_eq!(state["robots"].as_array().unwrap().len(), 10);
    assert_eq!(state["tick"], 2000);
    // Log times are simulated time on a fixed base: the last state is at 20 s.
    let (t0, tn) = (msgs["/tf"][0].0, msgs["/tf"].last().unwrap().0);
    assert_eq!(tn - t0, 20_000_000_000);
    // Events: the modified-NSB robots switch modes.
    let events: Vec<foxglove::messages::Log> = msgs["/events"]
        .iter()
        .map(|(_, d)| foxglove::messages::Log::decode(d.as_slice()).unwrap())
        .collect();
    assert!(
        events.iter().any(|e| e.message.contains("-> follow-wall")),
        "mode switches are logged"
    );

    // JSON schemas pass Lichtblick's rules.
    let data = std::fs::read(&mcap).unwrap();
    let summary_rec = mcap::Summary::read(&data)
        .unwrap()
        .expect("the file has a summary");
    let mut json_schemas = 0;
    for ch in summary_rec.channels.values() {
        if ch.message_encoding == "json" {
            let schema = ch.schema.as_ref().expect("JSON channels carry a schema");
            assert_eq!(schema.encoding, "jsonschema");
            let v: Value = serde_json::from_slice(&schema.data).unwrap();
            recorder::json::lichtblick_accepts(&v).unwrap_or_else(|e| panic!("{}: {e}", ch.topic));
            json_schemas += 1;
        } else {
            assert!(
                ch.schema.as_ref().unwrap().name.starts_with("foxglove."),
                "{}",
                ch.topic
            );
        }
    }
    assert_eq!(json_schemas, 2);

    // Outside readers.
    let readers = outside_readers();
    let py = readers.python_report(&mcap);
    for (t, m) in &msgs {
        assert_eq!(
            py["counts"][t].as_u64(),
            Some(m.len() as u64),
            "python count for {t}"
        );
    }
    assert_eq!(py["marker_entities"], serde_json::json!([10]));
    assert!(
        py["attachments"]
            .as_array()
            .unwrap()
            .iter()
            .any(|a| a == "scenario.toml")
    );
    assert!(
        py["metadata"]
            .as_array()
            .unwrap()
            .iter()
            .any(|a| a == "rendezvous_run")
    );
    let js = readers.node_report(&mcap, "indexed");
    for (t, m) in &msgs {
        assert_eq!(
            js["counts"][t].as_u64(),
            Some(m.len() as u64),
            "@mcap/core count for {t}"
        );
    }
    assert!(js["chunks"].as_u64().unwrap() >= 1);
}

#[test]
fn process_and_in_process_runs_record_the_same_simulation() {
    let dir = Scratch::new("rec-same");
    let (a, sa) = record(&dir, "sec7-comparison", "proc", &["--duration", "10"]);
    let (b, _) = record(
        &dir,
        "sec7-comparison",
        "inproc",
        &["--agents", "in-process", "--duration", "10"],
    );
    assert_eq!(sa["recorder"]["dropped"], 0, "the recorder kept up");
    let (ma, mb) = (messages(&a), messages(&b));
    for t in TOPICS {
        assert_eq!(ma[t].len(), mb[t].len(), "{t}");
        if t == "/metrics" {
            // Tick latency is wall time, the one field that is not simulation.
            let strip = |d: &[u8]| {
                let mut v: Value = serde_json::from_slice(d).unwrap();
                v.as_object_mut().unwrap().remove("tick_latency_us");
                v
            };
            for (x, y) in ma[t].iter().zip(&mb[t]) {
                assert_eq!(x.0, y.0);
                assert_eq!(strip(&x.1), strip(&y.1));
            }
        } else {
            assert!(
                ma[t] == mb[t],
                "{t}: a process run recorded other messages than an in-process run"
            );
        }
    }
}

#[test]
fn a_killed_recorder_leaves_a_readable_file_and_salvage_restores_the_index() {
    let dir = Scratch::new("rec-kill");
    let mcap = dir.path("killed.mcap");
    let summary = dir.path("s.json");
    let sc = scenario_path("sec7-comparison");
    let mut server = Command::new(bin("world-server"))
        .args([
            "run",
            s(&sc),
            "--mode",
            "realtime",
            "--record",
            s(&mcap),
            "--quiet",
            "--summary",
            s(&summary),
        ])
        .env(shared_types::services::RUNS_DIR_ENV, dir.path("runs"))
        .spawn()
        .unwrap();
    let pid = server.id();
    assert!(wait_until(Duration::from_secs(30), || !children_named(
        pid, "recorder"
    )
    .is_empty()));
    assert!(wait_until(Duration::from_secs(30), || children_named(
        pid,
        "robot-agent"
    )
    .len()
        == 10));
    std::thread::sleep(Duration::from_millis(3500));
    let rec = children_named(pid, "recorder")[0];
    kill(rec, "KILL");
    // Stop the server right away: its last tick bounds the simulated time of the kill.
    kill(pid, "TERM");
    assert_eq!(server.wait().unwrap().code(), Some(143));
    let sm: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let t_stop = sm["sim_time"].as_f64().unwrap();
    assert!(t_stop > 2.0, "the run went on for a while: {t_stop}");

    // Streaming readers read it up to the last flushed chunk, at most a second before the kill.
    let readers = outside_readers();
    let st = readers.node_report(&mcap, "stream");
    let last = st["last_log_time_ns"]
        .as_str()
        .unwrap()
        .parse::<u64>()
        .unwrap();
    let last_sim = (last - recorder::writer::TIME_BASE_NS) as f64 / 1e9;
    assert!(
        last_sim >= t_stop - 1.25,
        "lost more than a second: last message at {last_sim} s, run stopped at {t_stop} s"
    );
    assert!(st["counts"]["/robots/markers"].as_u64().unwrap() > 20);

    let fixed = dir.path("fixed.mcap");
    let out = Command::new(bin("recorder"))
        .args(["salvage", s(&mcap), s(&fixed)])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let js = readers.node_report(&fixed, "indexed");
    assert_eq!(
        js["counts"], st["counts"],
        "salvage keeps every readable message and indexes them"
    );
    let py = readers.python_report(&fixed);
    assert_eq!(py["counts"], st["counts"]);
}

#[test]
fn plot_draws_obstacles_trajectories_and_outcomes() {
    let dir = Scratch::new("rec-plot");
    let (mcap, summary) = record(
        &dir,
        "sec7-comparison",
        "nsb",
        &[
            "--agents",
            "in-process",
            "--controller",
            "nsb",
            "--duration",
            "60",
        ],
    );
    let reached = summary["reached"].as_u64().unwrap();
    assert!(
        reached < 10,
        "NSB leaves robots behind, so both markers appear"
    );
    let svg = dir.path("run.svg");
    let out = Command::new(bin("recorder"))
        .args(["plot", s(&mcap), "-o", s(&svg)])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"));
    assert!(text.matches("<polygon").count() >= 4, "4 obstacles drawn");
    assert!(
        text.matches("<polyline").count() >= 11,
        "10 trajectories and the reach circle"
    );
    assert!(
        text.contains(&format!("{reached} of 10 reached")),
        "title states the outcome"
    );
    // Crosses (two lines each) mark robots that did not arrive.
    assert!(text.matches("<line").count() >= 2 * (10 - reached as usize));
    let png = dir.path("run.png");
    let out = Command::new(bin("recorder"))
        .args(["plot", s(&mcap), "-o", s(&png)])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(&std::fs::read(&png).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn the_shipped_foxglove_layout_is_top_down_on_the_world_frame() {
    let text =
        std::fs::read_to_string(rendezvous_tests::root().join("foxglove/layout.json")).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    let configs = v["configById"].as_object().unwrap();
    let three_d = configs
        .iter()
        .find(|(k, _)| k.starts_with("3D"))
        .expect("a 3D panel")
        .1;
    assert_eq!(three_d["followTf"], "world");
    assert_eq!(three_d["cameraState"]["perspective"], false);
    for topic in ["/world/static", "/robots/markers", "/robots/trails"] {
        assert_eq!(three_d["topics"][topic]["visible"], true, "{topic}");
    }
    assert!(
        configs.keys().any(|k| k.starts_with("Plot")),
        "a plot panel"
    );
    assert!(
        configs.keys().any(|k| k.starts_with("StateTransitions")),
        "mode transitions"
    );
    assert!(configs.keys().any(|k| k.starts_with("RosOut")), "the log");
}

#[test]
fn a_recorder_attaches_to_a_running_server_by_hand() {
    let dir = Scratch::new("rec-attach");
    let mcap = dir.path("attached.mcap");
    let runs = dir.path("runs");
    let sc = scenario_path("sec7-comparison");
    let mut server = Command::new(bin("world-server"))
        .args([
            "run",
            s(&sc),
            "--mode",
            "realtime",
            "--duration",
            "4",
            "--no-record",
            "--quiet",
            "--run-id",
            "attach",
        ])
        .env(shared_types::services::RUNS_DIR_ENV, &runs)
        .spawn()
        .unwrap();
    assert!(wait_until(Duration::from_secs(30), || children_named(
        server.id(),
        "robot-agent"
    )
    .len()
        == 10));
    let rec = Command::new(bin("recorder"))
        .args(["--run", "attach", "--out", s(&mcap)])
        .env(shared_types::services::RUNS_DIR_ENV, &runs)
        .output()
        .unwrap();
    assert!(
        rec.status.success(),
        "{}",
        String::from_utf8_lossy(&rec.stderr)
    );
    assert!(server.wait().unwrap().success());
    let msgs = messages(&mcap);
    assert!(
        msgs["/robots/markers"].len() > 20,
        "frames recorded after attaching"
    );
    let last: Value = serde_json::from_slice(&msgs["/robots/state"].last().unwrap().1).unwrap();
    assert_eq!(last["tick"], 400, "it recorded to the end of the run");
    // A realtime run: /metrics carries how old the applied commands were.
    let stale = msgs["/metrics"]
        .iter()
        .map(|(_, d)| {
            serde_json::from_slice::<Value>(d).unwrap()["staleness_us"]
                .as_f64()
                .unwrap()
        })
        .fold(0.0, f64::max);
    assert!(stale > 0.0, "realtime staleness in /metrics");
    assert!(
        wait_until(Duration::from_secs(2), || !Path::new("/tmp/rdv/attach")
            .exists()),
        "run root left behind"
    );
}
