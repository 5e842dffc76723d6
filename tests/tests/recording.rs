//! Recordings: every topic present at its rate, decodable by our reader and by the outside
//! readers (PyPI mcap, npm @mcap/core), reproducible, crash-safe, salvageable and plottable.

mod common;

use foxglove::messages::{FrameTransforms, SceneUpdate};
use prost::Message;
use rendezvous_tests::{
    Scratch, await_agents, bin, children_named, kill, output, outside_readers, read_json,
    scenario_path, succeed, tool, wait_until,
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
    succeed(
        tool("world-server")
            .args(&args)
            .env(shared_types::services::RUNS_DIR_ENV, dir.path("runs")),
    );
    let v = read_json(&summary);
    (mcap, v)
}

/// Messages per topic, in file order.
/// The entries of the metadata record `name` in the file at `path` (empty if none).
fn metadata_record(path: &Path, name: &str) -> BTreeMap<String, String> {
    let data = std::fs::read(path).unwrap();
    mcap::read::LinearReader::new(&data)
        .unwrap()
        .filter_map(Result::ok)
        .find_map(|r| match r {
            mcap::records::Record::Metadata(m) if m.name == name => Some(m.metadata),
            _ => None,
        })
        .unwrap_or_default()
}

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

const TOPICS: [&str; 9] = [
    "/world/static",
    "/tf",
    "/robots/markers",
    "/robots/sensing",
    "/robots/trails",
    "/robots/state",
    "/metrics",
    "/events",
    "/events/recent",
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
    // After a seek the app shows the latest `/events/recent` at or before the time: it
    // lists every event up to then, newest first.
    for (t, d) in &msgs["/events/recent"] {
        let v: Value = serde_json::from_slice(d).unwrap();
        let so_far: Vec<&(u64, Vec<u8>)> = msgs["/events"].iter().filter(|(e, _)| e <= t).collect();
        assert_eq!(v["count"], so_far.len(), "events up to {t}");
        let newest = so_far.last().map(|(_, d)| {
            foxglove::messages::Log::decode(d.as_slice())
                .unwrap()
                .message
        });
        assert_eq!(
            v["events"][0]["message"].as_str().map(str::to_string),
            newest,
            "the newest event first at {t}"
        );
    }
    // The recording names what the agents said they ran.
    let agents = metadata_record(&mcap, "rendezvous_agents");
    assert!(
        agents["by_controller"]
            .contains("modified-nsb (robot-agent 0.1.0 (in-process)): robots 0-9"),
        "{agents:?}"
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
    assert_eq!(json_schemas, 3, "/robots/state, /metrics, /events/recent");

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
    for f in [&a, &b] {
        let c =
            recorder::check::chunk_indexes(&recorder::read::McapFile::open(f).unwrap()).unwrap();
        assert!(
            c.problems().is_empty(),
            "{}: {:?}",
            f.display(),
            c.problems()
        );
    }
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

/// A realtime run of `scenario` recorded into `mcap`, its runs folder in `dir`, its output
/// piped (the recorder-death tests watch it while it runs).
fn spawn_realtime_recorded(
    dir: &Scratch,
    scenario: &str,
    duration: &str,
    mcap: &Path,
    summary: &Path,
) -> std::process::Child {
    let sc = scenario_path(scenario);
    Command::new(bin("world-server"))
        .args(["run", s(&sc), "--mode", "realtime", "--duration", duration])
        .args(["--record", s(mcap), "--summary", s(summary)])
        .env(shared_types::services::RUNS_DIR_ENV, dir.path("runs"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn a_recorder_that_dies_is_reported_and_salvage_restores_its_file_whole() {
    let dir = Scratch::new("rec-kill");
    let mcap = dir.path("killed.mcap");
    let summary = dir.path("s.json");
    let server = spawn_realtime_recorded(&dir, "sec7-comparison", "6", &mcap, &summary);
    let pid = server.id();
    await_agents(pid, 10);
    std::thread::sleep(Duration::from_millis(3000));
    let rec = children_named(pid, "recorder")[0];
    kill(rec, "KILL");
    let out = server.wait_with_output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert_eq!(
        out.status.code(),
        Some(1),
        "the run finishes, then fails: {stderr}"
    );
    let sm = read_json(&summary);
    assert_eq!(sm["ticks"], 600, "the simulation ran to its end");
    let r = &sm["recorder"];
    assert_eq!(r["died"], true, "{r}");
    let partial = PathBuf::from(r["path"].as_str().unwrap());
    assert!(partial.is_file() && !mcap.exists(), "{r}");
    assert!(stderr.contains("the recorder died") && stderr.contains("recorder salvage"));
    assert!(
        stdout.contains("RECORDER DIED")
            && stdout.contains(&format!("recorder salvage {}", partial.display())),
        "the end table says so: {stdout}"
    );
    // Noticed at frame F; the file holds everything up to at most a second before.
    let noticed = r["frames"].as_f64().unwrap() * 0.01;
    let readers = outside_readers();
    let st = readers.node_report(&partial, "stream");
    let last: u64 = st["last_log_time_ns"].as_str().unwrap().parse().unwrap();
    let last_sim = (last - recorder::writer::TIME_BASE_NS) as f64 / 1e9;
    assert!(
        last_sim >= noticed - 1.5,
        "lost more than a second: last message at {last_sim} s, noticed at {noticed} s"
    );

    salvage_restores(&dir, &partial, &st);
}

/// Salvage of a dead recorder's file: every readable message indexed, attachments and
/// metadata kept, plottable, and an existing output never replaced.
fn salvage_restores(dir: &Scratch, partial: &Path, st: &Value) {
    let readers = outside_readers();
    let fixed = dir.path("fixed.mcap");
    succeed(tool("recorder").args(["salvage", s(partial), s(&fixed)]));
    let js = readers.node_report(&fixed, "indexed");
    assert_eq!(
        js["counts"], st["counts"],
        "salvage keeps every readable message"
    );
    assert_eq!(js["chunks_without_message_index"], 0);
    assert_eq!(js["start_time_ns"], js["first_message_ns"]);
    let py = readers.python_report(&fixed);
    assert_eq!(py["counts"], st["counts"]);
    for a in ["scenario.toml", "world.json"] {
        assert!(
            py["attachments"].as_array().unwrap().iter().any(|x| x == a),
            "{a} kept"
        );
    }
    assert_eq!(py["metadata"], serde_json::json!(["rendezvous_run"]));
    let svg = dir.path("fixed.svg");
    let out = output(tool("recorder").args(["plot", s(&fixed), "-o", s(&svg)]));
    assert!(
        out.status.success(),
        "plot reads what salvage wrote: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let again = output(tool("recorder").args(["salvage", s(partial), s(&fixed)]));
    assert_eq!(
        again.status.code(),
        Some(2),
        "salvage never replaces a file unasked"
    );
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
    succeed(tool("recorder").args(["plot", s(&mcap), "-o", s(&svg)]));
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
    succeed(tool("recorder").args(["plot", s(&mcap), "-o", s(&png)]));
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
    let events = configs
        .iter()
        .find(|(k, _)| k.starts_with("Table"))
        .expect("the events table")
        .1;
    assert_eq!(events["topicPath"], "/events/recent.events");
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
    await_agents(server.id(), 10);
    succeed(
        tool("recorder")
            .args(["--run", "attach", "--out", s(&mcap)])
            .env(shared_types::services::RUNS_DIR_ENV, &runs),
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
        wait_until(Duration::from_secs(2), || {
            let run = shared_types::services::RunId::parse("attach").unwrap();
            !shared_types::services::iox_root(&run).exists()
        }),
        "run root left behind"
    );
}

/// Runs `recorder ARGS` with a guard against hangs (a reader must stop by itself).
fn recorder_cmd(args: &[&str]) -> (Option<i32>, String) {
    let mut child = Command::new(bin("recorder"))
        .args(args)
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let done = wait_until(Duration::from_secs(20), || {
        child.try_wait().ok().flatten().is_some()
    });
    if !done {
        let _ = child.kill();
    }
    let out = child.wait_with_output().unwrap();
    assert!(done, "recorder {args:?} did not stop");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn every_chunk_is_indexed_and_the_file_starts_at_its_first_message() {
    let dir = Scratch::new("rec-chunks");
    let (good, _) = record(
        &dir,
        "sec7-comparison",
        "good",
        &["--agents", "in-process", "--duration", "5"],
    );
    let readers = outside_readers();
    let check = |p: &Path| {
        let f = recorder::read::McapFile::open(p).unwrap();
        recorder::check::chunk_indexes(&f).unwrap()
    };
    let c = check(&good);
    assert!(c.problems().is_empty(), "{:?}", c.problems());
    assert!(c.chunks >= 2, "{c}");
    let js = readers.node_report(&good, "indexed");
    assert_eq!(js["chunks_without_message_index"], 0, "{js}");
    assert_eq!(js["start_time_ns"], js["first_message_ns"]);
    assert_eq!(
        js["start_time_ns"],
        recorder::writer::TIME_BASE_NS.to_string(),
        "the file starts at simulated time 0"
    );
    let (code, err) = recorder_cmd(&["info", s(&good)]);
    assert_eq!(code, Some(0), "{err}");

    // The layout written before: the check bites, in Rust and in @mcap/core.
    let bad = dir.path("old-layout.mcap");
    common::write_with_messageless_first_chunk(&good, &bad);
    let c = check(&bad);
    assert_eq!(c.without_message_index.len(), 1, "{c}");
    assert_eq!(c.problems().len(), 2, "no index, and start time 0");
    let js = readers.node_report(&bad, "indexed");
    assert_eq!(js["chunks_without_message_index"], 1, "{js}");
    assert_ne!(js["start_time_ns"], js["first_message_ns"]);
    let (code, err) = recorder_cmd(&["info", s(&bad)]);
    assert_eq!(code, Some(2));
    assert!(err.contains("no message index"), "{err}");
}

#[test]
fn readers_stop_on_bad_input_with_exit_2_and_say_what_is_wrong() {
    let dir = Scratch::new("rec-bad");
    let (good, _) = record(
        &dir,
        "sec7-comparison",
        "good",
        &["--agents", "in-process", "--duration", "20"],
    );
    let data = std::fs::read(&good).unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let p = dir.path(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let mut corrupt = data.clone();
    let mid = data.len() / 2;
    corrupt[mid..mid + 64].iter_mut().for_each(|b| *b ^= 0x5a);
    let cases = [
        (write("hello.mcap", b"hello\n"), "not an MCAP file"),
        (write("empty.mcap", b""), "not an MCAP file"),
        (write("cut.mcap", &data[..100_000]), "truncated at byte"),
        (write("corrupt.mcap", &corrupt), "at byte"),
    ];
    for (file, what) in &cases {
        for sub in ["plot", "salvage", "info"] {
            let out = dir.path("out.svg");
            let salvaged = dir.path("salvaged.mcap");
            let args: Vec<&str> = match sub {
                "plot" => vec!["plot", s(file), "-o", s(&out)],
                "salvage" => vec!["salvage", s(file), s(&salvaged), "--force"],
                _ => vec!["info", s(file)],
            };
            let (code, err) = recorder_cmd(&args);
            let bad_at_start = what.starts_with("not");
            if sub == "salvage" && !bad_at_start {
                // Salvage is for cut-off files: it keeps what it can.
                assert_eq!(code, Some(0), "salvage {}: {err}", file.display());
                continue;
            }
            assert_eq!(code, Some(2), "{sub} {}: {err}", file.display());
            assert!(
                err.contains(s(file)) && err.contains(what),
                "{sub} {}: {err}",
                file.display()
            );
        }
    }
    // A cut-off file is still drawn up to where it stops.
    let out = dir.path("cut.svg");
    let (_, err) = recorder_cmd(&["plot", s(&cases[2].0), "-o", s(&out)]);
    assert!(
        out.is_file() && err.contains("plotted what it holds"),
        "{err}"
    );
    // A file without the world attachment.
    let bare = dir.path("bare.mcap");
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&bare).unwrap(),
        ))
        .unwrap();
        let ch = w.add_channel(0, "/x", "json", &BTreeMap::new()).unwrap();
        let h = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 1,
            publish_time: 1,
        };
        w.write_to_known_channel(&h, b"{}").unwrap();
        w.finish().unwrap();
    }
    let (code, err) = recorder_cmd(&["plot", s(&bare), "-o", s(&out)]);
    assert_eq!(code, Some(2));
    assert!(err.contains("missing the world.json attachment"), "{err}");
    // Formats other than svg and png are refused before anything is read.
    let pdf = dir.path("x.pdf");
    let (code, err) = recorder_cmd(&["plot", s(&good), "-o", s(&pdf)]);
    assert_eq!(code, Some(2));
    assert!(err.contains(".svg or .png") && !pdf.exists(), "{err}");
}

#[test]
fn runs_never_share_or_overwrite_a_recording() {
    let dir = Scratch::new("rec-names");
    let sc = scenario_path("sec7-comparison");
    let run = |extra: &[&str]| {
        Command::new(bin("world-server"))
            .args([
                "run",
                s(&sc),
                "--agents",
                "in-process",
                "--duration",
                "3",
                "--quiet",
            ])
            .args(extra)
            .current_dir(&dir.0)
            .env(shared_types::services::RUNS_DIR_ENV, dir.path("rdv"))
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    // Two runs at once with the default name: two complete files.
    let (a, b) = (run(&[]), run(&[]));
    for c in [a, b] {
        let out = c.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let mut names: Vec<String> = std::fs::read_dir(dir.path("runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "sec7-comparison-modified-nsb-1.layout.json",
            "sec7-comparison-modified-nsb-1.mcap",
            "sec7-comparison-modified-nsb-2.layout.json",
            "sec7-comparison-modified-nsb-2.mcap",
        ],
        "unique names, no part file left"
    );
    for n in [1, 2] {
        let p = dir.path(&format!("runs/sec7-comparison-modified-nsb-{n}.mcap"));
        assert_eq!(recorder_cmd(&["info", s(&p)]).0, Some(0), "{}", p.display());
    }
    // An existing file is refused up front, kept, and replaced only with --force.
    let first = dir.path("runs/sec7-comparison-modified-nsb-1.mcap");
    let before = std::fs::read(&first).unwrap();
    let out = run(&["--record", s(&first)]).wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--force"));
    assert_eq!(std::fs::read(&first).unwrap(), before, "not touched");
    let out = run(&["--record", s(&first), "--force"])
        .wait_with_output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_ne!(
        std::fs::read(&first).unwrap(),
        before,
        "replaced with --force"
    );
}

#[test]
fn a_recorder_that_cannot_name_its_file_failed_and_did_not_die() {
    let dir = Scratch::new("rec-fail");
    let mcap = dir.path("taken.mcap");
    let summary = dir.path("s.json");
    let server = spawn_realtime_recorded(&dir, "fig6-modified-single", "3", &mcap, &summary);
    await_agents(server.id(), 1);
    // The name is free when the run starts and taken by a folder when the recording is
    // complete: the recorder refuses to replace it and exits 1.
    std::fs::create_dir(&mcap).unwrap();
    let out = server.wait_with_output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let r = &read_json(&summary)["recorder"];
    assert_eq!(r["died"], false, "{r}");
    assert_eq!(r["failed_exit"], 1, "{r}");
    assert!(
        stdout.contains("RECORDER FAILED (exit 1") && !stdout.contains("RECORDER DIED"),
        "{stdout}"
    );
    assert!(
        stderr.contains("a folder"),
        "the recorder's own error: {stderr}"
    );
}
