//! The study's folder as a log: `manifest.json` (the flags that decide the runs) and
//! `runs.jsonl`, one finished run per line, appended and flushed as each run ends. A study
//! killed at any point leaves at worst one half-written last line, which [`RunLog::open`]
//! drops; the runs before it are kept and not run again.

use super::{Manifest, StudyError, StudyRun};
use std::fs::{File, OpenOptions};
use std::io::Write as _;
use std::path::Path;
use std::sync::Mutex;

pub const MANIFEST: &str = "manifest.json";
pub const RUNS: &str = "runs.jsonl";

/// The open log of a study folder.
pub struct RunLog {
    file: Mutex<File>,
}

impl RunLog {
    /// Opens (or starts) the study in `dir`: refuses a folder holding another study's
    /// manifest; returns the runs already done (whole lines only) and a log to append to.
    pub fn open(dir: &Path, m: &Manifest) -> Result<(RunLog, Vec<StudyRun>), StudyError> {
        let failed = |what: &str, p: &Path, e: std::io::Error| {
            StudyError::Failed(format!("cannot {what} {}: {e}", p.display()))
        };
        std::fs::create_dir_all(dir).map_err(|e| failed("create", dir, e))?;
        let manifest = dir.join(MANIFEST);
        match std::fs::read_to_string(&manifest) {
            Ok(text) => check_same(&text, m, dir)?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                let json = serde_json::to_string_pretty(m).expect("a manifest serialises");
                std::fs::write(&manifest, json + "\n")
                    .map_err(|e| failed("write", &manifest, e))?;
            }
            Err(e) => return Err(failed("read", &manifest, e)),
        }
        let path = dir.join(RUNS);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(failed("read", &path, e)),
        };
        let done = whole_runs(&text);
        // Rewrite the log with the whole lines only, so appends start on a fresh line.
        let kept: String = done
            .iter()
            .map(|r| serde_json::to_string(r).expect("a run serialises") + "\n")
            .collect();
        if kept != text {
            std::fs::write(&path, kept).map_err(|e| failed("write", &path, e))?;
        }
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| failed("open", &path, e))?;
        Ok((
            RunLog {
                file: Mutex::new(file),
            },
            done,
        ))
    }

    /// Appends one finished run as a whole line (one `write` of the line, then a flush).
    pub fn append(&self, r: &StudyRun) -> Result<(), String> {
        let line = serde_json::to_string(r).expect("a run serialises") + "\n";
        let mut f = self.file.lock().expect("no panics hold the lock");
        f.write_all(line.as_bytes())
            .and_then(|()| f.flush())
            .map_err(|e| format!("cannot append to {RUNS}: {e}"))
    }
}

/// The runs of whole, parseable lines, the first of each index (a line cut by a kill is
/// dropped).
fn whole_runs(text: &str) -> Vec<StudyRun> {
    let mut seen = std::collections::HashSet::new();
    text.split_inclusive('\n')
        .filter(|l| l.ends_with('\n'))
        .filter_map(|l| serde_json::from_str::<StudyRun>(l).ok())
        .filter(|r| seen.insert(r.index))
        .collect()
}

/// A folder's manifest must be this study's: the same flags decide the same runs.
fn check_same(text: &str, m: &Manifest, dir: &Path) -> Result<(), StudyError> {
    let theirs: Manifest = serde_json::from_str(text).map_err(|e| {
        StudyError::BadInput(format!(
            "{} is not a study manifest ({e}); use another --out",
            dir.join(MANIFEST).display()
        ))
    })?;
    if &theirs == m {
        return Ok(());
    }
    let (a, b) = (
        serde_json::to_value(&theirs).expect("serialises"),
        serde_json::to_value(m).expect("serialises"),
    );
    let differs: Vec<String> = b
        .as_object()
        .expect("an object")
        .iter()
        .filter(|(k, v)| a.get(k.as_str()) != Some(v))
        .map(|(k, _)| format!("--{}", k.replace('_', "-")))
        .collect();
    Err(StudyError::BadInput(format!(
        "{} holds a study with other flags ({} differ); continue it with its flags, or use another --out",
        dir.display(),
        differs.join(", ")
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(index: usize) -> StudyRun {
        StudyRun {
            index,
            family: "open".into(),
            map: format!("m{index}"),
            controller: "robust-nsb".into(),
            sensing_delay_ms: 50.0,
            loss: 0.1,
            class: "success".into(),
            strict_success: true,
            all_in: true,
            contact: false,
            contacts: 0,
            time_to_consensus: Some(12.345678901234567),
            dropped_commands: 3,
            sim_time: 200.0,
        }
    }

    /// A line cut by a kill is dropped, whole lines kept exactly (floats round-trip), a
    /// repeated index counted once.
    #[test]
    fn whole_lines_survive_a_cut() {
        let line = |i| serde_json::to_string(&run(i)).unwrap() + "\n";
        let cut = &line(2)[..20];
        let text = format!("{}{}{}{cut}", line(0), line(1), line(1));
        let done = whole_runs(&text);
        assert_eq!(done, vec![run(0), run(1)]);
    }
}
