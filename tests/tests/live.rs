//! The live view (`world-server run --live`, issue 15 part 1) seen by real clients: the npm
//! `@foxglove/ws-protocol` client subscribes during a realtime run, decodes `/tf` and
//! `/robots/markers` with the schemas the server advertises and sees every robot; a client
//! that joins mid-run still gets the latched `/world/static`; a client that subscribes and
//! never reads leaves a lockstep run's digest as it is without `--live`; a taken port is
//! refused with a clear message. `--live` goes with `--record` in both agent modes here.

use rendezvous_tests::{LiveRun, Scratch, bin, os, scenario_path, ws_client, ws_client_report};
use serde_json::Value;
use std::ffi::OsStr;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::Command;

/// Topic and message encoding of every channel, as the recording has them.
const TOPICS: [(&str, &str); 9] = [
    ("/world/static", "protobuf"),
    ("/tf", "protobuf"),
    ("/robots/markers", "protobuf"),
    ("/robots/sensing", "protobuf"),
    ("/robots/trails", "protobuf"),
    ("/robots/state", "json"),
    ("/metrics", "json"),
    ("/events", "protobuf"),
    ("/events/recent", "json"),
];

fn summary(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("summary written"))
        .expect("summary JSON")
}

/// The robots named in a list of ids like `robot_3` or `robot/3`.
fn robots_in(report: &Value, key: &str, prefix: &str) -> Vec<usize> {
    let mut ids: Vec<usize> = report[key]
        .as_array()
        .unwrap_or_else(|| panic!("{key} in {report}"))
        .iter()
        .filter_map(|v| v.as_str()?.strip_prefix(prefix)?.parse().ok())
        .collect();
    ids.sort_unstable();
    ids
}

fn assert_sees_every_robot(r: &Value, robots: usize, who: &str) {
    let all: Vec<usize> = (0..robots).collect();
    assert_eq!(robots_in(r, "tf_children", "robot_"), all, "{who}: /tf");
    assert_eq!(
        robots_in(r, "marker_ids", "robot/"),
        all,
        "{who}: /robots/markers"
    );
    assert_eq!(r["decode_errors"], serde_json::json!([]), "{who}");
}

#[test]
fn a_ws_protocol_client_sees_every_robot_and_a_late_one_gets_the_static_world() {
    let dir = Scratch::new("live-rt");
    let (mcap, sum) = (dir.path("live.mcap"), dir.path("summary.json"));
    let scenario = scenario_path("sec7-comparison");
    let mut args = os(&["--agents", "in-process", "--mode", "realtime"]);
    args.extend(os(&["--duration", "10", "--quiet", "--record"]));
    args.extend([mcap.as_os_str(), OsStr::new("--summary"), sum.as_os_str()]);
    args.insert(0, scenario.as_os_str());
    // Installed before the run, so the first client is there from its start.
    rendezvous_tests::ws_client_dir();
    let run = LiveRun::start(&args, &dir.path("runs"));
    let first = ws_client(&run.url, "all", 120);
    // Well into the run: the static world was sent long before this client subscribes.
    std::thread::sleep(std::time::Duration::from_secs(3));
    let late = ws_client_report(ws_client(&run.url, "static", 60));
    let (status, stderr) = run.wait();
    assert!(status.success(), "the run failed: {stderr}");
    let first = ws_client_report(first);

    let topics: Vec<(String, String)> = first["topics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t["topic"].as_str().unwrap().into(),
                t["encoding"].as_str().unwrap().into(),
            )
        })
        .collect();
    for (topic, encoding) in TOPICS {
        assert!(
            topics.contains(&(topic.into(), encoding.into())),
            "{topic} ({encoding}) not advertised: {topics:?}"
        );
        assert!(
            first["decoded"][topic].as_u64().unwrap_or(0) > 0,
            "no {topic} decoded: {}",
            first["decoded"]
        );
    }
    assert_sees_every_robot(&first, 10, "client from the start");
    assert_eq!(first["state_robots"], 10);
    assert!(first["world_static"]["entities"].as_u64().unwrap() > 0);

    assert!(late["first_tf_sim_s"].as_f64().unwrap() > 0.0, "{late}");
    assert!(
        late["world_static"]["count"].as_u64().unwrap() >= 1,
        "a client that joins mid-run gets no /world/static: {late}"
    );
    assert_eq!(robots_in(&late, "tf_children", "robot_").len(), 10);

    let s = summary(&sum);
    let live = &s["live"];
    assert!(live["clients"].as_u64().unwrap() >= 2, "{live}");
    assert_eq!(
        live["addr"].as_str().unwrap(),
        first["url"].as_str().unwrap()
    );
    let frames = s["recorder"]["frames"].as_u64().unwrap();
    let (sent, dropped) = (
        live["frames_sent"].as_u64().unwrap(),
        live["dropped"].as_u64().unwrap(),
    );
    assert_eq!(
        sent + dropped,
        frames,
        "every frame sent or counted dropped"
    );
    assert!(mcap.is_file() && s["recorder"]["died"] == false);
    eprintln!(
        "10-s realtime run of sec7-comparison (10 robots), client from the start:\n  topics {topics:?}\n  messages per topic {}\n  live {live}, recorder frames {frames}",
        first["counts"],
    );
}

/// Reads one WebSocket frame from the server (unmasked); its opcode and payload.
fn read_frame(s: &mut TcpStream) -> (u8, Vec<u8>) {
    let mut h = [0u8; 2];
    s.read_exact(&mut h).unwrap();
    let len = match h[1] & 0x7f {
        126 => {
            let mut b = [0u8; 2];
            s.read_exact(&mut b).unwrap();
            u16::from_be_bytes(b) as usize
        }
        127 => {
            let mut b = [0u8; 8];
            s.read_exact(&mut b).unwrap();
            u64::from_be_bytes(b) as usize
        }
        n => n as usize,
    };
    let mut payload = vec![0u8; len];
    s.read_exact(&mut payload).unwrap();
    (h[0] & 0x0f, payload)
}

/// Sends one masked text frame, as a client must.
fn write_text(s: &mut TcpStream, text: &str) {
    let mask = [0x12u8, 0x34, 0x56, 0x78];
    let data = text.as_bytes();
    let mut frame = vec![0x81u8];
    if data.len() < 126 {
        frame.push(0x80 | data.len() as u8);
    } else {
        frame.push(0x80 | 126);
        frame.extend_from_slice(&(data.len() as u16).to_be_bytes());
    }
    frame.extend_from_slice(&mask);
    frame.extend(data.iter().enumerate().map(|(i, b)| b ^ mask[i % 4]));
    s.write_all(&frame).unwrap();
}

/// A client that connects, subscribes to every channel, and then never reads again.
fn stalled_client(addr: &str) -> TcpStream {
    let mut s = TcpStream::connect(addr).expect("connect to the live view");
    write!(
        s,
        "GET / HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\
         Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n"
    )
    .unwrap();
    let mut head = Vec::new();
    while !head.ends_with(b"\r\n\r\n") {
        let mut b = [0u8; 1];
        s.read_exact(&mut b).unwrap();
        head.push(b[0]);
    }
    let head = String::from_utf8_lossy(&head);
    assert!(head.starts_with("HTTP/1.1 101"), "{head}");
    let ids = loop {
        let (op, payload) = read_frame(&mut s);
        if op != 1 {
            continue;
        }
        let v: Value = serde_json::from_slice(&payload).unwrap();
        if v["op"] == "advertise" {
            break v["channels"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c["id"].as_u64().unwrap())
                .collect::<Vec<_>>();
        }
    };
    let subs: Vec<Value> = ids
        .iter()
        .enumerate()
        .map(|(k, id)| serde_json::json!({"id": k, "channelId": id}))
        .collect();
    write_text(
        &mut s,
        &serde_json::json!({"op": "subscribe", "subscriptions": subs}).to_string(),
    );
    s
}

fn digest(s: &Value) -> String {
    s["trajectory_digest"].as_str().unwrap().to_string()
}

#[test]
fn a_viewer_that_never_reads_does_not_change_the_digest() {
    let dir = Scratch::new("live-stall");
    let scenario = scenario_path("sec7-comparison");
    let (with, without) = (dir.path("with.json"), dir.path("without.json"));
    let mcap = dir.path("stalled.mcap");
    let mut args = vec![scenario.as_os_str()];
    args.extend(os(&["--agents", "process", "--duration", "60", "--quiet"]));
    args.extend([OsStr::new("--record"), mcap.as_os_str()]);
    args.extend([OsStr::new("--summary"), with.as_os_str()]);
    let run = LiveRun::start(&args, &dir.path("runs"));
    // Connects before the agents are up, so it is subscribed for the whole run.
    let stalled = stalled_client(run.addr());
    let (status, stderr) = run.wait();
    drop(stalled);
    assert!(
        status.success(),
        "the run with a stalled viewer failed: {stderr}"
    );
    let out = Command::new(bin("world-server"))
        .arg("run")
        .arg(&scenario)
        .args(["--agents", "in-process", "--duration", "60", "--quiet"])
        .args(["--no-record", "--summary"])
        .arg(&without)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (a, b) = (summary(&with), summary(&without));
    assert_eq!(digest(&a), digest(&b), "a stalled viewer changed the run");
    assert!(a["live"]["clients"].as_u64().unwrap() >= 1, "{}", a["live"]);
    assert!(b["live"].is_null());
    assert!(mcap.is_file() && a["recorder"]["died"] == false);
    eprintln!(
        "lockstep process run with a viewer that never reads: digest {} as without --live; live {}",
        digest(&a),
        a["live"]
    );
}

#[test]
fn a_taken_live_port_is_refused_with_a_clear_message() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let out = Command::new(bin("world-server"))
        .arg("run")
        .arg(scenario_path("fig4-nsb-single"))
        .args(["--agents", "in-process", "--no-record", "--quiet"])
        .args(["--duration", "1", "--live", &addr])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.starts_with("error: ")
            && stderr.contains(&format!("cannot serve the live view on {addr}")),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}
