//! The binary explains itself (and this test makes `cargo test` build it for tests/).

use std::process::Command;

#[test]
fn help_lists_the_run_contract_flags() {
    let out = Command::new(env!("CARGO_BIN_EXE_world-server"))
        .args(["run", "--help"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--controller",
        "--agents",
        "--mode",
        "--record",
        "--no-record",
        "--summary",
        "--duration",
        "--seed",
        "--quiet",
    ] {
        assert!(text.contains(flag), "missing {flag} in:\n{text}");
    }
}
