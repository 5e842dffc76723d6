//! `world-server study robustness`: the cells, the heatmaps, and a folder that a killed study
//! continues without redoing finished runs, ending with the outputs of an uninterrupted one.

use rendezvous_tests::{Scratch, stderr, stdout, succeed, tool, wait_until, world_server};
use std::path::Path;
use std::time::Duration;

/// 2 families x 2 maps x 2 controllers x 2 delays x 2 losses.
const RUNS: usize = 32;

fn study_args(out: &Path) -> Vec<String> {
    [
        "study",
        "robustness",
        "--families",
        "open,crowd",
        "--controllers",
        "robust-nsb,orca",
        "--sensing-delay-ms",
        "0,50",
        "--loss",
        "0,0.3",
        "--count",
        "2",
        "--duration",
        "15",
        "--jobs",
        "1",
        "--quiet",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([out.display().to_string()])
    .collect()
}

fn lines(p: &Path) -> usize {
    std::fs::read_to_string(p).map_or(0, |t| t.matches('\n').count())
}

#[test]
fn a_killed_study_resumes_to_the_uninterrupted_results() {
    let dir = Scratch::new("study");
    let whole = dir.path("whole");
    let out = succeed(tool("world-server").args(study_args(&whole)));
    assert!(stdout(&out).contains(&format!("{RUNS} runs (0 found done, {RUNS} run now")));
    for f in ["cells.csv", "runs.csv", "study.json", "manifest.json"] {
        assert!(whole.join(f).is_file(), "{f}");
    }
    for c in ["robust-nsb", "orca"] {
        let svg = std::fs::read_to_string(whole.join(format!("strict-success-{c}.svg"))).unwrap();
        assert!(svg.contains(&format!("{c}: strict success")), "{svg}");
        assert_eq!(svg.matches("<rect x=").count(), 4, "2 delays x 2 losses");
        assert!(svg.contains('%'), "the shares are written in the cells");
    }
    let cells = std::fs::read_to_string(whole.join("cells.csv")).unwrap();
    assert!(cells.starts_with(
        "controller,family,sensing_delay_ms,loss,runs,strict_success,all_in,contact,contacts"
    ));
    // 2 controllers x (2 families + all) x 2 x 2 cells; 2 runs (maps) per family cell, 4 over all.
    assert_eq!(cells.lines().count(), 1 + 2 * 3 * 2 * 2);
    assert!(
        cells.lines().any(|l| l.starts_with("orca,all,50,0.3,4,")),
        "{cells}"
    );

    // Killed after a few runs, then started again with the same flags.
    let part = dir.path("part");
    let log = part.join("runs.jsonl");
    let mut child = tool("world-server")
        .args(study_args(&part))
        .spawn()
        .unwrap();
    let started = wait_until(Duration::from_secs(120), || lines(&log) >= 5);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(started, "no runs logged within 120 s");
    let done = lines(&log);
    assert!(done < RUNS, "killed before the end ({done} done)");
    let again = succeed(tool("world-server").args(study_args(&part)));
    let said = stdout(&again);
    assert!(
        said.contains(&format!(
            "{RUNS} runs ({done} found done, {} run now",
            RUNS - done
        )),
        "{said}"
    );
    assert_eq!(lines(&log), RUNS, "each run logged once");
    for f in [
        "cells.csv",
        "runs.csv",
        "strict-success-orca.svg",
        "study.json",
    ] {
        assert_eq!(
            std::fs::read_to_string(part.join(f)).unwrap(),
            std::fs::read_to_string(whole.join(f)).unwrap(),
            "{f} of the resumed study"
        );
    }
    // A finished folder runs nothing more.
    let third = succeed(tool("world-server").args(study_args(&part)));
    assert!(stdout(&third).contains(&format!("({RUNS} found done, 0 run now")));
}

#[test]
fn a_folder_of_another_study_and_bad_flags_are_refused() {
    let dir = Scratch::new("study-refusals");
    let out = dir.path("s");
    let mut args = study_args(&out);
    args.iter_mut()
        .filter(|a| *a == "0,0.3")
        .for_each(|a| *a = "0.1".into());
    args.iter_mut()
        .filter(|a| *a == "open,crowd")
        .for_each(|a| *a = "open".into());
    args.iter_mut()
        .filter(|a| *a == "robust-nsb,orca")
        .for_each(|a| *a = "orca".into());
    args.iter_mut()
        .filter(|a| *a == "0,50")
        .for_each(|a| *a = "0".into());
    succeed(tool("world-server").args(&args));
    let mut other = args.clone();
    other
        .iter_mut()
        .filter(|a| *a == "0.1")
        .for_each(|a| *a = "0.2".into());
    let refused = world_server(&other);
    assert_eq!(refused.status.code(), Some(2));
    assert!(
        stderr(&refused).contains("--loss differ"),
        "{}",
        stderr(&refused)
    );
    for (flag, value, says) in [
        ("--loss", "0.9", "not a loss rate"),
        ("--sensing-delay-ms", "15", "whole number of ticks"),
        ("--controllers", "warp", "unknown controller"),
    ] {
        let bad_dir = dir.path(&format!("bad{}", flag.len()));
        let mut a = study_args(&bad_dir);
        let k = a.iter().position(|x| x == flag).unwrap();
        a[k + 1] = value.into();
        let o = world_server(&a);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}");
        assert!(stderr(&o).contains(says), "{flag} {value}: {}", stderr(&o));
        assert!(!bad_dir.join("runs.jsonl").exists(), "nothing run");
    }
}
