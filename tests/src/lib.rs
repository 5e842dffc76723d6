//! Helpers shared by the end-to-end tests: paths, scenario loading and in-process runs.

mod command;
pub mod fuzz;

pub use command::{
    output, read_json, run_summary, scenario_file, stderr, stdout, succeed, tool, world_server,
};
use rendezvous_engine::run::summary::RunSummary;
use rendezvous_engine::scenario::{Overrides, Scenario};
use std::path::{Path, PathBuf};

/// Command-line words as the `OsStr`s `Command::args` and [`LiveRun::start`] take.
pub fn os<'a>(args: &[&'a str]) -> Vec<&'a std::ffi::OsStr> {
    args.iter().map(|a| std::ffi::OsStr::new(*a)).collect()
}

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
    rendezvous_lab::benchmark::run_in_process(scenario)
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

/// A text file's contents; fails the test naming the file.
pub fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The SVG files of a folder, sorted.
pub fn svg_files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".svg"))
        .collect();
    v.sort();
    v
}

/// Processes of a test, killed on drop (a failing test leaves none behind).
#[derive(Default)]
pub struct Procs(pub Vec<std::process::Child>);

impl Drop for Procs {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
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

// ---- h-live-2: the live-view client (npm @foxglove/ws-protocol over ws, protobufjs) ----

/// The npm packages of `tests/outside/ws_client.mjs`, pinned.
const WS_CLIENT_PACKAGES: [(&str, &str); 3] = [
    ("@foxglove/ws-protocol", "0.8.0"),
    ("ws", "8.18.3"),
    ("protobufjs", "7.5.4"),
];

/// The folder of the live-view client, installed on first use into
/// `target/outside-readers/ws-client` (its own folder and stamp, so an older install of the
/// MCAP readers does not hide it). A test that cannot install it fails.
pub fn ws_client_dir() -> &'static Path {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let exe = std::env::current_exe().expect("test executable path");
        let dir = exe
            .ancestors()
            .nth(3)
            .expect("target dir")
            .join("outside-readers")
            .join("ws-client");
        std::fs::create_dir_all(&dir).expect("ws-client dir");
        let deps: serde_json::Map<String, serde_json::Value> = WS_CLIENT_PACKAGES
            .iter()
            .map(|(n, v)| (n.to_string(), serde_json::Value::from(*v)))
            .collect();
        let package = serde_json::json!({"private": true, "type": "module", "dependencies": deps});
        std::fs::write(dir.join("package.json"), package.to_string()).unwrap();
        std::fs::copy(
            root().join("tests/outside/ws_client.mjs"),
            dir.join("ws_client.mjs"),
        )
        .unwrap();
        let stamp: Vec<String> = WS_CLIENT_PACKAGES
            .iter()
            .map(|(n, v)| format!("{}-{v}", n.replace('/', "_")))
            .collect();
        let stamp = dir.join(format!("{}.ok", stamp.join("+")));
        if !stamp.exists() {
            let out = std::process::Command::new("npm")
                .args(["install", "--silent", "--no-audit", "--no-fund"])
                .current_dir(&dir)
                .output()
                .unwrap_or_else(|e| panic!("npm install @foxglove/ws-protocol: cannot start: {e}"));
            assert!(
                out.status.success(),
                "npm install @foxglove/ws-protocol failed:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
            std::fs::write(&stamp, "").unwrap();
        }
        dir
    })
}

/// A `world-server run ... --live 127.0.0.1:0` process and the address it serves on (read
/// from its stderr line `live view: ws://HOST:PORT ...`).
pub struct LiveRun {
    pub child: std::process::Child,
    pub url: String,
    stderr: std::sync::mpsc::Receiver<String>,
}

impl LiveRun {
    /// Starts `world-server run <args> --live 127.0.0.1:0` with its runs under `runs_dir`
    /// and waits (up to a minute) for it to say where it serves.
    pub fn start(args: &[&std::ffi::OsStr], runs_dir: &Path) -> Self {
        use std::io::BufRead;
        let mut child = std::process::Command::new(bin("world-server"))
            .arg("run")
            .args(args)
            .args(["--live", "127.0.0.1:0"])
            .env(shared_types::services::RUNS_DIR_ENV, runs_dir)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("world-server starts");
        let (tx, rx) = std::sync::mpsc::channel();
        let err = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(err).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let mut seen = Vec::new();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
        let url = loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            match rx.recv_timeout(left) {
                Ok(line) => match line.split_whitespace().find(|w| w.starts_with("ws://")) {
                    Some(u) if line.starts_with("live view:") => break u.to_string(),
                    _ => seen.push(line),
                },
                Err(_) => {
                    let _ = child.kill();
                    panic!("world-server never said where it serves: {seen:?}");
                }
            }
        };
        Self {
            child,
            url,
            stderr: rx,
        }
    }

    /// `HOST:PORT` of the url.
    pub fn addr(&self) -> &str {
        self.url.trim_start_matches("ws://")
    }

    /// Waits for the run to end; its exit status and the rest of its stderr.
    pub fn wait(mut self) -> (std::process::ExitStatus, String) {
        let status = self.child.wait().expect("world-server exits");
        // The reader thread forwards stderr line by line and ends at EOF: wait for it (a few
        // seconds at most, should a child still hold the pipe), not only for what it has
        // forwarded so far, which on a loaded machine may lack the last lines.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
        let mut rest = Vec::new();
        while let Some(left) = deadline.checked_duration_since(std::time::Instant::now()) {
            match self.stderr.recv_timeout(left) {
                Ok(line) => rest.push(line),
                Err(_) => break,
            }
        }
        (status, rest.join("\n"))
    }
}

/// Runs the live-view client (`ws_client.mjs URL MODE TIMEOUT_S`) in the background.
pub fn ws_client(url: &str, mode: &str, timeout_s: u32) -> std::process::Child {
    std::process::Command::new("node")
        .arg("ws_client.mjs")
        .args([url, mode, &timeout_s.to_string()])
        .current_dir(ws_client_dir())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("node runs")
}

/// The JSON report of a finished [`ws_client`].
pub fn ws_client_report(child: std::process::Child) -> serde_json::Value {
    let out = child.wait_with_output().expect("the client exits");
    assert!(
        out.status.success(),
        "ws client failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "ws client prints JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// The Lichtblick real-app harness (h-live-2: moved here from tests/tests/lichtblick.rs).
pub mod lichtblick;
