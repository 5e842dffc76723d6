//! The agent binary explains itself (and this test makes `cargo test` build it for tests/).

use std::process::Command;

#[test]
fn help_says_how_to_start_an_agent() {
    let out = Command::new(env!("CARGO_BIN_EXE_robot-agent"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("--run") && text.contains("--id"), "{text}");
}
