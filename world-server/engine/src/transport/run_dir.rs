//! Run directories and their shared memory: creation, the stale-run sweep that every start
//! does, and `world-server clean`.

use shared_types::services::{self, RunId};
use std::path::PathBuf;

/// What a sweep removed.
#[derive(Debug, Default)]
pub struct StaleRuns {
    pub runs: Vec<String>,
    pub shm_files: usize,
}

/// Removes every run directory whose server is no longer alive, with its `/dev/shm` objects.
/// Runs of live servers (other tests, other users' runs) are left alone.
pub fn sweep_stale() -> StaleRuns {
    let mut swept = StaleRuns::default();
    let Ok(entries) = std::fs::read_dir(services::runs_dir()) else {
        return swept;
    };
    for e in entries.flatten() {
        let Some(name) = e.file_name().to_str().map(str::to_string) else {
            continue;
        };
        let Ok(run) = RunId::parse(&name) else {
            continue;
        };
        if services::live_server_pid(&run).is_some() {
            continue;
        }
        // A directory without a pid file may be a server that is starting: only sweep it
        // once it is older than a few seconds.
        let pid_missing = !services::server_pid_file(&run).exists();
        let young = e
            .metadata()
            .ok()
            .and_then(|m| m.modified().ok())
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age.as_secs() < 10);
        if pid_missing && young {
            continue;
        }
        swept.shm_files += remove_run(&run);
        swept.runs.push(name);
    }
    swept
}

/// A run's directory with its `server.pid`; dropping it removes the directory, the
/// iceoryx2 root and the run's shared memory (after every process of the run is gone).
pub struct RunDir(RunId);

impl RunDir {
    pub fn create(run: &RunId) -> Result<Self, String> {
        let dir = services::run_dir(run);
        std::fs::create_dir_all(&dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        std::fs::write(
            services::server_pid_file(run),
            std::process::id().to_string(),
        )
        .map_err(|e| format!("cannot write server.pid: {e}"))?;
        Ok(Self(run.clone()))
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        remove_run(&self.0);
    }
}

/// Removes a run's directory and shared-memory objects; returns how many shm files went.
pub fn remove_run(run: &RunId) -> usize {
    let _ = std::fs::remove_dir_all(services::run_dir(run));
    let _ = std::fs::remove_dir_all(services::iox_root(run));
    remove_shm(&run.prefix())
}

fn remove_shm(prefix: &str) -> usize {
    let mut n = 0;
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if e.file_name()
                .to_str()
                .is_some_and(|f| f.starts_with(prefix))
                && std::fs::remove_file(e.path()).is_ok()
            {
                n += 1;
            }
        }
    }
    n
}

/// The `/dev/shm` objects and run-directory files of a run that exist now (for tests and
/// `clean`).
pub fn leftovers(run: &RunId) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let prefix = run.prefix();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        out.extend(
            entries
                .flatten()
                .filter(|e| {
                    e.file_name()
                        .to_str()
                        .is_some_and(|f| f.starts_with(&prefix))
                })
                .map(|e| e.path()),
        );
    }
    for dir in [services::run_dir(run), services::iox_root(run)] {
        if dir.exists() {
            out.push(dir);
        }
    }
    out
}

/// Raises the soft open-file limit to the hard limit: a server with hundreds of agents holds
/// thousands of descriptors (about 8 per agent).
pub fn raise_fd_limit() {
    unsafe {
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) == 0 && lim.rlim_cur < lim.rlim_max {
            lim.rlim_cur = lim.rlim_max;
            let _ = libc::setrlimit(libc::RLIMIT_NOFILE, &lim);
        }
    }
}
