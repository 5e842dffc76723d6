//! The names and places of a run: its id, its directory, its iceoryx2 root, and whether its
//! server still lives. The iceoryx2 services themselves are declared in
//! [`contract`](crate::contract) (feature `ipc`), which builds on these names.
//!
//! Each run has its own id; it becomes the iceoryx2 prefix (`rdv_<id>_`, for `/dev/shm`) and
//! the root path, so two runs, or tests running in parallel, never see each other. The root
//! lies on a memory file system (`/dev/shm/rdv-<id>/`) so that the thousands of small files
//! iceoryx2 creates, and syncs, for a run of hundreds of agents never touch a disk; where
//! `/dev/shm` is not a memory file system it falls back to `/tmp/rdv/<id>/`
//! ([`iox_root_on_memory`] tells which). The root is short on purpose: iceoryx2 puts unix
//! sockets there, whose paths may not exceed 108 bytes. The run directory
//! (`<runs dir>/<id>/`) holds `server.pid`, which agents watch.

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Environment variable that moves every run's directory (default: the temp dir).
pub const RUNS_DIR_ENV: &str = "RENDEZVOUS_RUNS_DIR";

/// A run id: 1 to 24 characters of `[a-z0-9-]`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

impl RunId {
    pub fn parse(s: &str) -> Result<Self, String> {
        if !s.is_empty()
            && s.len() <= 24
            && s.chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-')
        {
            Ok(Self(s.to_string()))
        } else {
            Err(format!(
                "run id {s:?} must be 1 to 24 characters of a-z, 0-9 and '-'"
            ))
        }
    }

    /// A fresh id from the process id and a clock reading (ids only need to be unique).
    pub fn fresh() -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        Self(format!(
            "{:x}-{:x}",
            std::process::id(),
            nanos & 0xff_ffff_ffff
        ))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 prefix of this run's shared-memory objects.
    pub fn prefix(&self) -> String {
        format!("rdv_{}_", self.0.replace('-', "_"))
    }
}

impl fmt::Display for RunId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// Where all runs keep their directories.
pub fn runs_dir() -> PathBuf {
    std::env::var_os(RUNS_DIR_ENV)
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("rendezvous-runs"))
}

pub fn run_dir(run: &RunId) -> PathBuf {
    runs_dir().join(run.as_str())
}

/// The memory file system that holds every run's iceoryx2 root.
const MEMORY_FS: &str = "/dev/shm";

/// The iceoryx2 root path of a run (nodes, static service configs, event sockets):
/// `/dev/shm/rdv-<id>/` on a memory file system, else `/tmp/rdv/<id>/`. The directory's name
/// must not start with the run's prefix (`rdv_<id>_`): iceoryx2 takes every `/dev/shm` entry
/// with that prefix for one of its own objects.
pub fn iox_root(run: &RunId) -> PathBuf {
    if iox_root_on_memory() {
        Path::new(MEMORY_FS).join(format!("rdv-{run}"))
    } else {
        PathBuf::from("/tmp/rdv").join(run.as_str())
    }
}

/// Whether run roots lie on a memory file system (`/dev/shm` is tmpfs or ramfs). Every
/// process of a run asks the same kernel, so all agree on the root. A server should warn
/// when this is false: starting hundreds of agents then syncs thousands of files to disk.
pub fn iox_root_on_memory() -> bool {
    static ON_MEMORY: OnceLock<bool> = OnceLock::new();
    *ON_MEMORY.get_or_init(|| is_memory_fs(Path::new(MEMORY_FS)))
}

fn is_memory_fs(dir: &Path) -> bool {
    const TMPFS_MAGIC: i64 = 0x0102_1994;
    const RAMFS_MAGIC: i64 = 0x8584_58f6;
    let Some(c) = dir.to_str().and_then(|s| std::ffi::CString::new(s).ok()) else {
        return false;
    };
    let mut st: libc::statfs = unsafe { std::mem::zeroed() };
    // SAFETY: `c` is a valid NUL-terminated path and `st` a writable statfs.
    if unsafe { libc::statfs(c.as_ptr(), &mut st) } != 0 {
        return false;
    }
    matches!(st.f_type as i64, TMPFS_MAGIC | RAMFS_MAGIC)
}

pub fn server_pid_file(run: &RunId) -> PathBuf {
    run_dir(run).join("server.pid")
}

/// Whether process `pid` exists (signal 0 probes without sending anything). A refusal
/// (EPERM) means it exists but belongs to another user: alive, so a non-root `clean` never
/// takes a root run's files for a dead one's.
pub fn process_alive(pid: u32) -> bool {
    if pid == 0 || pid > i32::MAX as u32 {
        return false;
    }
    // SAFETY: kill(2) with signal 0 sends nothing; no memory is involved.
    let ok = unsafe { libc::kill(pid as libc::pid_t, 0) } == 0;
    ok || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// The pid in `server.pid` if that server is still running.
pub fn live_server_pid(run: &RunId) -> Option<u32> {
    let pid: u32 = std::fs::read_to_string(server_pid_file(run))
        .ok()?
        .trim()
        .parse()
        .ok()?;
    process_alive(pid).then_some(pid)
}

/// The run's description for the recorder (`run.json` in the run directory).
pub fn run_info_file(run: &RunId) -> PathBuf {
    run_dir(run).join("run.json")
}

/// What the recorder reports when it finishes (`recorder.json` in the run directory).
pub fn recorder_report_file(run: &RunId) -> PathBuf {
    run_dir(run).join("recorder.json")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn processes_alive_and_gone() {
        assert!(process_alive(std::process::id()));
        // pid 1 exists on every Linux host; as a user kill(1, 0) is refused, still alive.
        assert!(process_alive(1));
        assert!(!process_alive(0));
        let mut c = std::process::Command::new("true").spawn().unwrap();
        let gone = c.id();
        c.wait().unwrap();
        assert!(!process_alive(gone));
    }

    #[test]
    fn run_ids() {
        assert!(RunId::parse("abc-12").is_ok());
        assert!(RunId::parse("").is_err());
        assert!(RunId::parse("../x").is_err());
        assert!(RunId::parse("ABC").is_err());
        let a = RunId::fresh();
        assert!(RunId::parse(a.as_str()).is_ok(), "{a}");
        assert_eq!(RunId::parse("a-b").unwrap().prefix(), "rdv_a_b_");
    }

    #[test]
    fn the_root_is_short_and_on_memory_here() {
        let run = RunId::parse("abcdefghijklmnopqrstuvwx").unwrap();
        let root = iox_root(&run);
        // iceoryx2's event sockets are `<root>/<prefix><id>.event`, the id 30-32 digits here.
        let socket = root.join(format!("{}{}.event", run.prefix(), "9".repeat(32)));
        assert!(socket.as_os_str().len() < 108, "{}", socket.display());
        // This machine (and CI) has /dev/shm on tmpfs.
        if is_memory_fs(Path::new("/dev/shm")) {
            assert!(root.starts_with("/dev/shm"));
            let name = root.file_name().unwrap().to_str().unwrap();
            assert!(!name.starts_with(&run.prefix()), "{name}");
        }
        assert!(!is_memory_fs(Path::new("/nonexistent-dir")));
    }
}
