//! A small sweep: the runs, `runs.csv`'s structure, `cells.csv` and the plots (structure,
//! never timing); a sweep over one axis draws lines, over two a heatmap per controller; a
//! realtime sweep with agent processes runs and says its table is wall-clock paced.

use rendezvous_tests::{Scratch, output, read, scenario_path, succeed, svg_files, tool};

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
    assert_eq!(
        &header[6..9],
        ["strict_success", "all_in", "contact"],
        "the outcomes the plots count, each its own column"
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
    for r in &rows {
        // strict_success is the outcome `success`; all_in and contact echo the summary.
        assert_eq!(
            r[col("strict_success")] == "true",
            r[col("outcome")] == "success"
        );
        assert_eq!(r[col("all_in")], r[col("all_reached")]);
        let contact =
            r[col("collisions.robot_robot")] != "0" || r[col("collisions.robot_obstacle")] != "0";
        assert_eq!(r[col("contact")], contact.to_string());
    }
    // Two swept axes: one heatmap per controller and outcome, delay across, noise down, the
    // values in their units; no line plot averaging one axis away.
    for c in ["nsb", "modified-nsb-clockwise"] {
        for metric in ["strict-success", "all-in", "contact"] {
            let plot = format!("{metric}-{c}-sensing_delay_ticks-x-noise.svg");
            let svg = read(&out.join(&plot));
            assert!(svg.starts_with("<svg"), "{plot}");
            for text in [
                ">sensing_delay_ticks (ticks; 1 tick = 0.01 s)<",
                ">noise (m)<",
                ">5 (0.05 s)<",
                ">0.1 m<",
                "seeds 1,2",
                "dt 0.01 s",
            ] {
                assert!(svg.contains(text), "{plot}: {text} missing");
            }
            assert_eq!(svg.matches("<rect x=").count(), 4, "{plot}: 2 x 2 cells");
        }
    }
    let svgs = svg_files(&out);
    assert!(!svgs.iter().any(|f| f.contains("-vs-")), "{svgs:?}");
    assert_eq!(svgs.len(), 2 * 3 + 1, "{svgs:?}");
    let consensus = read(&out.join("time-to-consensus.svg"));
    assert!(consensus.contains("nsb") && consensus.contains("modified-nsb:clockwise"));
    // cells.csv: one line per point over its two seeds.
    let cells = read(&out.join("cells.csv"));
    let mut lines = cells.lines();
    assert_eq!(
        lines.next().unwrap(),
        "controller,sensing_delay_ticks,noise,mode,runs,strict_success,all_in,contact,contacts,median_time_to_settle,median_time_to_consensus"
    );
    let points: Vec<Vec<&str>> = lines.map(split).collect();
    assert_eq!(points.len(), 2 * 2 * 2);
    assert!(points.iter().all(|p| p[3] == "lockstep" && p[4] == "2"));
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

/// The header and rows of a CSV file.
fn table_of(csv: &str) -> (Vec<&str>, Vec<Vec<&str>>) {
    let mut lines = csv.lines();
    let header = split(lines.next().unwrap());
    (header, lines.map(split).collect())
}

/// One swept axis in ms: a line chart per outcome, one line per controller, the axis named
/// with its unit; the table gives each point in ms.
#[test]
fn a_sweep_over_one_axis_draws_lines_in_its_unit() {
    let dir = Scratch::new("sweep-lines");
    let out = dir.path("out");
    let o = succeed(tool("world-server").args([
        "sweep",
        scenario_path("fig7-modified-swarm").to_str().unwrap(),
        "--controllers",
        "nsb,robust-nsb",
        "--seeds",
        "1",
        "--sensing-delay-ms",
        "0,50",
        "--duration",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]));
    for metric in ["strict-success", "all-in", "contact"] {
        let plot = format!("{metric}-vs-sensing_delay_ms.svg");
        let svg = read(&out.join(&plot));
        for text in ["sensing_delay_ms (ms)", "nsb", "robust-nsb", "dt 0.01 s"] {
            assert!(svg.contains(text), "{plot}: {text} missing");
        }
    }
    assert_eq!(svg_files(&out).len(), 3 + 1);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(
        table.contains("| controller | sensing_delay_ms (ms) | runs | strict success"),
        "{table}"
    );
    assert!(table.contains("| robust-nsb | 50 ms | 1 |"), "{table}");
    assert!(
        table.contains("lockstep (in-process agents): deterministic"),
        "{table}"
    );
    assert!(table.contains("every run is a row of runs.csv"), "{table}");
}

/// A realtime sweep with agent processes, over the wall-clock delay `--extra-delay-ms` (2
/// points x 1 seed, 2 s each): it runs, its rows say realtime and process, the swept delay
/// reaches the runs, the table and cells.csv say the runs were paced by the wall clock, and
/// nothing of the runs is left in /dev/shm.
#[test]
fn a_realtime_process_sweep_runs_and_says_it_is_wall_clock() {
    let dir = Scratch::new("sweep-realtime");
    let out = dir.path("out");
    let o = succeed(tool("world-server").args([
        "sweep",
        scenario_path("fig7-modified-swarm").to_str().unwrap(),
        "--controllers",
        "robust-nsb",
        "--seeds",
        "1",
        "--mode",
        "realtime",
        "--agents",
        "process",
        "--extra-delay-ms",
        "0,20",
        "--duration",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]));
    let csv = read(&out.join("runs.csv"));
    let (header, rows) = table_of(&csv);
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no {name} in {header:?}"))
    };
    assert_eq!(rows.len(), 2);
    for (r, delay) in rows.iter().zip(["0", "20"]) {
        assert_eq!(r[col("mode")], "realtime");
        assert_eq!(r[col("agents")], "process");
        assert_eq!(r[col("extra_delay_ms")], delay);
        let echoed: f64 = r[col("faults.extra_delay_ms")].parse().unwrap();
        assert_eq!(echoed, delay.parse::<f64>().unwrap());
        let wall: f64 = r[col("wall_time_s")].parse().unwrap();
        assert!(
            wall >= 1.5,
            "2 simulated s paced by the wall clock took {wall} s"
        );
        let run_id = r[col("run_id")];
        assert!(!run_id.is_empty(), "process runs have a run id");
        let left: Vec<String> = std::fs::read_dir("/dev/shm")
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(run_id))
            .collect();
        assert!(left.is_empty(), "left in /dev/shm: {left:?}");
    }
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(
        table.contains("paced by the wall clock, not reproducible"),
        "{table}"
    );
    assert!(table.contains("wall clock: every column below"), "{table}");
    assert!(table.contains("| robust-nsb | 20 ms | 1 |"), "{table}");
    let cells = read(&out.join("cells.csv"));
    let (h, points) = table_of(&cells);
    let mode = h.iter().position(|c| *c == "mode").unwrap();
    assert!(points.iter().all(|p| p[mode] == "realtime"), "{cells}");
    let svg = read(&out.join("strict-success-vs-extra_delay_ms.svg"));
    assert!(svg.contains("extra_delay_ms (ms)"));
    assert!(svg.contains("realtime: wall clock, not reproducible"));
    // A wall-clock axis in lockstep would change nothing: refused.
    let o = output(tool("world-server").args([
        "sweep",
        scenario_path("fig7-modified-swarm").to_str().unwrap(),
        "--extra-delay-ms",
        "0,20",
        "--out",
        dir.path("bad").to_str().unwrap(),
    ]));
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--mode realtime"));
}

/// A lockstep sweep with agent processes gives the in-process sweep's trajectories, and a
/// sweep refuses external agents and `--agent-bin` without agent processes (exit 2).
#[test]
fn a_lockstep_process_sweep_equals_the_in_process_one() {
    let dir = Scratch::new("sweep-lockstep-process");
    let digests = |agents: &str| {
        let out = dir.path(agents);
        succeed(tool("world-server").args([
            "sweep",
            scenario_path("fig7-modified-swarm").to_str().unwrap(),
            "--controllers",
            "robust-nsb",
            "--seeds",
            "1..2",
            "--duration",
            "3",
            "--agents",
            agents,
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]));
        let csv = read(&out.join("runs.csv"));
        let (header, rows) = table_of(&csv);
        let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
        let seen: Vec<(String, String)> = rows
            .iter()
            .map(|r| {
                (
                    r[col("agents")].to_string(),
                    r[col("trajectory_digest")].to_string(),
                )
            })
            .collect();
        seen
    };
    let process = digests("process");
    let in_process = digests("in-process");
    assert!(process.iter().all(|(a, _)| a == "process"), "{process:?}");
    assert!(in_process.iter().all(|(a, _)| a == "in-process"));
    let d = |v: &[(String, String)]| v.iter().map(|(_, d)| d.clone()).collect::<Vec<_>>();
    assert_eq!(d(&process), d(&in_process), "the same trajectories");
    for (flags, says) in [
        (&["--agents", "external"][..], "not external"),
        (&["--agent-bin", "/bin/true"][..], "--agents process"),
    ] {
        let o = output(
            tool("world-server")
                .args([
                    "sweep",
                    scenario_path("fig7-modified-swarm").to_str().unwrap(),
                    "--out",
                    dir.path("bad").to_str().unwrap(),
                ])
                .args(flags),
        );
        assert_eq!(o.status.code(), Some(2), "{flags:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{flags:?}: {err}");
    }
    assert!(!dir.path("bad").exists(), "nothing ran");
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
    assert_eq!(col("strict_success"), "false");
    assert_eq!(col("all_in"), "true");
    assert_eq!(col("contact"), "true");
    let table = String::from_utf8_lossy(&o.stdout);
    let line = table
        .lines()
        .find(|l| l.starts_with("| modified-nsb:clockwise"))
        .unwrap_or_else(|| panic!("no table row in {table}"));
    let cells: Vec<&str> = line.split('|').map(str::trim).collect();
    assert_eq!(cells[3], "0 (0%)", "no success counted: {line}");
    assert_eq!(cells[4], "1 (100%)", "though every robot is in: {line}");
    assert_eq!(cells[5], "1 (100%)", "with contact: {line}");
}
