//! `recorder salvage`: rebuilds a complete, indexed file from a recording that was killed
//! (no summary, no footer) or cut off, keeping its metadata, its attachments and every
//! message of every readable chunk, with the original schema and channel ids.
//!
//! Metadata and attachments go first, outside any chunk; a channel is registered just before
//! its first message, so every chunk the salvage writes holds messages and is indexed.

use crate::read::{Ending, McapFile, ReadError};
use crate::writer::{Existing, WriteError, part_path, publish};
use mcap::records::{Metadata, Record};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// What a salvage kept.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Salvaged {
    pub messages: u64,
    pub attachments: usize,
    pub metadata: usize,
    /// How the input ended: `Complete`, or where it was cut off or broken.
    pub ending: Ending,
    /// The file written.
    pub output: PathBuf,
}

impl Salvaged {
    /// The input ended cleanly (it was complete already).
    pub fn complete(&self) -> bool {
        self.ending == Ending::Complete
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SalvageError {
    #[error("{0}")]
    Input(#[from] ReadError),
    #[error("writing {}: {source}", path.display())]
    Output { path: PathBuf, source: WriteError },
}

impl SalvageError {
    /// Bad input or a taken output name (exit 2), rather than a failure to write (exit 1).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            SalvageError::Input(_)
                | SalvageError::Output {
                    source: WriteError::Taken(_) | WriteError::NotAFile { .. },
                    ..
                }
        )
    }
}

type Schema = (String, String, Vec<u8>);

/// Everything worth keeping, in file order.
#[derive(Default)]
struct Kept {
    schemas: BTreeMap<u16, Schema>,
    channels: BTreeMap<u16, mcap::records::Channel>,
    metadata: Vec<Metadata>,
    attachments: Vec<mcap::Attachment<'static>>,
    messages: Vec<(mcap::records::MessageHeader, Vec<u8>)>,
}

impl Kept {
    fn take(&mut self, r: Record<'_>) {
        match r {
            Record::Schema { header, data } => {
                self.schemas.entry(header.id).or_insert((
                    header.name,
                    header.encoding,
                    data.into_owned(),
                ));
            }
            Record::Channel(c) => {
                self.channels.entry(c.id).or_insert(c);
            }
            Record::Message { header, data } => self.messages.push((header, data.into_owned())),
            Record::Metadata(m) => self.metadata.push(m),
            Record::Attachment { header, data, .. } => self.attachments.push(mcap::Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name,
                media_type: header.media_type,
                data: std::borrow::Cow::Owned(data.into_owned()),
            }),
            _ => {}
        }
    }
}

/// Salvages `input` into `output` (refusing to replace an existing `output` unless
/// `existing` says so). A file that is not MCAP at all is an error.
pub fn salvage(input: &Path, output: &Path, existing: Existing) -> Result<Salvaged, SalvageError> {
    let file = McapFile::open(input)?;
    let mut kept = Kept::default();
    let ending = file.walk(|_, r| kept.take(r));
    let out_err = |source| SalvageError::Output {
        path: output.to_path_buf(),
        source,
    };
    crate::writer::check_target(output).map_err(out_err)?;
    if existing == Existing::Refuse && output.exists() {
        return Err(out_err(WriteError::Taken(output.to_path_buf())));
    }
    let part = part_path(output, std::process::id());
    let messages = write(&kept, &part).map_err(|e| {
        let _ = std::fs::remove_file(&part);
        out_err(e)
    })?;
    let output = publish(&part, output, existing).map_err(out_err)?;
    Ok(Salvaged {
        messages,
        attachments: kept.attachments.len(),
        metadata: kept.metadata.len(),
        ending,
        output,
    })
}

/// Writes what was kept; returns the number of messages written.
fn write(kept: &Kept, path: &Path) -> Result<u64, WriteError> {
    let file = std::fs::File::options()
        .write(true)
        .create_new(true)
        .open(path)?;
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .library(concat!(
            "rendezvous-recorder salvage ",
            env!("CARGO_PKG_VERSION")
        ))
        .create(BufWriter::new(file))?;
    for m in &kept.metadata {
        w.write_metadata(m)?;
    }
    for a in &kept.attachments {
        w.attach(a)?;
    }
    let mut registered = std::collections::BTreeSet::new();
    let mut written = 0;
    for (header, data) in &kept.messages {
        let id = header.channel_id;
        if registered.insert(id) {
            let Some(c) = kept.channels.get(&id) else {
                continue;
            };
            if let Some((name, enc, sdata)) = kept.schemas.get(&c.schema_id) {
                w.add_schema_with_id(c.schema_id, name, enc, sdata)?;
            }
            w.add_channel_with_id(id, c.schema_id, &c.topic, &c.message_encoding, &c.metadata)?;
        }
        if kept.channels.contains_key(&id) {
            w.write_to_known_channel(header, data)?;
            written += 1;
        }
    }
    w.finish()?;
    Ok(written)
}
