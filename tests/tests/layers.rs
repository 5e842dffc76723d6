//! The layering ARCHITECTURE.md states, checked from the code: inside every crate the
//! top-level modules form layers, and a module uses only modules of the layers below it (no
//! import circles, no arrow up). The rule is read from ARCHITECTURE.md's "Layers" section, so
//! the document and the check cannot drift apart. Also: nothing in the repository cites the
//! founders' `shared/` folder, which a clone does not have, except the tests that open the
//! Lichtblick bundle.

use rendezvous_tests::root;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// One crate's layers as ARCHITECTURE.md states them, top first.
struct Layers {
    krate: String,
    src: PathBuf,
    levels: Vec<BTreeSet<String>>,
}

impl Layers {
    fn level_of(&self, module: &str) -> Option<usize> {
        self.levels.iter().position(|l| l.contains(module))
    }
}

/// Parses lines such as
/// `` - `recorder` (`recorder/src`): `live`, `plot` > `recording` > `writer` ``.
fn stated_layers() -> Vec<Layers> {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let section = text
        .split("\n## Layers")
        .nth(1)
        .expect("ARCHITECTURE.md has a '## Layers' section");
    let section = section.split("\n## ").next().unwrap();
    let mut out = Vec::new();
    for line in section.lines().filter(|l| l.starts_with("- `")) {
        let (head, rule) = line
            .split_once("):")
            .expect("a layer line is `- `crate` (`dir`): ...`");
        let krate = head
            .trim_start_matches("- `")
            .split('`')
            .next()
            .unwrap()
            .to_string();
        let src = head.split("(`").nth(1).unwrap().trim_end_matches('`');
        let levels = rule
            .split('>')
            .map(|level| {
                level
                    .split(',')
                    .map(|m| m.trim().trim_matches('`').to_string())
                    .collect()
            })
            .collect();
        out.push(Layers {
            krate,
            src: root().join(src),
            levels,
        });
    }
    out
}

/// A crate's top-level modules (files and folders beside `lib.rs`) and their source files.
fn top_modules(src: &Path) -> BTreeMap<String, Vec<PathBuf>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(src).unwrap().flatten() {
        let path = e.path();
        let name = e.file_name().to_string_lossy().to_string();
        if name == "lib.rs" || name == "main.rs" || name == "bin" {
            continue;
        }
        if let Some(module) = name.strip_suffix(".rs") {
            out.insert(module.to_string(), vec![path]);
        } else if path.is_dir() {
            out.insert(name, rust_files(&path));
        }
    }
    out
}

fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out
}

/// Names the crate root re-exports (`pub use module::{A, B};`), mapped to their module, so
/// that `crate::A` counts as a use of `module`.
fn root_reexports(src: &Path) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let Ok(lib) = std::fs::read_to_string(src.join("lib.rs")) else {
        return out;
    };
    for stmt in lib.split(';') {
        let Some(rest) = stmt.trim().strip_prefix("pub use ") else {
            continue;
        };
        let Some((module, names)) = rest.split_once("::") else {
            continue;
        };
        for n in names.split(|c: char| !(c.is_alphanumeric() || c == '_')) {
            if !n.is_empty() {
                out.insert(n.to_string(), module.to_string());
            }
        }
    }
    out
}

/// The identifiers that follow `prefix` in `line` (`crate::a`, `crate::{a, b}`).
fn paths_after(line: &str, prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (i, _) in line.match_indices(prefix) {
        let before = line[..i].chars().last();
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let rest = &line[i + prefix.len()..];
        let group = match rest.strip_prefix('{') {
            Some(g) => g.split('}').next().unwrap_or(""),
            None => rest,
        };
        let names: Vec<&str> = if rest.starts_with('{') {
            group.split(',').collect()
        } else {
            vec![group]
        };
        for n in names {
            let ident: String = n
                .trim()
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !ident.is_empty() {
                out.push(ident);
            }
        }
    }
    out
}

/// Every use of another top-level module in `file`, as (module, line number). Comments and
/// the unit tests at the end of a file (`#[cfg(test)]`) are not part of the layering.
fn uses(file: &Path, at_top: bool, reexports: &BTreeMap<String, String>) -> Vec<(String, usize)> {
    let text = std::fs::read_to_string(file).unwrap();
    let code = text.split("#[cfg(test)]").next().unwrap();
    let mut out = Vec::new();
    for (n, line) in code.lines().enumerate() {
        let line = line.trim();
        if line.starts_with("//") {
            continue;
        }
        let mut names = paths_after(line, "crate::");
        if at_top {
            names.extend(paths_after(line, "super::"));
        }
        for name in names {
            let module = reexports.get(&name).cloned().unwrap_or(name);
            out.push((module, n + 1));
        }
    }
    out
}

#[test]
fn every_crate_is_layered_as_architecture_md_states() {
    let stated = stated_layers();
    let crates: BTreeSet<&str> = stated.iter().map(|l| l.krate.as_str()).collect();
    for expected in [
        "shared-types",
        "robot-agent",
        "recorder",
        "rendezvous-engine",
        "rendezvous-lab",
        "world-server",
    ] {
        assert!(
            crates.contains(expected),
            "ARCHITECTURE.md states no layers for {expected}"
        );
    }
    let mut wrong = Vec::new();
    for layers in &stated {
        let modules = top_modules(&layers.src);
        let reexports = root_reexports(&layers.src);
        for m in modules.keys() {
            if layers.level_of(m).is_none() {
                wrong.push(format!("{}: module `{m}` is in no layer", layers.krate));
            }
        }
        for (module, files) in &modules {
            let Some(level) = layers.level_of(module) else {
                continue;
            };
            for file in files {
                let at_top = file.parent() == Some(layers.src.as_path())
                    || (file.file_name().is_some_and(|f| f == "mod.rs")
                        && file.parent().and_then(Path::parent) == Some(layers.src.as_path()));
                for (used, line) in uses(file, at_top, &reexports) {
                    if used == *module || !modules.contains_key(&used) {
                        continue;
                    }
                    let below = layers.level_of(&used).is_some_and(|l| l > level);
                    if !below {
                        wrong.push(format!(
                            "{}:{line}: `{module}` uses `{used}`, which is not in a layer below it",
                            file.strip_prefix(root()).unwrap_or(file).display()
                        ));
                    }
                }
            }
        }
    }
    assert!(wrong.is_empty(), "layering broken:\n{}", wrong.join("\n"));
}

#[test]
fn the_layer_check_sees_an_arrow_up() {
    // The parser the check rests on: a use of `crate::a` and a group `crate::{b, c}` are both
    // seen, and a word that only ends in `crate::` is not.
    assert_eq!(paths_after("use crate::sim::x;", "crate::"), ["sim"]);
    assert_eq!(
        paths_after("use crate::{geometry::A, rng};", "crate::"),
        ["geometry", "rng"]
    );
    assert!(paths_after("use mycrate::x;", "crate::").is_empty());
}

/// The founders' folders a clone does not have (spelled in pieces so this file does not
/// match itself).
fn outside_folders() -> Vec<String> {
    ["spec", "paper", "notes", "tools"]
        .iter()
        .map(|f| format!("{}/{f}/", "shared"))
        .collect()
}

fn tracked_files() -> Vec<PathBuf> {
    let out = std::process::Command::new("git")
        .args(["ls-files"])
        .current_dir(root())
        .output()
        .expect("git ls-files");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| root().join(l))
        .collect()
}

#[test]
fn nothing_in_the_repository_cites_the_founders_shared_folder() {
    let mut cited = Vec::new();
    for file in tracked_files() {
        let ext = file.extension().and_then(|e| e.to_str()).unwrap_or("");
        if !["rs", "md", "toml", "py", "sh", "sbatch"].contains(&ext) {
            continue;
        }
        let Ok(text) = std::fs::read_to_string(&file) else {
            continue;
        };
        for folder in outside_folders() {
            if text.contains(&folder) {
                cited.push(format!("{} cites {folder}", file.display()));
            }
        }
    }
    assert!(cited.is_empty(), "a clone has no shared/: {cited:#?}");
}
