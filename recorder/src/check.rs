//! The check that a recording plays in Lichtblick and Foxglove: their reader (`@mcap/core`)
//! refuses a chunk without message indexes ("Chunks without message indexes are not
//! currently supported") and takes the summary's start time as the start of the timeline, so
//! a chunk holding only schemas and channels (start time 0) makes the range 1970-2000, "too
//! long to be supported". Legal MCAP, but unplayable: this module finds it, from the summary
//! section as an indexed reader sees it.

use crate::read::McapFile;
use mcap::records::Record;

/// What the summary's chunk indexes say.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChunkCheck {
    pub chunks: usize,
    /// Chunk indexes whose message index offsets are empty (the chunk holds no message).
    pub without_message_index: Vec<u64>,
    /// Where an indexed reader's timeline starts (the earliest start time of the statistics
    /// and the chunk indexes), and the first message's log time in the file.
    pub stats_start: u64,
    pub first_message: Option<u64>,
}

impl ChunkCheck {
    pub fn problems(&self) -> Vec<String> {
        let mut out = Vec::new();
        if !self.without_message_index.is_empty() {
            out.push(format!(
                "{} of {} chunks have no message index (chunks at bytes {:?}): Lichtblick and Foxglove refuse such chunks",
                self.without_message_index.len(),
                self.chunks,
                self.without_message_index
            ));
        }
        if Some(self.stats_start) != self.first_message {
            out.push(format!(
                "the file's start time ({} ns) is not its first message's log time ({})",
                self.stats_start,
                self.first_message
                    .map_or("no message".to_string(), |t| format!("{t} ns"))
            ));
        }
        out
    }
}

impl std::fmt::Display for ChunkCheck {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} chunks, {} with message indexes; start time {} ns = first message {}",
            self.chunks,
            self.chunks - self.without_message_index.len(),
            self.stats_start,
            if Some(self.stats_start) == self.first_message {
                "yes"
            } else {
                "NO"
            }
        )
    }
}

/// Why a file's chunk indexes could not be checked.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    #[error("cannot read the summary section: {0}")]
    Summary(#[from] mcap::McapError),
    /// A cut-off file: run `recorder salvage` first.
    #[error("the file has no summary section")]
    NoSummary,
}

/// Checks a complete file's summary section; `Err` when it has none (a cut-off file: run
/// `recorder salvage` first).
pub fn chunk_indexes(file: &McapFile) -> Result<ChunkCheck, CheckError> {
    let summary = mcap::Summary::read(&file.data)?.ok_or(CheckError::NoSummary)?;
    let without_message_index = summary
        .chunk_indexes
        .iter()
        .filter(|c| c.message_index_offsets.is_empty())
        .map(|c| c.chunk_start_offset)
        .collect();
    let mut first_message = None;
    file.walk(|_, r| {
        if let Record::Message { header, .. } = r {
            first_message =
                Some(first_message.map_or(header.log_time, |t: u64| t.min(header.log_time)));
        }
    });
    Ok(ChunkCheck {
        chunks: summary.chunk_indexes.len(),
        without_message_index,
        stats_start: summary
            .chunk_indexes
            .iter()
            .map(|c| c.message_start_time)
            .chain(summary.stats.map(|s| s.message_start_time))
            .min()
            .unwrap_or(0),
        first_message,
    })
}
