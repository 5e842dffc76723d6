//! The folder `world-server maps --out` writes into: refused when it holds something, unless
//! `--force`, which first removes the map files and benchmark results of an earlier set so
//! two seeds never mix in one folder.

use std::path::{Path, PathBuf};

/// The benchmark's default output folder inside a maps folder (`benchmark DIR`).
const BENCHMARK_DIR: &str = "benchmark";

/// What an earlier `maps` (and `benchmark`) left in a folder, and what else is there.
struct Contents {
    replaceable: Vec<PathBuf>,
    other: Vec<String>,
}

/// A file `maps` writes: `map-NNN.toml` (family `open`) or `<family>-NNN.toml`.
fn is_map_file(name: &str) -> bool {
    let families = rendezvous_lab::maps::families::Family::ALL.map(|f| f.name());
    std::iter::once("map")
        .chain(families)
        .filter_map(|prefix| name.strip_prefix(prefix)?.strip_prefix('-'))
        .filter_map(|rest| rest.strip_suffix(".toml"))
        .any(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}

fn contents(dir: &Path) -> std::io::Result<Contents> {
    let mut c = Contents {
        replaceable: Vec::new(),
        other: Vec::new(),
    };
    let mut entries: Vec<_> = std::fs::read_dir(dir)?.collect::<Result<_, _>>()?;
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let name = e.file_name().to_string_lossy().into_owned();
        if is_map_file(&name) || name == BENCHMARK_DIR {
            c.replaceable.push(e.path());
        } else {
            c.other.push(name);
        }
    }
    Ok(c)
}

/// Up to five names and a count of the rest.
fn some_names(names: &[String]) -> String {
    let mut s = names.iter().take(5).cloned().collect::<Vec<_>>().join(", ");
    if names.len() > 5 {
        s += &format!(" and {} more", names.len() - 5);
    }
    s
}

/// Makes `dir` ready for a new map set, or says (as bad input) why it is not.
pub fn prepare(dir: &Path, force: bool) -> Result<(), String> {
    if !dir.exists() {
        return Ok(());
    }
    let c = contents(dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
    if c.replaceable.is_empty() && c.other.is_empty() {
        return Ok(());
    }
    if !c.other.is_empty() {
        return Err(format!(
            "{} is not empty (it holds {}); --force replaces only map files and benchmark \
             results, so choose an empty or new folder",
            dir.display(),
            some_names(&c.other)
        ));
    }
    if !force {
        let names: Vec<String> = c
            .replaceable
            .iter()
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect();
        return Err(format!(
            "{} is not empty (it holds {} from an earlier map set: {}); --force replaces them",
            dir.display(),
            names.len(),
            some_names(&names)
        ));
    }
    for p in &c.replaceable {
        let removed = if p.is_dir() {
            std::fs::remove_dir_all(p)
        } else {
            std::fs::remove_file(p)
        };
        removed.map_err(|e| format!("cannot remove {}: {e}", p.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::is_map_file;

    #[test]
    fn only_map_files_are_replaceable() {
        assert!(is_map_file("map-000.toml"));
        assert!(is_map_file("map-12345.toml"));
        assert!(is_map_file("narrow-007.toml"));
        assert!(!is_map_file("notes-007.toml"));
        assert!(!is_map_file("map-.toml"));
        assert!(!is_map_file("map-01.toml.bak"));
        assert!(!is_map_file("mine.toml"));
    }
}
