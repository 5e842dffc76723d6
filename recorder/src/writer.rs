//! The crash-safe MCAP writer: chunks built whole in memory (`disable_seeking`), flushed at
//! start-up and at least once per second of wall time and of simulated time, so a killed
//! recorder loses at most the last second; `finish` writes the summary and indexes.
//!
//! A recording is written to a part file beside its target ([`part_path`]) and only takes the
//! target's name when it is complete, so a reader never sees a half-written file under the
//! final name, two writers never share a file, and an existing file is replaced only when
//! asked ([`Existing`]).

use mcap::write::{NoSeek, WriteOptions, Writer};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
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
    #[error("{} already exists (pass --force to replace it, or choose another name)", .0.display())]
    Taken(PathBuf),
    #[error("{}: {what}; a recording path must be a regular file or not exist yet", path.display())]
    NotAFile { path: PathBuf, what: &'static str },
    #[error("{} appeared while recording (pass --force to replace it); the recording is kept as {}", target.display(), part.display())]
    Exists { target: PathBuf, part: PathBuf },
}

/// What to do when the target name is taken once the recording is complete.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Existing {
    /// Keep the other file; the recording stays at its part name (an error).
    #[default]
    Refuse,
    /// Replace it (`--force`).
    Replace,
    /// Take the next free `<stem>-<k>.mcap` (default names, unique per run).
    Renumber,
}

/// Where a recording for `target` is written until it is complete: `<target>.<pid>.part`,
/// unique to the writing process.
pub fn part_path(target: &Path, pid: u32) -> PathBuf {
    let mut name = target.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".{pid}.part"));
    target.with_file_name(name)
}

/// `<stem>-<k>.<ext>`, or `target` itself for k = 0.
pub fn numbered(target: &Path, k: u32) -> PathBuf {
    if k == 0 {
        return target.to_path_buf();
    }
    let stem = target.file_stem().unwrap_or_default().to_string_lossy();
    let name = match target.extension() {
        Some(e) => format!("{stem}-{k}.{}", e.to_string_lossy()),
        None => format!("{stem}-{k}"),
    };
    target.with_file_name(name)
}

/// `runs/x-3.mcap` -> (`runs/x.mcap`, 3); a name without a number -> (itself, 0).
fn split_number(target: &Path) -> (PathBuf, u32) {
    let stem = target.file_stem().unwrap_or_default().to_string_lossy();
    let split = stem
        .rsplit_once('-')
        .and_then(|(b, k)| Some((b, k.parse::<u32>().ok()?)));
    let Some((base, k)) = split.filter(|(b, k)| !b.is_empty() && *k > 0) else {
        return (target.to_path_buf(), 0);
    };
    let name = match target.extension() {
        Some(e) => format!("{base}.{}", e.to_string_lossy()),
        None => base.to_string(),
    };
    (target.with_file_name(name), k)
}

/// Refuses a recording path that is anything but a regular file or free: a device, a
/// folder, a pipe or a link to nothing. `--force` once replaced a character device with the
/// recording, and a folder or a dangling link was found only after the whole run.
pub fn check_target(target: &Path) -> Result<(), WriteError> {
    use std::os::unix::fs::FileTypeExt as _;
    let refuse = |what| {
        Err(WriteError::NotAFile {
            path: target.to_path_buf(),
            what,
        })
    };
    let link = match std::fs::symlink_metadata(target) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e.into()),
    };
    let meta = if link.file_type().is_symlink() {
        match std::fs::metadata(target) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return refuse("a symbolic link to nothing (dangling)");
            }
            Err(e) => return Err(e.into()),
        }
    } else {
        link
    };
    let t = meta.file_type();
    if t.is_file() {
        Ok(())
    } else if t.is_dir() {
        refuse("a folder")
    } else if t.is_char_device() || t.is_block_device() {
        refuse("a device")
    } else if t.is_fifo() {
        refuse("a named pipe")
    } else if t.is_socket() {
        refuse("a socket")
    } else {
        refuse("not a regular file")
    }
}

/// Gives the complete file at `part` the name `target` (or a renumbered one) without ever
/// replacing another file unless `existing` says so; returns the name it took.
pub fn publish(part: &Path, target: &Path, existing: Existing) -> Result<PathBuf, WriteError> {
    check_target(target)?;
    if existing == Existing::Replace {
        std::fs::rename(part, target)?;
        return Ok(target.to_path_buf());
    }
    let (base, first) = match existing {
        Existing::Renumber => split_number(target),
        _ => (target.to_path_buf(), 0),
    };
    for k in first..first + 10_000 {
        let name = numbered(&base, k);
        // A hard link fails when the name is taken: no window in which a second writer could
        // be replaced.
        match std::fs::hard_link(part, &name) {
            Ok(()) => {
                std::fs::remove_file(part)?;
                return Ok(name);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                if existing == Existing::Refuse {
                    break;
                }
            }
            Err(e) => return Err(e.into()),
        }
    }
    Err(WriteError::Exists {
        target: target.to_path_buf(),
        part: part.to_path_buf(),
    })
}

pub struct McapSink {
    w: Writer<NoSeek<BufWriter<File>>>,
    file: File,
    target: PathBuf,
    part: PathBuf,
    existing: Existing,
    seq: u32,
    last_flush: Instant,
    last_flush_sim: u64,
    pub messages: u64,
}

impl McapSink {
    /// Opens the part file for `target` (fresh: never one another writer has open).
    pub fn create(target: &Path, existing: Existing) -> Result<Self, WriteError> {
        if let Some(dir) = target.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        check_target(target)?;
        if existing == Existing::Refuse && target.exists() {
            return Err(WriteError::Taken(target.to_path_buf()));
        }
        let part = part_path(target, std::process::id());
        let file = File::options().write(true).create_new(true).open(&part)?;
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
            target: target.to_path_buf(),
            part,
            existing,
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

    /// The file being written until [`finish`](Self::finish) renames it.
    pub fn part(&self) -> &Path {
        &self.part
    }

    /// Writes the summary, then gives the file its name; returns the name and the size.
    pub fn finish(mut self) -> Result<(PathBuf, u64), WriteError> {
        self.w.finish()?;
        drop(self.w);
        let _ = self.file.sync_data();
        let bytes = self.file.metadata().map(|m| m.len()).unwrap_or(0);
        let name = publish(&self.part, &self.target, self.existing)?;
        Ok((name, bytes))
    }
}

/// `log_time` of simulated time `t` seconds.
pub fn log_time(sim_time: f64) -> u64 {
    TIME_BASE_NS + (sim_time.max(0.0) * 1e9).round() as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh folder of this test process, `rdv-NAME-PID` in the temporary folder.
    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("rdv-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// `dir/name`, written with `text`.
    fn file_in(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn renumbering_counts_on_from_the_target_number() {
        assert_eq!(
            split_number(Path::new("runs/sec7-nsb-3.mcap")),
            (PathBuf::from("runs/sec7-nsb.mcap"), 3)
        );
        assert_eq!(
            split_number(Path::new("a.mcap")),
            (PathBuf::from("a.mcap"), 0)
        );
        assert_eq!(
            numbered(Path::new("runs/x.mcap"), 2),
            Path::new("runs/x-2.mcap")
        );
    }

    #[test]
    fn publishing_never_replaces_a_file_unless_asked() {
        let dir = scratch_dir("publish");
        let target = file_in(&dir, "r-1.mcap", "first");
        let part = file_in(&dir, "p", "second");
        assert!(matches!(
            publish(&part, &target, Existing::Refuse),
            Err(WriteError::Exists { .. })
        ));
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "first");
        let got = publish(&part, &target, Existing::Renumber).unwrap();
        assert_eq!(got, dir.join("r-2.mcap"));
        assert_eq!(std::fs::read_to_string(&got).unwrap(), "second");
        assert!(!part.exists());
        std::fs::write(&part, "third").unwrap();
        publish(&part, &target, Existing::Replace).unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "third");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_recording_path_is_a_regular_file_or_free() {
        let dir = scratch_dir("target");
        let file = file_in(&dir, "f.mcap", "x");
        let dangling = dir.join("dangling.mcap");
        std::os::unix::fs::symlink(dir.join("nothing"), &dangling).unwrap();
        let to_file = dir.join("link.mcap");
        std::os::unix::fs::symlink(&file, &to_file).unwrap();
        assert!(check_target(&dir.join("free.mcap")).is_ok());
        assert!(check_target(&file).is_ok());
        assert!(check_target(&to_file).is_ok());
        for (p, what) in [
            (dir.as_path(), "a folder"),
            (Path::new("/dev/null"), "a device"),
            (dangling.as_path(), "dangling"),
        ] {
            let e = check_target(p).expect_err(what).to_string();
            assert!(e.contains(what) && e.contains("regular file"), "{e}");
        }
        // Not even --force replaces a device.
        let part = file_in(&dir, "p", "rec");
        assert!(publish(&part, Path::new("/dev/null"), Existing::Replace).is_err());
        assert!(part.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
