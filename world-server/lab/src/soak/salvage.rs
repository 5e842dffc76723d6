//! The recorder's partial file after its death: `recorder salvage` run on it as a user
//! would, and the simulated time of the last message the salvaged file holds.

use std::path::{Path, PathBuf};
use std::process::Command;

/// What salvaging the partial recording gave.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Salvaged {
    pub partial: PathBuf,
    pub output: PathBuf,
    /// Simulated seconds of the last message in the salvaged file.
    pub last_message_s: f64,
    pub messages: u64,
}

/// Runs `recorder salvage PARTIAL OUTPUT --force` and reads the output's messages.
pub fn salvage(recorder: &Path, partial: &Path, output: &Path) -> Result<Salvaged, String> {
    let out = Command::new(recorder)
        .arg("salvage")
        .arg(partial)
        .arg(output)
        .arg("--force")
        .output()
        .map_err(|e| format!("cannot start {}: {e}", recorder.display()))?;
    if !out.status.success() {
        return Err(format!(
            "`recorder salvage {}` failed ({}): {}",
            partial.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    let file = recorder::read::McapFile::open(output).map_err(|e| e.to_string())?;
    let (mut last, mut messages) = (None::<u64>, 0);
    let ending = file.walk(|_, r| {
        if let mcap::records::Record::Message { header, .. } = r {
            messages += 1;
            last = Some(last.map_or(header.log_time, |l| l.max(header.log_time)));
        }
    });
    if let Some(e) = file.ending_error(&ending) {
        return Err(format!("the salvaged file does not read whole: {e}"));
    }
    let last = last.ok_or("the salvaged file holds no message")?;
    Ok(Salvaged {
        partial: partial.to_path_buf(),
        output: output.to_path_buf(),
        last_message_s: last.saturating_sub(recorder::writer::TIME_BASE_NS) as f64 / 1e9,
        messages,
    })
}
