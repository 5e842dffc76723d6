//! The crash-safe MCAP writer: chunks built whole in memory (`disable_seeking`), flushed at
//! start-up and at least once per second of wall time and of simulated time, so a killed
//! recorder loses at most the last second; `finish` writes the summary and indexes.

use mcap::write::{NoSeek, WriteOptions, Writer};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::time::{Duration, Instant};

/// Every timestamp is this base plus simulated time, so two runs give the same times.
pub const TIME_BASE_NS: u64 = 946_684_800 * 1_000_000_000; // 2000-01-01T00:00:00Z

/// How much may be lost on a crash.
const FLUSH_EVERY: Duration = Duration::from_secs(1);
const FLUSH_EVERY_SIM_NS: u64 = 1_000_000_000;

#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
}

pub struct McapSink {
    w: Writer<NoSeek<BufWriter<File>>>,
    file: File,
    seq: u32,
    last_flush: Instant,
    last_flush_sim: u64,
    pub messages: u64,
}

impl McapSink {
    pub fn create(path: &Path) -> Result<Self, WriteError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        let file = File::create(path)?;
        let sync = file.try_clone()?;
        let w = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(1 << 20))
            .disable_seeking(true)
            // Single-threaded compression keeps files byte-for-byte reproducible.
            .compression_threads(0)
            .library(concat!("rendezvous-recorder ", env!("CARGO_PKG_VERSION")))
            .create(NoSeek::new(BufWriter::new(file)))?;
        Ok(Self {
            w,
            file: sync,
            seq: 0,
            last_flush: Instant::now(),
            last_flush_sim: 0,
            messages: 0,
        })
    }

    /// Registers a channel with its schema; call for every channel before the first flush.
    pub fn channel(
        &mut self,
        topic: &str,
        schema: Option<(&str, &str, &[u8])>,
        message_encoding: &str,
    ) -> Result<u16, WriteError> {
        let schema_id = match schema {
            Some((name, encoding, data)) => self.w.add_schema(name, encoding, data)?,
            None => 0,
        };
        Ok(self
            .w
            .add_channel(schema_id, topic, message_encoding, &BTreeMap::new())?)
    }

    pub fn write(&mut self, channel: u16, log_time: u64, data: &[u8]) -> Result<(), WriteError> {
        self.seq = self.seq.wrapping_add(1);
        self.w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: self.seq,
                log_time,
                publish_time: log_time,
            },
            data,
        )?;
        self.messages += 1;
        Ok(())
    }

    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), WriteError> {
        Ok(self.w.write_metadata(&mcap::records::Metadata {
            name: name.into(),
            metadata: entries,
        })?)
    }

    pub fn attach(&mut self, name: &str, media_type: &str, data: &[u8]) -> Result<(), WriteError> {
        Ok(self.w.attach(&mcap::Attachment {
            log_time: TIME_BASE_NS,
            create_time: TIME_BASE_NS,
            name: name.into(),
            media_type: media_type.into(),
            data: std::borrow::Cow::Borrowed(data),
        })?)
    }

    /// Closes the current chunk and pushes it to the disk.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        self.w.flush()?;
        let _ = self.file.sync_data();
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Flushes when a second of wall time or of simulated time has passed since the last one.
    pub fn maybe_flush(&mut self, sim_ns: u64) -> Result<(), WriteError> {
        if self.last_flush.elapsed() >= FLUSH_EVERY
            || sim_ns >= self.last_flush_sim + FLUSH_EVERY_SIM_NS
        {
            self.last_flush_sim = sim_ns;
            self.flush()?;
        }
        Ok(())
    }

    pub fn finish(mut self) -> Result<u64, WriteError> {
        self.w.finish()?;
        drop(self.w);
        Ok(self.file.metadata().map(|m| m.len()).unwrap_or(0))
    }
}

/// `log_time` of simulated time `t` seconds.
pub fn log_time(sim_time: f64) -> u64 {
    TIME_BASE_NS + (sim_time.max(0.0) * 1e9).round() as u64
}
