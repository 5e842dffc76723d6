//! The project's own documentation stays complete and self-contained: README and `docs/`
//! link only to files in the repository, the pages name every scenario key, summary field,
//! mode, controller and circulation rule the code has, and `.gitignore` covers the folders
//! the commands write into.
//!
//! The key and field lists come from the code (the parser's own list of accepted keys, a
//! real summary), so a new key or field fails here until its page describes it.

use rendezvous_engine::scenario::{Overrides, Scenario};
use rendezvous_tests::{load, root, run_in_process};
use serde_json::Value;
use shared_types::{Circulation, ControllerKind, Mode};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn read(rel: &str) -> String {
    let p = root().join(rel);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// README.md and every page of docs/.
fn pages() -> Vec<PathBuf> {
    let mut v = vec![root().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .expect("docs/ exists")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    v.extend(docs);
    v
}

/// Targets of Markdown links and images, `](target)`.
fn link_targets(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        if let Some(end) = rest.find(')') {
            out.push(rest[..end].trim().to_string());
            rest = &rest[end..];
        }
    }
    out
}

#[test]
fn readme_and_docs_link_only_to_files_in_the_repository() {
    let mut missing = Vec::new();
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        let dir = page.parent().unwrap();
        for t in link_targets(&text) {
            if t.contains("://") || t.starts_with("mailto:") || t.starts_with('#') {
                continue;
            }
            let file = t.split('#').next().unwrap();
            let target = dir.join(file);
            let inside = target
                .canonicalize()
                .is_ok_and(|c| c.starts_with(root().canonicalize().unwrap()));
            if !inside {
                missing.push(format!("{}: ({t})", page.display()));
            }
        }
        // The documents docs/ replaces live outside the repository.
        for outside in ["spec", "paper", "notes"].map(|f| format!("{}/{f}/", "shared")) {
            assert!(
                !text.contains(&outside),
                "{} refers to {outside}, which a clone does not have; link the docs/ page",
                page.display()
            );
        }
    }
    assert!(
        missing.is_empty(),
        "links to files not in the repository: {missing:#?}"
    );
}

#[test]
fn docs_pages_exist_and_link_each_other() {
    let readme = read("README.md");
    for page in [
        "docs/scenario-format.md",
        "docs/run-contract.md",
        "docs/controllers.md",
    ] {
        assert!(root().join(page).is_file(), "{page} is missing");
        assert!(
            readme.contains(&format!("({page})")),
            "README does not link {page}"
        );
    }
    let controllers = read("docs/controllers.md");
    assert!(
        controllers.contains("Modified null space strategy to\nsolve consensus problem")
            || controllers.contains("Modified null space strategy to solve consensus problem"),
        "controllers.md cites the paper by its title"
    );
}

/// Whether a page names `key`: as code (`` `key` ``), as the last part of a dotted path
/// (`` `a.key` ``) or as a table header (`[key]`, `[a.key]`, `[[key]]`).
fn names(doc: &str, key: &str) -> bool {
    [
        format!("`{key}`"),
        format!(".{key}`"),
        format!("[{key}]"),
        format!(".{key}]"),
    ]
    .iter()
    .any(|f| doc.contains(f.as_str()))
}

/// All keys of a JSON value, recursively, with list entries and `mode_ticks` entries
/// looked into as well.
fn keys(v: &Value, out: &mut BTreeSet<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                out.insert(k.clone());
                keys(x, out);
            }
        }
        Value::Array(a) => a.iter().for_each(|x| keys(x, out)),
        _ => {}
    }
}

#[test]
fn run_contract_names_every_summary_field() {
    // A swarm with an obstacle, so that no distance is null and every nested object is
    // filled in.
    let ov = Overrides {
        duration: Some(0.5),
        ..Overrides::default()
    };
    let summary = run_in_process(&load("fig5-nsb-swarm", &ov));
    let json = serde_json::to_value(&summary).expect("the summary serialises");
    let mut all = BTreeSet::new();
    keys(&json, &mut all);
    assert!(all.len() > 40, "the summary has its fields: {all:?}");
    let doc = read("docs/run-contract.md");
    let undocumented: Vec<_> = all.iter().filter(|k| !names(&doc, k)).collect();
    assert!(
        undocumented.is_empty(),
        "docs/run-contract.md does not describe these summary fields: {undocumented:?}"
    );
}

/// The keys a table accepts, as the parser lists them when it refuses an unknown one.
fn accepted_keys(text: &str, what: &str) -> Vec<String> {
    let err = match Scenario::parse(text, Path::new("doc-check.toml"), &Overrides::default()) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("{what}: an unknown key was accepted"),
    };
    assert!(err.contains("zz_unknown"), "{what}: unexpected error {err}");
    let listed = err
        .split_once("expected")
        .unwrap_or_else(|| panic!("{what}: the error lists no accepted keys: {err}"))
        .1;
    let names: Vec<String> = listed
        .split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect();
    assert!(!names.is_empty(), "{what}: no keys in {err}");
    names
}

const BASE: &str = r#"name = "doc-check"
#TOP
[world]
bounds = [[0.0, 0.0], [100.0, 100.0]]
duration = 1.0
#WORLD
[robots]
radius = 0.5
safe_distance = 2.0
sensing_range = 4.0
max_speed = 3.0
#ROBOTS
[rendezvous]
point = [50.0, 50.0]
#RENDEZVOUS
[controller]
kind = "nsb"
#CONTROLLER
"#;

#[test]
fn scenario_format_names_every_key_the_parser_accepts() {
    let unknown = "zz_unknown = 1";
    let positions = "positions = [[10.0, 10.0]]";
    let random = "[robots.random]\ncount = 1\nregion = [[0.0, 0.0], [10.0, 10.0]]";
    let base = BASE.replace("#ROBOTS", positions);
    // An unknown key in each table in turn; the parser's refusal lists the keys it accepts.
    let mut cases: Vec<(String, String)> = ["#TOP", "#WORLD", "#RENDEZVOUS", "#CONTROLLER"]
        .iter()
        .map(|m| (m.to_string(), base.replace(m, unknown)))
        .collect();
    cases.push((
        "[robots]".into(),
        BASE.replace("#ROBOTS", &format!("{positions}\n{unknown}")),
    ));
    cases.push((
        "[robots.random]".into(),
        BASE.replace("#ROBOTS", &format!("{random}\n{unknown}")),
    ));
    for obstacle in [
        "kind = \"circle\"\ncenter = [80.0, 80.0]\nradius = 1.0",
        "kind = \"rectangle\"\nmin = [80.0, 80.0]\nmax = [90.0, 90.0]",
        "kind = \"polygon\"\npoints = [[80.0, 80.0], [90.0, 80.0], [85.0, 90.0]]",
    ] {
        cases.push((
            format!("[[obstacles]] {obstacle}"),
            format!("{base}[[obstacles]]\n{obstacle}\n{unknown}\n"),
        ));
    }
    cases.push(("[faults]".into(), format!("{base}[faults]\n{unknown}\n")));
    cases.push((
        "[[faults.robot]]".into(),
        format!("{base}[[faults.robot]]\nid = 0\n{unknown}\n"),
    ));
    cases.push((
        "[[faults.schedule]]".into(),
        format!("{base}[[faults.schedule]]\nfor_s = 1.0\ndrop = 0.5\n{unknown}\n"),
    ));

    let doc = read("docs/scenario-format.md");
    let mut undocumented = BTreeSet::new();
    for (what, text) in &cases {
        for k in accepted_keys(text, what) {
            if !names(&doc, &k) {
                undocumented.insert(format!("{what}: {k}"));
            }
        }
    }
    assert!(
        undocumented.is_empty(),
        "docs/scenario-format.md does not describe these keys: {undocumented:?}"
    );
}

#[test]
fn docs_name_every_mode_controller_and_circulation() {
    let controllers = read("docs/controllers.md");
    let contract = read("docs/run-contract.md");
    let format = read("docs/scenario-format.md");
    for m in Mode::ALL {
        let name = format!("`{}`", m.name());
        assert!(controllers.contains(&name), "controllers.md: mode {name}");
        assert!(contract.contains(&name), "run-contract.md: mode {name}");
    }
    for k in ControllerKind::ALL {
        let name = format!("`{}`", k.name());
        assert!(
            controllers.contains(&name),
            "controllers.md: controller {name}"
        );
        assert!(
            format.contains(&format!("\"{}\"", k.name())),
            "scenario-format.md: controller {name}"
        );
    }
    for c in Circulation::ALL {
        assert!(
            format.contains(&format!("\"{}\"", c.name())),
            "scenario-format.md: circulation {}",
            c.name()
        );
    }
}

#[test]
fn gitignore_covers_the_output_folders() {
    let text = read(".gitignore");
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .collect();
    for dir in ["runs", "maps", "sweeps", "target"] {
        let forms = [
            format!("/{dir}/"),
            format!("/{dir}"),
            format!("{dir}/"),
            dir.to_string(),
        ];
        assert!(
            lines.iter().any(|l| forms.iter().any(|f| f == l)),
            ".gitignore does not cover {dir}/"
        );
    }
    assert!(
        lines.contains(&"*.mcap"),
        ".gitignore does not cover recordings"
    );
}

/// README's paper table says how long each run was; the shipped scenario files are the
/// truth, so every scenario in the table must be quoted with its own `duration`.
#[test]
fn readme_quotes_every_paper_scenarios_own_duration() {
    let readme = read("README.md");
    let section = readme
        .split("## The paper vs this project")
        .nth(1)
        .expect("README has the paper section");
    let start = section.find("| figure |").expect("the paper table");
    let intro = section[..start].replace('\n', " ");
    let table = section[start..].split("\n\n").next().unwrap();
    let names: BTreeSet<&str> = table
        .lines()
        .skip(2)
        .filter_map(|l| l.split('|').nth(2))
        .map(|c| c.trim().trim_matches('`'))
        .collect();
    assert!(names.len() >= 7, "scenarios in the table: {names:?}");
    for name in names {
        let duration = load(name, &Overrides::default()).duration;
        let quoted = format!("`{name}` {duration} s");
        assert!(
            intro.contains(&quoted),
            "README's paper table does not quote {quoted:?} (the file's duration)"
        );
    }
}

/// README's Python section says what the accessors return, as `contract.py` annotates it:
/// a first controller written from README must not die on `.x` of a tuple.
#[test]
fn readme_says_the_python_neighbour_list_holds_tuples() {
    let readme = read("README.md").replace('\n', " ");
    let contract = read("python/rendezvous_agent/contract.py");
    assert!(
        contract.contains("def neighbour_list(self) -> List[Tuple[float, float]]:"),
        "contract.py annotates neighbour_list's type"
    );
    let at = readme
        .find("`.neighbour_list()` (")
        .expect("README describes neighbour_list");
    let said = &readme[at..at + 120];
    assert!(said.contains("`(x, y)` tuples"), "README says: {said}");
}
