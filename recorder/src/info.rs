//! What the recorder needs to know about a run besides its frames: the static world and the
//! run's settings. The world server writes it as `run.json` in the run directory.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ObstacleInfo {
    Circle {
        center: [f64; 2],
        radius: f64,
    },
    Rectangle {
        min: [f64; 2],
        max: [f64; 2],
        angle: f64,
    },
    Polygon {
        points: Vec<[f64; 2]>,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldInfo {
    pub scenario: String,
    pub description: Option<String>,
    /// Path of the scenario file, and its text (attached to the recording).
    pub scenario_file: Option<String>,
    pub scenario_text: Option<String>,
    pub bounds: [[f64; 2]; 2],
    pub dt: f64,
    pub seed: u64,
    pub robots: usize,
    pub radius: f64,
    pub safe_distance: f64,
    pub sensing_range: f64,
    pub rendezvous: [f64; 2],
    pub reach_radius: f64,
    pub controller: String,
    pub circulation: String,
    pub obstacles: Vec<ObstacleInfo>,
    /// Run settings (agents, mode, run id, ...), written into the MCAP metadata.
    pub settings: BTreeMap<String, String>,
}

/// What a recorder reports when it finishes (`recorder.json`, and the run summary).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RecorderReport {
    pub path: String,
    /// Frames received from the world.
    pub frames: u64,
    /// Frames the recorder never saw because it fell behind (gaps in the tick sequence).
    pub dropped: u64,
    pub messages: u64,
    pub bytes: u64,
    /// The recorder process died before finishing: `path` is the partial file it left,
    /// which `recorder salvage` turns into a complete one.
    #[serde(default)]
    pub died: bool,
    /// The recorder was alive to the end but exited with this code instead of finishing
    /// (it could not write the file, say; its error is on stderr): it did not die.
    #[serde(default)]
    pub failed_exit: Option<i32>,
}

impl RecorderReport {
    /// The end table's line for the recording.
    pub fn table_line(&self) -> String {
        if let Some(code) = self.failed_exit {
            return format!(
                "RECORDER FAILED (exit {code}, its error is above): partial file {} ({:.1} MB)",
                self.path,
                self.bytes as f64 / 1e6
            );
        }
        if self.died {
            return format!(
                "RECORDER DIED: partial file {} ({:.1} MB); recover it with `recorder salvage {} OUT.mcap`",
                self.path,
                self.bytes as f64 / 1e6,
                self.path
            );
        }
        format!(
            "{} ({} frames, {} dropped, {:.1} MB)",
            self.path,
            self.frames,
            self.dropped,
            self.bytes as f64 / 1e6
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_recorder_that_failed_is_not_said_to_have_died() {
        let failed = RecorderReport {
            path: "r.mcap.7.part".into(),
            failed_exit: Some(1),
            ..RecorderReport::default()
        };
        let line = failed.table_line();
        assert!(line.starts_with("RECORDER FAILED (exit 1"), "{line}");
        assert!(!line.contains("DIED"), "{line}");
        let died = RecorderReport {
            died: true,
            ..failed.clone()
        };
        assert!(
            RecorderReport {
                failed_exit: None,
                ..died
            }
            .table_line()
            .starts_with("RECORDER DIED")
        );
        // Reports written before the field existed still read.
        let old: RecorderReport =
            serde_json::from_str(r#"{"path":"a","frames":1,"dropped":0,"messages":2,"bytes":3}"#)
                .unwrap();
        assert_eq!(old.failed_exit, None);
    }
}
