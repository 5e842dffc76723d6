//! A small sweep: the runs, `runs.csv`'s structure and the plots (structure, never timing).

use rendezvous_tests::{Scratch, output, scenario_path, succeed, tool};

#[test]
fn a_tiny_sweep_writes_runs_and_plots() {
    let dir = Scratch::new("sweep");
    let out = dir.path("out");
    succeed(tool("world-server").args([
        "sweep",
        scenario_path("fig7-modified-swarm").to_str().unwrap(),
        "--controllers",
        "nsb,modified-nsb:clockwise",
        "--seeds",
        "1..2",
        "--sensing-delay-ticks",
        "0,5",
        "--noise",
        "0,0.1",
        "--duration",
        "3",
        "--jobs",
        "2",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]));
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = split(lines.next().unwrap());
    assert_eq!(
        &header[..6],
        [
            "controller",
            "seed",
            "sensing_delay_ticks",
            "drop",
            "noise",
            "sensing_range"
        ]
    );
    for field in [
        "all_reached",
        "reached",
        "time_to_consensus",
        "collisions.robot_robot",
        "trajectory_digest",
        "faults.noise",
        "tick_latency_us.p99",
    ] {
        assert!(header.contains(&field), "{field} missing from {header:?}");
    }
    let rows: Vec<Vec<&str>> = lines.map(split).collect();
    assert_eq!(rows.len(), 2 * 2 * 2 * 2, "every combination once");
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    // The swept values reach the runs: noise changes every trajectory, and the summary's
    // own fault fields echo the swept columns.
    for r in &rows {
        assert_eq!(
            r[col("faults.noise")].parse::<f64>().unwrap(),
            r[col("noise")].parse::<f64>().unwrap()
        );
        assert_eq!(
            r[col("faults.sensing_delay_ticks")],
            r[col("sensing_delay_ticks")]
        );
        if r[col("noise")] == "0" {
            let twin = rows
                .iter()
                .find(|q| q[0] == r[0] && q[1] == r[1] && q[2] == r[2] && q[col("noise")] != "0")
                .unwrap();
            assert_ne!(r[col("trajectory_digest")], twin[col("trajectory_digest")]);
        }
    }
    assert!(
        rows.iter().all(|r| r[col("ticks")] == "300"),
        "--duration applies to every run"
    );
    assert_eq!(rows.iter().filter(|r| r[0] == "nsb").count(), 8);
    for plot in [
        "all-in-vs-sensing_delay_ticks.svg",
        "all-in-vs-noise.svg",
        "time-to-consensus.svg",
    ] {
        let svg = std::fs::read_to_string(out.join(plot)).unwrap();
        assert!(svg.starts_with("<svg"), "{plot}");
        assert!(
            svg.contains("nsb") && svg.contains("modified-nsb:clockwise"),
            "{plot}: one line per controller, labelled"
        );
    }
    // A bad value is refused before anything runs.
    let o = output(tool("world-server").args([
        "sweep",
        scenario_path("fig7-modified-swarm").to_str().unwrap(),
        "--drop",
        "0,2",
        "--out",
        dir.path("bad").to_str().unwrap(),
    ]));
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("drop"));
}

/// Splits a CSV line, keeping quoted fields (which may hold commas) whole.
fn split(line: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let (mut start, mut quoted) = (0, false);
    for (i, ch) in line.char_indices() {
        match ch {
            '"' => quoted = !quoted,
            ',' if !quoted => {
                out.push(&line[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&line[start..]);
    out
}

/// A run that brings every robot in but touches is no success (issue 16, item 9): the sweep's
/// success is the benchmark's (every robot in, settled, no contact), in `runs.csv` and in
/// the table. `failure-squeeze-contact` with the clockwise rule arrives with one contact.
#[test]
fn a_sweep_counts_a_run_with_contact_as_no_success() {
    let dir = Scratch::new("sweep-contact");
    let out = dir.path("out");
    let o = succeed(tool("world-server").args([
        "sweep",
        scenario_path("failure-squeeze-contact").to_str().unwrap(),
        "--controllers",
        "modified-nsb:clockwise",
        "--seeds",
        "1..1",
        "--out",
        out.to_str().unwrap(),
    ]));
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = split(lines.next().unwrap());
    let row: Vec<&str> = split(lines.next().unwrap());
    let col = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
    assert_eq!(col("all_reached"), "true", "every robot arrives");
    assert_ne!(col("contacts.robot_robot_events"), "0", "with a contact");
    assert_eq!(col("outcome"), "contact");
    let table = String::from_utf8_lossy(&o.stdout);
    let line = table
        .lines()
        .find(|l| l.starts_with("| modified-nsb:clockwise"))
        .unwrap_or_else(|| panic!("no table row in {table}"));
    let cells: Vec<&str> = line.split('|').map(str::trim).collect();
    assert_eq!(cells[3], "0 (0%)", "no success counted: {line}");
    assert_eq!(cells[4], "1", "though every robot is in: {line}");
}
