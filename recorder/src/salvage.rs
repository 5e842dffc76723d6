//! `recorder salvage`: rebuilds a complete, indexed file from a recording that was killed
//! (no summary, no footer), keeping every message of every complete chunk.

use crate::writer::WriteError;
use mcap::read::Options;
use std::io::BufWriter;
use std::path::Path;

/// What a salvage kept.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Salvaged {
    pub messages: u64,
    /// The input ended cleanly (it was complete already) rather than in a broken record.
    pub complete: bool,
}

pub fn salvage(input: &Path, output: &Path) -> Result<Salvaged, WriteError> {
    let data = std::fs::read(input)?;
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .library(concat!(
            "rendezvous-recorder salvage ",
            env!("CARGO_PKG_VERSION")
        ))
        .create(BufWriter::new(std::fs::File::create(output)?))?;
    let mut messages = 0;
    let mut complete = true;
    for m in mcap::MessageStream::new_with_options(&data, Options::IgnoreEndMagic.into())? {
        match m {
            Ok(m) => {
                w.write(&m)?;
                messages += 1;
            }
            Err(_) => {
                complete = false;
                break;
            }
        }
    }
    w.finish()?;
    Ok(Salvaged { messages, complete })
}
