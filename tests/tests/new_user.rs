//! What a new user hit on a fresh clone (issue 25), each reproduced: a flipped byte in a
//! recording aborting the readers on a huge allocation, `check /dev/zero` reading without
//! end, terminal escapes printed by `check`, recording paths that are devices, folders or
//! dangling links, and values near 1e308 that froze the robots.

use rendezvous_tests::{Scratch, output, scenario_file, stderr, stdout, tool, world_server};
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};

/// A short in-process recording of Fig. 8 (the scenario of the report): its path.
fn fig8_recording(dir: &Scratch) -> PathBuf {
    let mcap = dir.path("fig8.mcap");
    let out = world_server(&[
        "run",
        &scenario_file("fig8-modified-concave"),
        "--agents",
        "in-process",
        "--duration",
        "2",
        "--quiet",
        "--record",
        mcap.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    mcap
}

/// Every byte offset in the first and last 4 KiB (headers, schemas, the summary and footer)
/// and every `stride`-th byte between them (chunks).
fn offsets(len: usize, stride: usize) -> Vec<usize> {
    let edge = 4096.min(len);
    let mut v: Vec<usize> = (0..edge).collect();
    v.extend((edge..len.saturating_sub(edge)).step_by(stride));
    v.extend(len.saturating_sub(edge).max(edge)..len);
    v
}

fn flipped(data: &[u8], at: usize) -> Vec<u8> {
    let mut d = data.to_vec();
    d[at] ^= 0xff;
    d
}

/// A recorder run on a broken file: never a panic or an abort, 0 or 2, done in seconds.
fn assert_refused_cleanly(out: &Output, what: &str) {
    let err = stderr(out);
    assert!(
        matches!(out.status.code(), Some(0 | 2)),
        "{what}: exit {:?}\n{err}",
        out.status
    );
    assert!(
        !err.contains("panicked") && !err.contains("memory allocation"),
        "{what}: {err}"
    );
}

#[test]
fn single_byte_flips_in_a_recording_are_errors_never_aborts() {
    let dir = Scratch::new("flips");
    let good = std::fs::read(fig8_recording(&dir)).unwrap();
    // In-process: an abort would end this test process, so reaching the end is the check.
    let bad = dir.path("bad.mcap");
    let (mut refused, mut scanned) = (0, 0);
    for at in offsets(good.len(), 61) {
        std::fs::write(&bad, flipped(&good, at)).unwrap();
        scanned += 1;
        match recorder::describe::describe(&bad) {
            Err(_) => refused += 1,
            Ok(d) if !d.problems.is_empty() => refused += 1,
            Ok(_) => {}
        }
        let _ = recorder::plot::plot(&bad, &dir.path("bad.svg"));
    }
    assert!(
        refused * 2 > scanned,
        "only {refused} of {scanned} flips were noticed"
    );
    // Through the commands, on flips spread over the file (the chunks included): exit 2 with
    // a message, never 134.
    for at in offsets(good.len(), good.len() / 7).into_iter().step_by(613) {
        std::fs::write(&bad, flipped(&good, at)).unwrap();
        let what = format!("byte {at}");
        assert_refused_cleanly(&output(tool("recorder").arg("info").arg(&bad)), &what);
        let svg = dir.path("p.svg");
        assert_refused_cleanly(
            &output(tool("recorder").arg("plot").arg(&bad).arg("-o").arg(&svg)),
            &what,
        );
        let out = dir.path("s.mcap");
        let _ = std::fs::remove_file(&out);
        assert_refused_cleanly(
            &output(tool("recorder").arg("salvage").arg(&bad).arg(&out)),
            &what,
        );
    }
}

#[test]
fn a_chunk_that_claims_exabytes_is_refused_with_exit_2() {
    let dir = Scratch::new("exabytes");
    let mut data = std::fs::read(fig8_recording(&dir)).unwrap();
    // The first chunk record (opcode 0x06): its uncompressed_size follows the 9-byte record
    // header and two u64 times.
    let chunk = (8..data.len())
        .find(|&i| {
            data[i] == 0x06 && {
                let len = u64::from_le_bytes(data[i + 1..i + 9].try_into().unwrap());
                i + 9 + len as usize <= data.len() && len > 40
            }
        })
        .expect("a chunk");
    let size_at = chunk + 9 + 16;
    data[size_at..size_at + 8].copy_from_slice(&3_691_300_659_239_464_046u64.to_le_bytes());
    let bad = dir.path("huge.mcap");
    std::fs::write(&bad, &data).unwrap();
    let out = output(tool("recorder").arg("info").arg(&bad));
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("more than a reader accepts"),
        "{}",
        stderr(&out)
    );
}

/// `world-server check FILE`, which must finish within 10 s.
fn check(file: &Path) -> Output {
    let started = Instant::now();
    let mut child = tool("world-server")
        .arg("check")
        .arg(file)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    while child.try_wait().unwrap().is_none() {
        if started.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("check {} still reading after 10 s", file.display());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn check_refuses_devices_pipes_folders_and_huge_files_before_reading_them() {
    let dir = Scratch::new("check-bounds");
    let fifo = dir.path("pipe.toml");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let huge = dir.path("huge.toml");
    std::fs::File::create(&huge)
        .unwrap()
        .set_len(17 << 20)
        .unwrap();
    for (file, says) in [
        (PathBuf::from("/dev/zero"), "a character device"),
        (fifo, "a named pipe"),
        (dir.0.clone(), "a folder"),
        (huge, "more than a scenario may be"),
    ] {
        let out = check(&file);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{}: {}",
            file.display(),
            stderr(&out)
        );
        assert!(stderr(&out).contains(says), "{}", stderr(&out));
    }
}

const SMALL: &str = r#"name = "small"
description = "DESCRIPTION"

[world]
bounds = [[BLO, BLO], [BHI, BHI]]
duration = 2.0
seed = 1

[robots]
radius = 0.5
safe_distance = 2.0
sensing_range = 4.0
max_speed = SPEED
positions = [[P0, P0], [P1, P0]]

[rendezvous]
point = [0.0, 0.0]

[controller]
kind = "modified-nsb"
circulation = "paper"
"#;

fn small(dir: &Scratch, description: &str, bound: &str, pos: [&str; 2], speed: &str) -> PathBuf {
    let text = SMALL
        .replace("DESCRIPTION", description)
        .replace("BLO", &format!("-{bound}"))
        .replace("BHI", bound)
        .replace("P0", pos[0])
        .replace("P1", pos[1])
        .replace("SPEED", speed);
    let p = dir.path(&format!("small-{}.toml", rendezvous_tests::unique()));
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn check_prints_a_description_s_escape_sequences_as_text() {
    let dir = Scratch::new("escapes");
    // OSC 0 (set the window title), then a bell and a carriage return.
    let file = small(
        &dir,
        r"\u001b]0;pwned\u0007 title\r!",
        "100.0",
        ["-10.0", "10.0"],
        "3.0",
    );
    let out = check(&file);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        !out.stdout
            .iter()
            .any(|b| *b == 0x1b || *b == 0x07 || *b == b'\r'),
        "raw control bytes reached the terminal: {:?}",
        stdout(&out)
    );
    assert!(
        stdout(&out).contains(r"\u{1b}]0;pwned\u{7} title\r!"),
        "{}",
        stdout(&out)
    );
}

#[test]
fn values_near_1e308_are_refused_with_line_and_column() {
    let dir = Scratch::new("huge-values");
    for (file, field) in [
        (
            small(&dir, "", "1e308", ["-10.0", "10.0"], "3.0"),
            "world.bounds[0][0]",
        ),
        (
            small(&dir, "", "100.0", ["-10.0", "10.0"], "1e308"),
            "robots.max_speed",
        ),
        (
            small(&dir, "", "100.0", ["-1e308", "10.0"], "3.0"),
            "robots.positions[0][0]",
        ),
    ] {
        let out = check(&file);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        let err = stderr(&out);
        let at = format!("{}:", file.display());
        assert!(err.contains(&at) && err.contains(field), "{err}");
        // file:line:column: field ...
        let rest = &err[err.find(&at).unwrap() + at.len()..];
        let mut parts = rest.splitn(3, ':');
        assert!(parts.next().unwrap().parse::<usize>().is_ok(), "{err}");
        assert!(parts.next().unwrap().parse::<usize>().is_ok(), "{err}");
        assert!(!err.contains("000000000000"), "no 300-digit numbers: {err}");
    }
}

#[test]
fn a_world_at_the_edge_of_the_ranges_still_moves_and_reports_numbers() {
    let dir = Scratch::new("edge-values");
    let file = small(&dir, "edge", "1e6", ["-9e5", "9e5"], "1e6");
    let summary = dir.path("s.json");
    let out = world_server(&[
        "run",
        file.to_str().unwrap(),
        "--agents",
        "in-process",
        "--no-record",
        "--quiet",
        "--summary",
        summary.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let s = rendezvous_tests::read_json(&summary);
    for r in s["per_robot"].as_array().unwrap() {
        assert!(
            r["tail_progress"].is_f64(),
            "tail_progress is a number: {r}"
        );
        assert!(
            r["path_length"].as_f64().unwrap() > 0.0,
            "the robot moved: {r}"
        );
    }
}

/// `run --record PATH [--force]` of a long run: must be refused (exit 2) before it starts.
fn record_refused(path: &Path, force: bool) -> String {
    let started = Instant::now();
    let mut args = vec![
        "run".to_string(),
        scenario_file("fig6-modified-single"),
        "--agents".into(),
        "in-process".into(),
        "--duration".into(),
        "100000".into(),
        "--quiet".into(),
        "--record".into(),
        path.display().to_string(),
    ];
    if force {
        args.push("--force".into());
    }
    let out = world_server(&args);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        started.elapsed() < Duration::from_secs(20),
        "refused only after the run"
    );
    stderr(&out)
}

#[test]
fn a_recording_path_must_be_a_regular_file_or_free() {
    use std::os::unix::fs::FileTypeExt as _;
    let dir = Scratch::new("record-paths");
    let err = record_refused(Path::new("/dev/null"), true);
    assert!(
        err.contains("a device") && err.contains("regular file"),
        "{err}"
    );
    let null = std::fs::metadata("/dev/null").unwrap();
    assert!(null.file_type().is_char_device(), "/dev/null was replaced");

    let folder = dir.path("folder");
    std::fs::create_dir(&folder).unwrap();
    let err = record_refused(&folder, true);
    assert!(err.contains("a folder"), "{err}");
    assert!(folder.is_dir());

    let dangling = dir.path("dangling.mcap");
    std::os::unix::fs::symlink(dir.path("nowhere/x.mcap"), &dangling).unwrap();
    for force in [false, true] {
        let err = record_refused(&dangling, force);
        assert!(err.contains("dangling"), "{err}");
    }
    assert!(!dir.path("nowhere").exists());
}
