//! Reading recordings without trusting them: every reader (`plot`, `salvage`, `info`) walks a
//! file record by record, knows the byte where it stopped, and turns what it found into an
//! error that names the file and what is wrong. A walk never loops on a bad record: it ends at
//! the first one, so a truncated, corrupt or foreign file costs one pass over its bytes.

use mcap::read::parse_record;
use mcap::records::Record;
use std::path::{Path, PathBuf};

/// What is wrong with a file a reader was given. Every variant is bad input (exit 2).
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not an MCAP file ({why})", path.display())]
    NotMcap { path: PathBuf, why: String },
    #[error("{}: truncated at byte {at} of {size} (the recording was cut off; `recorder salvage` rebuilds a complete file from what it holds)", path.display())]
    Truncated { path: PathBuf, at: u64, size: u64 },
    #[error("{}: corrupt at byte {at}: {what}", path.display())]
    Corrupt {
        path: PathBuf,
        at: u64,
        what: String,
    },
    #[error("{}: missing the {name} attachment (not a rendezvous recording, or cut off before it)", path.display())]
    MissingAttachment { path: PathBuf, name: String },
}

/// How a walk over a file ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Ending {
    /// Footer and closing magic found.
    Complete,
    /// The file stops inside a record (or before the footer) at this byte.
    Truncated { at: u64 },
    /// The record at this byte cannot be parsed or unpacked.
    Corrupt { at: u64, what: String },
}

/// A recording read into memory, its start checked.
pub struct McapFile {
    pub path: PathBuf,
    pub data: Vec<u8>,
}

impl McapFile {
    /// Reads `path`; refuses what is not a regular file (a device or a pipe could be read
    /// without end), an empty file, or one that does not start with the MCAP magic.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let io = |source| ReadError::Io {
            path: path.to_path_buf(),
            source,
        };
        let not = |why: &str| ReadError::NotMcap {
            path: path.to_path_buf(),
            why: why.into(),
        };
        if !std::fs::metadata(path).map_err(io)?.is_file() {
            return Err(not("it is not a regular file"));
        }
        let data = std::fs::read(path).map_err(io)?;
        if data.is_empty() {
            return Err(not("the file is empty"));
        }
        if data.len() < mcap::MAGIC.len() || !data.starts_with(mcap::MAGIC) {
            return Err(not("it does not start with the MCAP magic bytes"));
        }
        Ok(Self {
            path: path.to_path_buf(),
            data,
        })
    }

    /// Calls `f(offset, record)` for every record in file order, the records inside chunks
    /// included (with the offset of their chunk), and says how the file ended.
    pub fn walk(&self, mut f: impl FnMut(u64, Record<'_>)) -> Ending {
        let data = &self.data;
        let mut pos = mcap::MAGIC.len();
        loop {
            let Some((op, body, next)) = frame(data, pos) else {
                return Ending::Truncated { at: pos as u64 };
            };
            let at = pos as u64;
            let record = match parse_record(op, body) {
                Ok(r) => r,
                Err(e) => return corrupt(at, e),
            };
            match record {
                Record::Chunk {
                    header,
                    data: packed,
                } => {
                    let (records, problem) = crate::unpack::chunk_records(&header, &packed);
                    for r in records {
                        f(at, r);
                    }
                    if let Some(what) = problem {
                        return Ending::Corrupt { at, what };
                    }
                }
                Record::Footer(_) => {
                    return if data[next..].starts_with(mcap::MAGIC) {
                        Ending::Complete
                    } else {
                        Ending::Truncated { at: next as u64 }
                    };
                }
                other => f(at, other),
            }
            pos = next;
        }
    }

    /// The error for a walk that did not end cleanly.
    pub fn ending_error(&self, ending: &Ending) -> Option<ReadError> {
        match ending {
            Ending::Complete => None,
            Ending::Truncated { at } => Some(ReadError::Truncated {
                path: self.path.clone(),
                at: *at,
                size: self.data.len() as u64,
            }),
            Ending::Corrupt { at, what } => Some(ReadError::Corrupt {
                path: self.path.clone(),
                at: *at,
                what: what.clone(),
            }),
        }
    }

    pub fn missing(&self, name: &str) -> ReadError {
        ReadError::MissingAttachment {
            path: self.path.clone(),
            name: name.into(),
        }
    }
}

/// The record starting at `pos`: opcode, body and where the next one starts; `None` when
/// the file ends before the record does.
fn frame(data: &[u8], pos: usize) -> Option<(u8, &[u8], usize)> {
    crate::unpack::inner_frame(data, pos)
}

fn corrupt(at: u64, e: mcap::McapError) -> Ending {
    Ending::Corrupt {
        at,
        what: e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(data: Vec<u8>) -> McapFile {
        McapFile {
            path: "t.mcap".into(),
            data,
        }
    }

    fn small_mcap() -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(&mut out)
            .unwrap();
        let ch = w.add_channel(0, "/a", "json", &Default::default()).unwrap();
        for i in 0..10u32 {
            let header = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i,
                log_time: 1_000 + u64::from(i),
                publish_time: 1_000,
            };
            w.write_to_known_channel(&header, b"{}").unwrap();
        }
        w.finish().unwrap();
        drop(w);
        out.into_inner()
    }

    fn messages(f: &McapFile) -> (usize, Ending) {
        let mut n = 0;
        let end = f.walk(|_, r| n += matches!(r, Record::Message { .. }) as usize);
        (n, end)
    }

    #[test]
    fn a_whole_file_walks_to_its_footer() {
        assert_eq!(messages(&file(small_mcap())), (10, Ending::Complete));
    }

    #[test]
    fn every_truncation_ends_the_walk_at_a_byte_inside_the_file() {
        let data = small_mcap();
        for cut in 8..data.len() - 1 {
            let (_, end) = messages(&file(data[..cut].to_vec()));
            match end {
                Ending::Truncated { at } => assert!(at as usize <= cut, "cut {cut}"),
                Ending::Corrupt { .. } => {}
                Ending::Complete => panic!("cut at {cut} read as complete"),
            }
        }
    }

    #[test]
    fn foreign_and_empty_files_are_not_mcap() {
        let dir = std::env::temp_dir().join(format!("rdv-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (name, bytes) in [("empty", &b""[..]), ("hello", &b"hello\n"[..])] {
            let p = dir.join(name);
            std::fs::write(&p, bytes).unwrap();
            let e = McapFile::open(&p).err().expect("refused");
            assert!(matches!(e, ReadError::NotMcap { .. }), "{name}: {e}");
            assert!(e.to_string().contains(name));
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
