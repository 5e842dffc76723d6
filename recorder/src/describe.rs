//! `recorder info`: what a recording holds (time range, messages per topic, chunks,
//! attachments, metadata) and whether the apps can play it ([`crate::check`]).

use crate::check;
use crate::read::{McapFile, ReadError};
use crate::writer::TIME_BASE_NS;
use mcap::records::Record;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

/// The text `recorder info` prints, and what is wrong with the file (empty when nothing).
pub struct Description {
    pub text: String,
    pub problems: Vec<String>,
}

#[derive(Default)]
struct Tally {
    topics: BTreeMap<u16, String>,
    counts: BTreeMap<String, u64>,
    chunks: std::collections::BTreeSet<u64>,
    attachments: Vec<String>,
    metadata: Vec<String>,
    first: Option<u64>,
    last: Option<u64>,
}

impl Tally {
    fn take(&mut self, at: u64, r: Record<'_>) {
        match r {
            Record::Channel(c) => {
                self.topics.insert(c.id, c.topic);
            }
            Record::Message { header, .. } => {
                let topic = self.topics.get(&header.channel_id).cloned();
                *self.counts.entry(topic.unwrap_or_default()).or_default() += 1;
                self.chunks.insert(at);
                let t = header.log_time;
                self.first = Some(self.first.map_or(t, |f| f.min(t)));
                self.last = Some(self.last.map_or(t, |l| l.max(t)));
            }
            Record::Attachment { header, .. } => self.attachments.push(header.name),
            Record::Metadata(m) => self.metadata.push(m.name),
            _ => {}
        }
    }
}

/// Simulated seconds of a log time on the recorder's base.
fn sim(t: u64) -> f64 {
    t.saturating_sub(TIME_BASE_NS) as f64 / 1e9
}

/// Reads `path` whole and describes it; a cut-off or broken file is described up to where
/// it stops, and that is its problem.
pub fn describe(path: &Path) -> Result<Description, ReadError> {
    Ok(describe_file(&McapFile::open(path)?))
}

/// [`describe`] of a file already read (the fuzz harness feeds it bytes).
pub fn describe_file(file: &McapFile) -> Description {
    let path = file.path.as_path();
    let mut tally = Tally::default();
    let ending = file.walk(|at, r| tally.take(at, r));
    let mut problems = Vec::new();
    let mut text = String::new();
    let _ = writeln!(
        text,
        "file      {} ({} bytes)",
        path.display(),
        file.data.len()
    );
    if let (Some(a), Some(b)) = (tally.first, tally.last) {
        let _ = writeln!(
            text,
            "time      {a} .. {b} ns (simulated {:.2} .. {:.2} s)",
            sim(a),
            sim(b)
        );
    }
    for (topic, n) in &tally.counts {
        let _ = writeln!(text, "topic     {topic:<18} {n} messages");
    }
    let _ = writeln!(text, "attached  {}", tally.attachments.join(", "));
    let _ = writeln!(text, "metadata  {}", tally.metadata.join(", "));
    if let Some(e) = file.ending_error(&ending) {
        problems.push(e.to_string());
    } else {
        match check::chunk_indexes(file) {
            Ok(c) => {
                let _ = writeln!(text, "chunks    {c}");
                problems.extend(c.problems());
            }
            Err(e) => problems.push(e.to_string()),
        }
    }
    Description { text, problems }
}
