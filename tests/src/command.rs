//! Running the workspace's binaries from a test: one place that starts a command, fails the
//! test with the command's own stderr when it does not exit as expected, and reads the run
//! summary it wrote. Tests then say what they run and what they expect, not how.

use crate::bin;
use serde_json::Value;
use std::ffi::OsStr;
use std::path::Path;
use std::process::{Command, Output};

/// A command for the workspace binary `name` (`world-server`, `robot-agent`, `recorder`).
pub fn tool(name: &str) -> Command {
    Command::new(bin(name))
}

/// Runs `cmd` to its end; a command that cannot start fails the test.
pub fn output(cmd: &mut Command) -> Output {
    cmd.output()
        .unwrap_or_else(|e| panic!("{:?} cannot start: {e}", cmd.get_program()))
}

/// Runs `cmd` and fails the test, showing its stderr, unless it exits with status 0.
pub fn succeed(cmd: &mut Command) -> Output {
    let out = output(cmd);
    assert!(
        out.status.success(),
        "{:?} {:?} failed ({}):\n{}",
        cmd.get_program(),
        cmd.get_args().collect::<Vec<&OsStr>>(),
        out.status,
        stderr(&out)
    );
    out
}

/// Runs `world-server` with `args` to its end (whatever its exit status).
pub fn world_server<S: AsRef<OsStr>>(args: &[S]) -> Output {
    output(tool("world-server").args(args))
}

/// The command's stderr as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The command's stdout as text.
pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A JSON file a command wrote (a run summary, a report).
pub fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{} cannot be read: {e}", path.display()));
    serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("{} is not JSON: {e}\n{text}", path.display()))
}

/// A shipped scenario's file as a command argument.
pub fn scenario_file(name: &str) -> String {
    crate::scenario_path(name).display().to_string()
}

/// `world-server run SCENARIO --no-record --quiet --summary FILE ARGS...` must succeed; its
/// summary. `scenario` is a shipped scenario's name or a path to a file.
pub fn run_summary(dir: &crate::Scratch, scenario: &str, args: &[&str]) -> Value {
    let file = if scenario.ends_with(".toml") {
        scenario.into()
    } else {
        crate::scenario_path(scenario)
    };
    let summary = dir.path(&format!("summary-{}.json", crate::unique()));
    succeed(
        tool("world-server")
            .arg("run")
            .arg(file)
            .args(["--no-record", "--quiet", "--summary"])
            .arg(&summary)
            .args(args),
    );
    read_json(&summary)
}
