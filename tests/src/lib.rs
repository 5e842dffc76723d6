//! Helpers shared by the end-to-end tests: paths, scenario loading and in-process runs.

use std::path::{Path, PathBuf};
use world_server::run::{AgentsMode, RunOptions, Silent, Timing, run};
use world_server::scenario::{Overrides, Scenario};
use world_server::summary::RunSummary;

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

/// Runs a scenario in-process, lockstep.
pub fn run_in_process(scenario: &Scenario) -> RunSummary {
    let opts = RunOptions {
        agents: AgentsMode::InProcess,
        timing: Timing::Lockstep,
        stop: None,
    };
    run(scenario, &opts, &mut Silent).expect("in-process runs cannot fail")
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

/// A fresh scratch directory under the target dir, removed by the caller's [`Scratch`] drop.
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(tag: &str) -> Self {
        let exe = std::env::current_exe().expect("test executable path");
        let base = exe
            .parent()
            .and_then(Path::parent)
            .expect("target dir")
            .join("test-scratch");
        let dir = base.join(format!("{tag}-{}-{}", std::process::id(), unique()));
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

fn unique() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}
