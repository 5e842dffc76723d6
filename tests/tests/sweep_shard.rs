//! A sweep split into shards (`sweep --shard I/N`) and merged (`sweep merge`) gives the
//! unsharded sweep's `runs.csv` and plots; merge refuses missing points, a point twice and
//! shards of another sweep; the shipped Slurm script runs a shard per array task.

use rendezvous_tests::{Scratch, bin, read, root, scenario_path, svg_files};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A 16-point sweep (2 controllers x 2 seeds x 2 delays x 2 noise levels), 3 s each.
const AXES: &str =
    "--controllers nsb,robust-nsb --seeds 1..2 --delay-ticks 0,5 --noise 0,0.1 --duration 3";

fn world_server(args: &[&str]) -> Output {
    Command::new(bin("world-server"))
        .args(args)
        .output()
        .expect("world-server starts")
}

/// `sweep` over `axes` into `out`, with extra flags; asserts success.
fn sweep_over(axes: &str, out: &Path, extra: &[&str]) {
    let scenario = scenario_path("fig7-modified-swarm");
    let mut args = vec!["sweep", scenario.to_str().unwrap()];
    args.extend(axes.split(' '));
    args.extend(extra);
    args.extend(["--jobs", "2", "--quiet", "--out", out.to_str().unwrap()]);
    let o = world_server(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The small sweep into `out`.
fn sweep(out: &Path, extra: &[&str]) {
    sweep_over(AXES, out, extra);
}

fn merge(dirs: &[&Path], out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["sweep", "merge"];
    args.extend(dirs.iter().map(|d| d.to_str().unwrap()));
    args.extend(extra);
    args.extend(["--quiet", "--out", out.to_str().unwrap()]);
    world_server(&args)
}

/// `runs.csv` without the columns that measure wall-clock time (the wall time, the tick
/// latency and the per-stage timings: they differ between any two runs of the same point):
/// the header, then every row, in order.
fn without_wall_clock(csv: &str) -> Vec<Vec<String>> {
    let header = split(csv.lines().next().unwrap());
    let keep: Vec<bool> = header
        .iter()
        .map(|h| {
            *h != "wall_time_s" && !h.starts_with("tick_latency_us") && !h.starts_with("stage_us")
        })
        .collect();
    csv.lines()
        .map(|l| {
            split(l)
                .into_iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(c, _)| c)
                .collect()
        })
        .collect()
}

/// The cells of a CSV line; a quoted cell (quotes kept) may hold commas.
fn split(line: &str) -> Vec<String> {
    let mut cells = vec![String::new()];
    let mut quoted = false;
    for ch in line.chars() {
        if ch == ',' && !quoted {
            cells.push(String::new());
            continue;
        }
        quoted ^= ch == '"';
        cells.last_mut().expect("one cell at least").push(ch);
    }
    cells
}

fn shards(dir: &Scratch, n: usize) -> Vec<PathBuf> {
    (1..=n)
        .map(|i| {
            let out = dir.path(&format!("shard-{i}"));
            sweep(&out, &["--shard", &format!("{i}/{n}")]);
            out
        })
        .collect()
}

#[test]
fn three_shards_merged_give_the_unsharded_sweep() {
    let dir = Scratch::new("shard-merge");
    let whole = dir.path("whole");
    sweep(&whole, &[]);
    assert!(
        !whole.join("shard.json").exists(),
        "an unsharded sweep writes what it always wrote"
    );
    let parts = shards(&dir, 3);
    let merged = dir.path("merged");
    let o = merge(
        &[&parts[2], &parts[0], &parts[1]],
        &merged,
        &[], // the order of the folders does not matter
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let whole_csv = read(&whole.join("runs.csv"));
    let merged_csv = read(&merged.join("runs.csv"));
    assert_eq!(merged_csv.lines().count(), 17, "a header and 16 rows");
    assert_eq!(
        merged_csv.lines().next(),
        whole_csv.lines().next(),
        "the same header"
    );
    assert_eq!(
        without_wall_clock(&merged_csv),
        without_wall_clock(&whole_csv),
        "the same rows in the same order (wall-clock columns aside)"
    );
    // Merging copies each shard's rows byte for byte: point k is row k / 3 of shard k % 3 + 1.
    let shard_rows: Vec<Vec<String>> = parts
        .iter()
        .map(|p| {
            read(&p.join("runs.csv"))
                .lines()
                .skip(1)
                .map(String::from)
                .collect()
        })
        .collect();
    assert_eq!(
        shard_rows.iter().map(Vec::len).collect::<Vec<_>>(),
        [6, 5, 5]
    );
    for (k, line) in merged_csv.lines().skip(1).enumerate() {
        assert_eq!(line, shard_rows[k % 3][k / 3], "point {k}");
    }
    // The same plots (a heatmap per controller and outcome for the two axes, and the time to
    // consensus) and the same cells.csv.
    let plots = svg_files(&whole);
    assert_eq!(plots, svg_files(&merged));
    assert_eq!(plots.len(), 2 * 3 + 1, "{plots:?}");
    assert!(plots.contains(&"strict-success-robust-nsb-sensing_delay_ticks-x-noise.svg".into()));
    for plot in plots.iter().map(String::as_str).chain(["cells.csv"]) {
        assert_eq!(
            read(&merged.join(plot)),
            read(&whole.join(plot)),
            "{plot}: the same file"
        );
    }
    let meta: serde_json::Value =
        serde_json::from_str(&read(&parts[1].join("shard.json"))).unwrap();
    assert_eq!(meta["shard"], serde_json::json!({"index": 2, "count": 3}));
    assert_eq!(meta["points"], serde_json::json!([1, 4, 7, 10, 13]));
    assert_eq!(meta["total_points"], 16);
}

#[test]
fn merge_refuses_missing_doubled_and_foreign_shards() {
    let dir = Scratch::new("shard-refuse");
    let parts = shards(&dir, 3);
    let out = dir.path("merged");
    let refused = |o: Output, words: &[&str]| {
        assert_eq!(o.status.code(), Some(2), "refused with exit 2");
        let err = String::from_utf8_lossy(&o.stderr);
        for w in words {
            assert!(err.contains(w), "{w:?} missing from: {err}");
        }
        assert!(!err.contains("panicked"), "{err}");
    };
    refused(
        merge(&[&parts[0], &parts[1]], &out, &[]),
        &["5 of 16 points are missing", "2, 5, 8, 11, 14", "shard 3/3"],
    );
    assert!(
        !out.join("runs.csv").exists(),
        "nothing written on a refusal"
    );
    refused(
        merge(&[&parts[0], &parts[1], &parts[1], &parts[2]], &out, &[]),
        &["point 1 is in two shards", "shard-2"],
    );
    // Shard 3 of a sweep over other noise levels.
    let foreign = dir.path("foreign");
    let other_noise = AXES.replace("--noise 0,0.1", "--noise 0,0.2");
    sweep_over(&other_noise, &foreign, &["--shard", "3/3"]);
    refused(
        merge(&[&parts[0], &parts[1], &foreign], &out, &[]),
        &[
            "is a shard of another sweep",
            "axis noise: [0,0.1] vs [0,0.2]",
        ],
    );
    refused(merge(&[&dir.path("nowhere")], &out, &[]), &["shard.json"]);
    // --allow-missing merges what is there, and says what is not.
    let o = merge(&[&parts[0], &parts[1]], &out, &["--allow-missing"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("merged 11 of 16 points"));
    assert_eq!(read(&out.join("runs.csv")).lines().count(), 12);
}

#[test]
fn bad_shard_specs_exit_2_with_a_clear_message() {
    let dir = Scratch::new("shard-bad");
    let scenario = scenario_path("fig7-modified-swarm");
    let out = dir.path("out");
    let cases = [
        ("3/2", "1 to 2"),
        ("0/0", "at least 1"),
        ("0/3", "1 to 3"),
        ("x", "expected I/N"),
    ];
    for (spec, says) in cases {
        let args = [
            "sweep",
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        let o = world_server(&[&args[..], &["--shard", spec]].concat());
        assert_eq!(o.status.code(), Some(2), "{spec}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("--shard") && err.contains(says),
            "{spec}: {err}"
        );
    }
    assert!(!out.exists(), "nothing ran");
}

/// The shipped job-array script, run as Slurm would run each task (an `srun` stub on PATH
/// stands in for Slurm's), then its merge step.
#[test]
fn the_slurm_script_runs_a_shard_per_task_and_merges_them() {
    let script = root().join("examples/slurm/sweep.sbatch");
    let syntax = Command::new("bash")
        .args(["-n".as_ref(), script.as_os_str()])
        .output();
    let syntax = syntax.unwrap();
    let complaint = String::from_utf8_lossy(&syntax.stderr);
    assert!(syntax.status.success(), "bash -n: {complaint}");

    let dir = Scratch::new("shard-slurm");
    let stubs = dir.path("bin");
    std::fs::create_dir_all(&stubs).unwrap();
    let called = dir.path("srun-called");
    let stub = format!(
        "#!/bin/sh\necho \"$@\" >> '{}'\nwhile [ \"${{1#-}}\" != \"$1\" ]; do shift; done\nexec \"$@\"\n",
        called.display()
    );
    std::fs::write(stubs.join("srun"), stub).unwrap();
    Command::new("chmod")
        .arg("+x")
        .arg(stubs.join("srun"))
        .status()
        .unwrap();
    let path = format!(
        "{}:{}",
        stubs.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = dir.path("sweep");
    let task = |args: &[&str], id: Option<usize>| {
        let mut c = Command::new("bash");
        c.arg(&script).args(args).current_dir(root());
        c.env("PATH", &path)
            .env("WORLD_SERVER", bin("world-server"))
            .env("OUT", &out)
            .env("SWEEP_ARGS", AXES);
        if let Some(id) = id {
            // An array `--array=4-6`: ids need not start at 1.
            c.env("SLURM_ARRAY_TASK_ID", (id + 3).to_string())
                .env("SLURM_ARRAY_TASK_MIN", "4")
                .env("SLURM_ARRAY_TASK_COUNT", "3");
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    for id in 1..=3 {
        task(&[], Some(id));
    }
    assert_eq!(
        read(&called).lines().count(),
        3,
        "each task went through srun"
    );
    for i in 1..=3 {
        let meta = read(&out.join(format!("shard-{i}/shard.json")));
        assert!(meta.contains(&format!("\"index\": {i}")), "{meta}");
    }
    task(&["merge"], None);
    let merged = read(&out.join("merged/runs.csv"));
    assert_eq!(merged.lines().count(), 17, "every point once");
}
