//! Helpers shared by the end-to-end tests: paths, scenario loading and in-process runs.

mod command;

pub use command::{
    output, read_json, run_summary, scenario_file, stderr, stdout, succeed, tool, world_server,
};
use std::path::{Path, PathBuf};
use world_server::run::summary::RunSummary;
use world_server::scenario::{Overrides, Scenario};

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// A shipped scenario file by name (without `.toml`).
pub fn scenario_path(name: &str) -> PathBuf {
    root().join("scenarios").join(format!("{name}.toml"))
}

pub fn load(name: &str, overrides: &Overrides) -> Scenario {
    Scenario::load(&scenario_path(name), overrides).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs a scenario in-process, lockstep, unrecorded.
pub fn run_in_process(scenario: &Scenario) -> RunSummary {
    world_server::lab::benchmark::run_in_process(scenario)
}

/// A workspace binary, built by `cargo test --workspace` before any test runs.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> -> target/<profile>/<name>
    let dir = exe.parent().and_then(Path::parent).expect("target dir");
    let p = dir.join(name);
    assert!(
        p.exists(),
        "{} is not built: run the tests with `cargo test --workspace`",
        p.display()
    );
    p
}

/// A fresh scratch directory in the temp dir (short paths: iceoryx2 puts unix sockets in
/// run directories), removed on drop.
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(tag: &str) -> Self {
        let dir =
            std::env::temp_dir().join(format!("rdvt-{tag}-{}-{}", std::process::id(), unique()));
        std::fs::create_dir_all(&dir).expect("scratch dir");
        Self(dir)
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Waits up to 30 s until `server` has `n` robot-agent children and returns their pids; fails
/// the test (naming how many started) otherwise.
pub fn await_agents(server: u32, n: usize) -> Vec<u32> {
    let mut seen = Vec::new();
    let started = wait_until(std::time::Duration::from_secs(30), || {
        seen = children_named(server, "robot-agent");
        seen.len() == n
    });
    assert!(started, "{} of {n} agents started within 30 s", seen.len());
    seen
}

/// Fails the test if anything of the runs `run_ids` is left behind: any folder in
/// `runs_dir`, shared memory named with a run's prefix, or a run's iceoryx2 root.
pub fn assert_nothing_left(runs_dir: &Path, run_ids: &[&str]) {
    let left: Vec<PathBuf> = std::fs::read_dir(runs_dir)
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "run folders left: {left:?}");
    for id in run_ids {
        let run = shared_types::services::RunId::parse(id).expect("a valid run id");
        let prefix = run.prefix();
        let shm: Vec<String> = std::fs::read_dir("/dev/shm")
            .expect("/dev/shm is readable")
            .flatten()
            .filter_map(|e| e.file_name().to_str().map(str::to_string))
            .filter(|f| f.starts_with(&prefix))
            .collect();
        assert!(shm.is_empty(), "shared memory left for run {id}: {shm:?}");
        let root = shared_types::services::iox_root(&run);
        assert!(!root.exists(), "iceoryx2 root {} left", root.display());
    }
}

/// A number no earlier call in this process returned: unique scratch and file names.
pub fn unique() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}

/// Processes whose parent is `pid` and whose command name is `comm` (zombies excluded).
pub fn children_named(pid: u32, comm: &str) -> Vec<u32> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in entries.flatten() {
        let Some(child) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        if let Some((name, state, ppid)) = proc_stat(child)
            && ppid == pid
            && name == comm
            && state != 'Z'
        {
            out.push(child);
        }
    }
    out
}

/// The `robot-agent` child of `server` that runs robot `id` (its command line names `--id id`).
pub fn agent_with_id(server: u32, id: u32) -> Option<u32> {
    let id = id.to_string();
    children_named(server, "robot-agent").into_iter().find(|p| {
        std::fs::read_to_string(format!("/proc/{p}/cmdline")).is_ok_and(|c| {
            c.split('\0')
                .collect::<Vec<_>>()
                .windows(2)
                .any(|w| w[0] == "--id" && w[1] == id)
        })
    })
}

/// `(comm, state, ppid)` of a process, from `/proc/<pid>/stat`.
pub fn proc_stat(pid: u32) -> Option<(String, char, u32)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let open = stat.find('(')?;
    let close = stat.rfind(')')?;
    let name = stat[open + 1..close].to_string();
    let mut rest = stat[close + 2..].split(' ');
    let state = rest.next()?.chars().next()?;
    let ppid = rest.next()?.parse().ok()?;
    Some((name, state, ppid))
}

/// Whether a process exists and is not a zombie.
pub fn running(pid: u32) -> bool {
    proc_stat(pid).is_some_and(|(_, s, _)| s != 'Z')
}

pub fn kill(pid: u32, signal: &str) {
    let _ = std::process::Command::new("kill")
        .args([&format!("-{signal}"), &pid.to_string()])
        .status();
}

/// Polls `cond` every 10 ms until it holds or `timeout` passes; returns whether it held.
pub fn wait_until(timeout: std::time::Duration, mut cond: impl FnMut() -> bool) -> bool {
    let end = std::time::Instant::now() + timeout;
    loop {
        if cond() {
            return true;
        }
        if std::time::Instant::now() > end {
            return false;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// The outside MCAP readers (PyPI `mcap` + `mcap-protobuf-support`, npm `@mcap/core`),
/// installed on first use into `target/outside-readers`. A test that cannot get them fails:
/// these checks must not be skipped silently.
pub struct OutsideReaders {
    pub python: PathBuf,
    pub node_dir: PathBuf,
}

pub fn outside_readers() -> &'static OutsideReaders {
    static READERS: std::sync::OnceLock<OutsideReaders> = std::sync::OnceLock::new();
    READERS.get_or_init(|| {
        let exe = std::env::current_exe().expect("test executable path");
        let base = exe
            .parent()
            .and_then(Path::parent)
            .and_then(Path::parent)
            .expect("target dir")
            .join("outside-readers");
        std::fs::create_dir_all(&base).expect("outside-readers dir");
        let src = root().join("tests").join("outside");
        let venv = base.join("venv");
        let python = venv.join("bin").join("python");
        let run = |cmd: &mut std::process::Command, what: &str| {
            let out = cmd
                .output()
                .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
            assert!(
                out.status.success(),
                "{what} failed:\n{}\n{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
        };
        if !base.join("python.ok").exists() {
            run(
                std::process::Command::new("python3")
                    .args(["-m", "venv"])
                    .arg(&venv),
                "python3 -m venv",
            );
            run(
                std::process::Command::new(&python).args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "--disable-pip-version-check",
                    "mcap>=1.2",
                    "mcap-protobuf-support>=0.5",
                ]),
                "pip install mcap mcap-protobuf-support",
            );
            std::fs::write(base.join("python.ok"), "").unwrap();
        }
        let node_dir = base.join("node");
        std::fs::create_dir_all(&node_dir).unwrap();
        for f in ["package.json", "read_mcap.mjs"] {
            std::fs::copy(src.join(f), node_dir.join(f)).unwrap();
        }
        if !base.join("node.ok").exists() {
            run(
                std::process::Command::new("npm")
                    .args(["install", "--silent", "--no-audit", "--no-fund"])
                    .current_dir(&node_dir),
                "npm install @mcap/core",
            );
            std::fs::write(base.join("node.ok"), "").unwrap();
        }
        OutsideReaders { python, node_dir }
    })
}

impl OutsideReaders {
    /// Runs the Python reader on `mcap`; its JSON report.
    pub fn python_report(&self, mcap: &Path) -> serde_json::Value {
        let script = root().join("tests").join("outside").join("read_mcap.py");
        let mut cmd = std::process::Command::new(&self.python);
        cmd.arg(script).arg(mcap);
        json_report(&mut cmd, "python reader", mcap)
    }

    /// Runs the @mcap/core reader (`indexed` or `stream`) on `mcap`; its JSON report.
    pub fn node_report(&self, mcap: &Path, mode: &str) -> serde_json::Value {
        let mut cmd = std::process::Command::new("node");
        cmd.arg("read_mcap.mjs")
            .arg(mcap)
            .arg(mode)
            .current_dir(&self.node_dir);
        json_report(&mut cmd, &format!("@mcap/core {mode} reader"), mcap)
    }
}

/// Runs an outside reader on `mcap` and parses the JSON it prints; fails the test otherwise.
fn json_report(cmd: &mut std::process::Command, what: &str, mcap: &Path) -> serde_json::Value {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    assert!(
        out.status.success(),
        "{what} failed on {}:\n{}",
        mcap.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{what} prints JSON: {e}"))
}
